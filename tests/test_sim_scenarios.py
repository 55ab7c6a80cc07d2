"""sim2d scenarios end to end: each kind runs, same seed same log, and replay is bit exact."""

import hashlib
import math

import msgspec
import pytest
from mcap.reader import make_reader

from offnao.pipeline.config import preset
from offnao.pipeline.simulate import simulate
from offnao.pipeline.step import step
from replay.core import topics as tp
from replay.core.tick import Tick
from replay.io.reader import LogReader


def _digest(path):
    d = hashlib.sha256()
    with open(path, "rb") as f:
        for _, c, m in make_reader(f).iter_messages():
            d.update(c.topic.encode())
            d.update(m.log_time.to_bytes(8, "little"))
            d.update(m.data)
    return d.hexdigest()


def _replay_mismatches(path, cfg):
    """Rebuild ticks by sample-and-hold (rule 3) and compare recomputed outputs."""
    held: dict = {}
    rx: dict = {}
    sighted: dict = {}
    states: dict = {}
    pending: dict = {}
    game = None
    bad = checked = 0
    enc = msgspec.json.encode
    for msg in LogReader(path):
        info = tp.parse(msg.topic)
        if msg.topic == tp.GAME:
            game = msg.record
            continue
        if info is None or info.robot is None or info.kind == "truth":
            continue
        n, suf = info.robot, info.suffix
        if suf == "team/rx":
            rx.setdefault(n, []).append(msg.record)
        elif suf == "vision/robots":
            sighted.setdefault(n, []).append((msg.log_time_ns, msg.record))
        elif suf == "vision/ball":
            h = held.get(n, {})
            tick = Tick(robot=n, frame=msg.record.frame, time_ns=msg.log_time_ns, vision=msg.record,
                        odometry=h.get("odometry"), head=h.get("head"), pose=h.get("pose"),
                        motion=h.get("motion"), info=h.get("info"), game=game,
                        team_rx=tuple(rx.pop(n, [])), robots_rx=tuple(sighted.pop(n, [])))
            states[n], pending[n] = step(states.get(n), tick, cfg)
        elif suf in ("ball", "team_ball", "behaviour"):
            out = pending[n]
            ref = {"ball": out.ball, "team_ball": out.team_ball, "behaviour": out.decision}[suf]
            checked += 1
            bad += enc(ref) != enc(msg.record)
        else:
            held.setdefault(n, {})[suf] = msg.record
    return checked, bad


def test_penalty_deterministic_and_replays_exactly(tmp_path):
    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    ra = simulate("penalty", seed=5, out=a, shots=3)
    simulate("penalty", seed=5, out=b, shots=3)
    assert _digest(a) == _digest(b)
    checked, bad = _replay_mismatches(a, preset())
    assert checked > 100 and bad == 0
    assert len(ra.trials) == 3 and ra.summary_line().startswith("penalty:")
    assert ra.to_dict()["summary"]["shots"] == 3


def test_penalty_shot_at_goalies_left_meets_dive_left(tmp_path):
    # seed 5 shot 0 is aimed at the goalie's left (y > 0)
    res = simulate("penalty", seed=5, out=tmp_path / "p.mcap", shots=1)
    t = res.trials[0]
    assert t["aimed"] == "left"
    assert t["goalie_action"] == "dive_left"
    assert t["saved"]


def test_penalty_goalie_recovers_from_a_phantom_ball_between_shots(tmp_path):
    # seed 2 shot 4: a false positive (off the carpet, 2.7 m to the right) at the start of
    # the set pulled the estimate 80 deg to the side; the goalie tracked it for 2 s, never
    # saw the ball on the spot, never blocked. Fixed twice over: false positives only on the
    # carpet (sim2d/sensors.py), and the penalty goalie scans after 0.5 s unseen (behaviour).
    res = simulate("penalty", seed=2, out=tmp_path / "p.mcap", shots=5)
    t = res.trials[4]
    assert t["aimed"] == "left" and t["goalie_action"] == "dive_left" and t["saved"], t


@pytest.mark.parametrize("name,params", [("patrol", {"trials": 2}), ("teamball", {"seconds": 6.0}),
                                         ("match", {"minutes": 0.25})])
def test_scenarios_run_and_replay(tmp_path, name, params):
    p = tmp_path / f"{name}.mcap"
    res = simulate(name, seed=3, out=p, **params)
    assert res.trials and res.summary and not res.interrupted
    checked, bad = _replay_mismatches(p, preset())
    assert checked > 0 and bad == 0


def test_squat_variants(tmp_path):
    res = simulate("squat", seed=1, out=tmp_path / "s.mcap", variant="both")
    s = res.summary
    assert s["tests"] == 66
    assert s["foot_forward"]["held"] < s["naive"]["held"]
    assert s["foot_forward"]["shot_forward"] > 0


def test_patrol_classification():
    from sim2d.scenarios.patrol import classify
    assert classify(-2600.0, 0.0, 0.0, -1000.0, 0.0)["category"] == "correct"
    assert classify(-2600.0, 0.0, math.pi, -1000.0, 0.0)["category"] == "incorrect_heading"
    assert classify(-2000.0, 0.0, 0.0, -1000.0, 0.0)["category"] == "out_of_position"
    assert classify(-2000.0, 0.0, math.pi, -1000.0, 0.0)["category"] == "incorrect_both"


def test_the_goalie_plays_on_the_logs_field(tmp_path):
    """spl2020 (goal line at -4500): targets and posts follow the field, not the 2011
    constants (the goalie used to patrol at x = -2600), and the replay reads the field from
    the log's metadata, so it reproduces the online decisions exactly."""
    from offnao.cli.main import main
    from offnao.pipeline import load_config, open_replay
    from replay.io.reader import read_metadata
    log = tmp_path / "p20.mcap"
    simulate("patrol", seed=3, out=log, field="spl2020", trials=2)
    assert read_metadata(log)["offnao"]["field"] == "spl2020"
    targets = {(d.target_x_mm, d.target_y_mm) for r in open_replay(log, load_config(log_field="spl2020"))
               if (d := r.outputs.decision) is not None and d.state in ("patrol", "reposition")
               and d.target_x_mm is not None}
    assert targets and all(x in (-4100.0, -4170.0) for x, _ in targets), targets
    assert main(["replay", str(log), "--check"]) == 0
    # the same log replayed on the wrong field disagrees with what happened
    assert main(["replay", str(log), "--check", "--set", "behaviour.field=spl2011"]) == 1
