"""Negative controls for replay features whose bugs used to break no test: ``--team recomputed``
under a what-if, the run starts of ``replay --diff``, and the stepper's ``prev`` and first-hit break.

Expected values come from the log itself (read with LogReader) or from a plain replay evaluated
in the test, never from the feature under test."""

from __future__ import annotations

import io
import json
import re
from argparse import Namespace
from types import SimpleNamespace

import pytest

from offnao.cli.main import main
from offnao.cli.replay import run_starts
from offnao.cli.step import run as run_step
from offnao.inspect.stepper import Stepper
from offnao.pipeline import open_replay
from offnao.pipeline.config import load_config
from replay.core import topics as tp
from replay.io.reader import LogReader

from minilog import write_minilog

# a what-if that changes every broadcast of the striker (its ball estimate and variance)
TEAM_WHAT_IF = "filters.sigma_d_frac=0.2"
# a what-if whose decision diffs on the minilog come in several runs separated by gaps
DIFF_WHAT_IF = "behaviour.confirm_frames=1"


@pytest.fixture(scope="module")
def minilog(tmp_path_factory):
    return write_minilog(tmp_path_factory.mktemp("controls") / "mini.mcap")


@pytest.fixture(scope="module")
def plain(minilog):
    """Each robot's results of a plain replay (default config), for the stepper's expectations."""
    res = list(open_replay(minilog, load_config()))
    return {n: [x for x in res if x.robot == n] for n in (1, 2)}


def _goalie_rx(results):
    return [(x.time_ns, p) for x in results if x.robot == 1 for p in x.tick.team_rx]


# -- --team recomputed ---------------------------------------------------------------------

def test_team_recomputed_delivers_the_senders_recomputed_broadcast_under_a_what_if(minilog):
    logged = [(m.log_time_ns, m.record) for m in LogReader(minilog) if m.topic == tp.robot_topic(1, "team/rx")]
    assert len(logged) == 25  # the striker broadcasts every 6th frame from 0, arriving one frame later
    cfg = load_config(overrides=[TEAM_WHAT_IF])

    rec = list(open_replay(minilog, cfg, team="recomputed"))
    sent = {x.time_ns: x.outputs.packet for x in rec if x.robot == 2}  # the striker's recomputed broadcasts
    rx = _goalie_rx(rec)
    assert [t for t, _ in rx] == [t for t, _ in logged]  # same arrivals ...
    for (_, got), (_, log) in zip(rx, logged):
        assert got.sender == 2 and got.sent_ns == log.sent_ns
        latest = max(t for t in sent if t <= log.sent_ns)  # the sender's last tick at or before the send
        assert got == sent[latest]                          # ... carrying the recomputed content
        assert got != log                                   # which the what-if changed

    lg = list(open_replay(minilog, cfg, team="logged"))
    assert _goalie_rx(lg) == logged  # logged mode: the packets as received, whatever the config
    # the what-if really changes what the striker would have sent, so the two modes are distinguishable
    sent_lg = {x.time_ns: x.outputs.packet for x in lg if x.robot == 2}
    assert all(sent_lg[p.sent_ns] != p for _, p in logged)
    # and the goalie's team ball follows the packets it was given
    tb_rec = [x.outputs.team_ball for x in rec if x.robot == 1]
    tb_lg = [x.outputs.team_ball for x in lg if x.robot == 1]
    assert tb_rec[0] == tb_lg[0]  # frame 0: no packet yet, same own ball
    assert tb_rec != tb_lg


# -- replay --diff run starts ------------------------------------------------------------

def test_run_starts_split_on_gaps_and_per_robot():
    seq = [(3, 0), (3, 1), (1, 3), (1, 4), (1, 5), (2, 6), (2, 7), (1, 9), (2, 8), (1, 11), (1, 12), (2, 20)]
    diffs = [SimpleNamespace(robot=r, frame=f) for r, f in seq]
    # by hand: robot 3 from frame 0; robot 1 at 3-5, 9, 11-12; robot 2 at 6-8 (its 6 follows robot 1's 5
    # and its 8 follows robot 1's 9, neither of which is its own), 20
    assert run_starts(diffs) == [(3, 0), (1, 3), (2, 6), (1, 9), (1, 11), (2, 20)]
    assert run_starts([SimpleNamespace(robot=1, frame=f) for f in (4, 5, 6, 7)]) == [(1, 4)]
    assert run_starts([]) == []


def _independent_diff_frames(minilog):
    """(robot, frame) of the goalie ticks whose recomputed decision (state or action) differs from
    the one in the log, matched by log time straight from the file."""
    logged = {m.log_time_ns: m.record for m in LogReader(minilog) if m.topic == tp.robot_topic(1, "behaviour")}
    out = []
    for x in open_replay(minilog, load_config(overrides=[DIFF_WHAT_IF])):
        d, ld = x.outputs.decision, logged.get(x.time_ns) if x.robot == 1 else None
        if d is not None and ld is not None and (d.state, d.action) != (ld.state, ld.action):
            out.append((x.robot, x.frame))
    return out


def _starts(frames):
    """Run starts derived from the set of frames: a frame whose predecessor did not differ."""
    have = set(frames)
    return [(r, f) for r, f in frames if (r, f - 1) not in have]


def test_diff_cli_counts_runs_of_consecutive_differing_frames(minilog, capsys):
    expected = _independent_diff_frames(minilog)
    starts = _starts(expected)
    assert len(starts) >= 2 and len(expected) > len(starts)  # gaps and runs longer than one frame

    assert main(["replay", str(minilog), "--diff", "--set", DIFF_WHAT_IF]) == 0
    lines = capsys.readouterr().out.splitlines()
    listed = [(int(m[1]), int(m[2])) for m in (re.match(r"robot (\d+) frame +(\d+) ", s) for s in lines) if m]
    assert listed == expected
    at = ", ".join(f"{r}:{f}" for r, f in starts)
    assert (f"diff: {len(expected)} of 150 decisions differ from the logged ones, in {len(starts)} runs; "
            f"they start at frames {at} (robot:frame)") in lines

    assert main(["replay", str(minilog), "--diff", "--set", DIFF_WHAT_IF, "--json"]) == 0
    d = json.loads(capsys.readouterr().out)["diff"]
    assert [(f["robot"], f["frame"]) for f in d["frames"]] == expected
    assert d["runs"] == [{"robot": r, "frame": f} for r, f in starts]


# -- the stepper: prev and the first hit ---------------------------------------------------

def _step(log, commands: str, robot: int = 1, frame=None) -> list[str]:
    args = Namespace(log=str(log), robot=robot, frame=frame, time=None, preset=None, config=None,
                     overrides=[], team="logged")
    out = io.StringIO()
    assert run_step(args, stdin=io.StringIO(commands), stdout=out) == 0
    return out.getvalue().splitlines()


def _frame(line: str) -> int:
    return int(line.split(" frame ")[1].split()[0])


def _hits(results, cond):
    """Indices i >= 1 where cond(tick i, tick i-1) holds, evaluated in plain Python."""
    return [results[i].frame for i in range(1, len(results)) if cond(results[i], results[i - 1])]


def test_prev_after_next_is_the_previous_tick(minilog, plain):
    st = Stepper(open_replay(minilog, load_config()), 1)
    st.goto(0)
    assert st.prev is None
    for k in range(4):
        st.command("n")
        assert st.current.frame == k + 1
        assert st.prev.frame == k
        assert st.prev.outputs == plain[1][k].outputs and st.current.outputs == plain[1][k + 1].outputs


@pytest.mark.parametrize("start", [None, 3])
def test_break_on_prev_stops_at_each_following_tick(minilog, start):
    # frame == prev.frame + 1 holds at every tick after the first: c, c, c walk one tick at a time.
    # From the first tick too: there prev is None and `prev.frame + 1` is missing, not an error
    # (it was refused as "arithmetic needs numbers").
    lines = _step(minilog, "b frame == prev.frame + 1\nc\nc\nc\n", frame=start)
    first = 0 if start is None else start
    assert lines[1] == "break when frame == prev.frame + 1"
    assert [s.startswith("break: ") for s in lines[2:5]] == [True] * 3
    assert [_frame(s) for s in lines[2:5]] == [first + 1, first + 2, first + 3]


@pytest.mark.parametrize("robot, expr, cond", [
    (1, "seen != prev.seen", lambda a, b: a.tick.vision.seen != b.tick.vision.seen),
    (1, "state != prev.state", lambda a, b: a.outputs.decision.state != b.outputs.decision.state),
    (2, "mode != prev.mode", lambda a, b: a.outputs.ball.mode != b.outputs.ball.mode),
])
def test_break_stops_at_the_first_hit_then_the_next(minilog, plain, robot, expr, cond):
    hits = _hits(plain[robot], cond)
    assert len(hits) >= 2
    n = min(len(hits), 5)
    lines = _step(minilog, f"b {expr}\n" + "c\n" * n, robot=robot)
    assert lines[1] == f"break when {expr}"
    assert all(s.startswith("break: ") for s in lines[2:2 + n]), lines
    assert [_frame(s) for s in lines[2:2 + n]] == hits[:n]


def test_break_hit_on_the_very_next_tick_is_not_skipped(minilog, plain):
    """From the tick just before a hit, c stops at that hit, then at the next one."""
    hits = _hits(plain[1], lambda a, b: a.tick.vision.seen != b.tick.vision.seen)
    i = next(k for k in range(len(hits) - 1) if hits[k + 1] == hits[k] + 1)  # two hits in a row (4, 5)
    lines = _step(minilog, "b seen != prev.seen\nc\nc\nc\n", frame=hits[i] - 1)
    assert _frame(lines[0]) == hits[i] - 1
    assert [_frame(s) for s in lines[2:5]] == hits[i:i + 3]
