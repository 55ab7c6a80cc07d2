"""Replay edge cases: strict comparison, odd logs, robot filters, and the CLI's refusals."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import msgspec
import pytest

from offnao.inspect.expr import Expr, ExprError
from offnao.pipeline import open_replay as Replayer
from offnao.pipeline import replay_all as replay_file
from offnao.pipeline.config import load_config
from replay.core import records as r
from replay.core import topics as tp
from replay.io.reader import LogReader
from replay.io.writer import LogWriter
from replay.loop.compare import check, first_difference, same_encoding
from replay.loop.held import MAX_HELD_PACKETS

from minilog import export_annotated, topic_counts, write_minilog

OFFNAO = str(Path(sys.executable).with_name("offnao"))


def run(*args):
    return subprocess.run([OFFNAO, *map(str, args)], capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def minilog(tmp_path_factory):
    return write_minilog(tmp_path_factory.mktemp("edges") / "mini.mcap")


def test_comparison_is_bit_for_bit():
    assert first_difference(0.0, -0.0) is not None
    assert first_difference(True, 1) is not None
    assert first_difference(1, 1.0) is not None
    assert first_difference([1.5, 2.0], [1.5, 2.0]) is None
    a = r.TeamBall(frame=1, x_mm=0.0, y_mm=1.0, var_mm2=2.0, contributors=[1])
    b = msgspec.structs.replace(a, x_mm=-0.0)
    assert first_difference(a, b)[0] == "x_mm"


def test_the_fast_byte_comparison_keeps_bit_for_bit_semantics():
    a = r.TeamBall(frame=1, x_mm=0.0, y_mm=1.0, var_mm2=2.0, contributors=[1])
    assert same_encoding(a, msgspec.structs.replace(a))
    assert not same_encoding(a, msgspec.structs.replace(a, x_mm=-0.0))          # -0.0 is not 0.0
    assert not same_encoding(a, msgspec.structs.replace(a, y_mm=1.0 + 2.0 ** -52))  # one ulp
    assert not same_encoding(a, msgspec.structs.replace(a, contributors=[1, 2]))
    # a NaN is logged as null: the log cannot tell a recomputed NaN from the logged one
    d = r.GoalieDecision(frame=1, state="s", action="sit", reason="r", head=r.HeadCommand(mode="scan"),
                         target_x_mm=None)
    assert same_encoding(d, msgspec.structs.replace(d, target_x_mm=float("nan")))


def test_check_counts_a_one_ulp_difference_and_names_its_field(tmp_path, minilog):
    """The byte test must not swallow a difference the field walk would report."""
    changed = tmp_path / "ulp.mcap"
    with LogWriter(changed) as w:
        done = False
        for m in LogReader(minilog):
            if m.status != "ok":
                continue
            rec = m.record
            if not done and isinstance(rec, r.TeamBall):
                rec, done = msgspec.structs.replace(rec, var_mm2=rec.var_mm2 * (1.0 + 2.0 ** -52)), True
            w.write(m.topic, rec, m.log_time_ns)
    rep = check(Replayer(changed))
    assert rep.mismatches == 1 and rep.first.field == "var_mm2" and rep.first.topic == "team_ball"


def test_check_with_nothing_logged_says_so_and_fails(tmp_path, minilog):
    stripped = tmp_path / "inputs_only.mcap"
    with LogWriter(stripped) as w:
        for m in LogReader(minilog):
            if m.status == "ok" and tp.parse(m.topic).kind != "output":
                w.write(m.topic, m.record, m.log_time_ns)
    rep = check(Replayer(stripped))
    assert rep.nothing_compared and not rep.passed
    assert rep.summary().startswith("check: no logged outputs to compare")
    p = run("replay", stripped, "--check", "--json")
    assert p.returncode == 1 and json.loads(p.stdout)["check"]["ok"] is False


def test_two_vision_messages_at_one_time_are_two_ticks(tmp_path):
    p = tmp_path / "dup.mcap"
    with LogWriter(p) as w:
        w.write(tp.robot_topic(1, "info"), r.RobotInfo(player=1, team=0, role="striker"), 0)
        for f in (0, 1):
            w.write(tp.robot_topic(1, "vision/ball"), r.VisionBall(frame=f, seen=False), 10)
    assert [x.frame for x in replay_file(p)] == [0, 1]


def test_team_recomputed_steps_teammates_even_when_one_robot_is_selected(minilog):
    cfg = load_config(overrides=["filters.mode_threshold=1e9"])
    only1 = [x.tick.team_rx for x in Replayer(minilog, cfg, robots={1}, team="recomputed") if x.tick.team_rx]
    all_ = [x.tick.team_rx for x in Replayer(minilog, cfg, team="recomputed")
            if x.robot == 1 and x.tick.team_rx]
    assert only1 and only1 == all_
    results = list(Replayer(minilog, cfg, robots={1}, team="recomputed"))
    assert {x.robot for x in results} == {1}


def test_annotated_export_of_one_robot_keeps_the_others_logged_outputs(tmp_path, minilog):
    counts = topic_counts(export_annotated(Replayer(minilog, robots={1}), tmp_path / "one.mcap",
                                           replayed={1}))
    assert counts["/robot/2/ball"] == 150 and counts["/robot/1/ball"] == 150


def test_held_team_packets_are_bounded_for_a_robot_that_never_ticks(tmp_path):
    p = tmp_path / "rx.mcap"
    with LogWriter(p) as w:
        w.write(tp.robot_topic(1, "info"), r.RobotInfo(player=1, team=0, role="striker"), 0)
        for i in range(MAX_HELD_PACKETS + 50):
            w.write(tp.robot_topic(2, "team/rx"), r.TeamPacket(sender=1, ball_x_mm=0.0, ball_y_mm=0.0,
                                                               ball_var_mm2=1.0, sent_ns=i), i + 1)
        w.write(tp.robot_topic(2, "vision/ball"), r.VisionBall(frame=0, seen=False), 1000)
    (res,) = replay_file(p)
    assert len(res.tick.team_rx) == MAX_HELD_PACKETS
    assert res.tick.team_rx[-1].sent_ns == MAX_HELD_PACKETS + 49  # the newest are kept


@pytest.mark.parametrize("text", ["round(1e309) > 0", "w ** 100000 > 1", "min(()) > 0",
                                  '"abc" * 10**12 == ""'])
def test_break_expressions_that_blow_up_are_expr_errors(text):
    with pytest.raises(ExprError):
        Expr(text)({"w": 3.0})


def test_cli_refuses_to_overwrite_the_input_and_unknown_robots(minilog, tmp_path):
    copy = tmp_path / "copy.mcap"
    copy.write_bytes(minilog.read_bytes())
    p = run("replay", copy, "--mcap", copy)
    assert p.returncode == 2 and "overwrite" in p.stderr
    assert copy.read_bytes() == minilog.read_bytes()
    p = run("replay", minilog, "--robot", 7)
    assert p.returncode == 2 and "no ticks for robot 7" in p.stderr and "1, 2" in p.stderr
    p = run("sim", "match", "--shots", 3, "--out", tmp_path / "x.mcap")
    assert p.returncode == 2 and "Traceback" not in p.stderr
    p = run("sim", "penalty", "--shots", 1, "--out", tmp_path / "no" / "dir" / "x.mcap")
    assert p.returncode == 2 and p.stderr.startswith("offnao: error:") and "Traceback" not in p.stderr


def test_a_seeking_read_still_sees_the_format_metadata(tmp_path):
    p = tmp_path / "chunks.mcap"
    with LogWriter(p, chunk_size=1000) as w:  # many chunks: a start time jumps over most
        for i in range(500):
            w.write(tp.robot_topic(1, "vision/ball"), r.VisionBall(frame=i, seen=False), i * 10)
    t_mid = 4000
    rd = LogReader(p, start_ns=t_mid)
    msgs = list(rd)
    assert msgs and min(m.log_time_ns for m in msgs) >= t_mid
    assert rd.stats.metadata.get("offnao", {}).get("format_version") == r.FORMAT_VERSION
