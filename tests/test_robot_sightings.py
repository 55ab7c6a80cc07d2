"""Robots the camera sees (``VisionRobots``): the simulator's detector, the log topic, the IMM's
rule that a ball beside a seen robot is more likely to be kicked, and their Rerun points
(docs/filters.md, "Robots at the ball"; docs/log-format.md)."""

from __future__ import annotations

import dataclasses
import math

import msgspec
import numpy as np
import pytest

from filters.ball import ball_step
from filters.config import filter_preset
from filters.mates import ball_at_a_seen_robot, held_sightings
from offnao.sinks.rerun.rrd import write_rrd
from replay.core import records as r
from replay.core import topics as tp
from replay.core.geometry import to_robot
from replay.core.tick import Tick
from replay.io.reader import LogReader
from sim2d.config import VisionConfig
from sim2d.sensors import Vision

import synthetic

IMM = filter_preset("imm")
FRAME = 33_333_333
POSE = r.RobotPose(x_mm=0.0, y_mm=0.0, theta_rad=0.0, cov=[[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1e-4]])


def sighting(x, y):
    return r.RobotSighting(distance_mm=math.hypot(x, y), heading_rad=math.atan2(y, x))


# ---------------------------------------------------------------- the simulator's detector


def robots(rel, seed=1, **kw):
    vision = Vision(kw.pop("cfg", VisionConfig()))
    args = dict(stance="stand", yaw=0.0, pitch=0.35, yaw_rate=0.0, cameras=("bottom", "top"))
    args.update(kw)
    return vision.robots(np.random.default_rng(seed), rel, **args)


def test_a_robot_ahead_is_seen_where_it_is_and_one_behind_or_far_is_not():
    cfg = VisionConfig(robot_p_detect=1.0)
    ahead = (2000.0, 300.0)
    seen = robots([ahead, (-2000.0, 0.0), (cfg.robot_max_range_mm + 500.0, 0.0)], cfg=cfg)
    assert len(seen) == 1
    d, h = seen[0]
    assert d == pytest.approx(math.hypot(*ahead), abs=5 * (0.05 * 2023 + 10))
    assert h == pytest.approx(math.atan2(ahead[1], ahead[0]), abs=0.15)
    assert (d, h) != pytest.approx((math.hypot(*ahead), math.atan2(ahead[1], ahead[0])), abs=1e-9)  # noisy
    # the head turned away: out of both cameras' view
    assert robots([ahead], cfg=cfg, yaw=2.0) == []
    assert robots([ahead], cfg=cfg, enabled=False) == []


def test_detection_probability_and_a_fixed_number_of_draws():
    ahead = [(1500.0, 0.0)] * 400
    n = len(robots(ahead, cfg=VisionConfig(robot_p_detect=0.5)))
    assert 150 < n < 250, n
    assert robots(ahead[:5], cfg=VisionConfig(robot_p_detect=0.0)) == []
    # what was seen does not change the stream: the same draws, seen or not
    a, b = np.random.default_rng(4), np.random.default_rng(4)
    v = Vision(VisionConfig())
    v.robots(a, [(1500.0, 0.0), (-1500.0, 0.0)], stance="stand", yaw=0.0, pitch=0.35, yaw_rate=0.0,
             cameras=("top",))
    v.robots(b, [(-1500.0, 0.0), (-1500.0, 0.0)], stance="stand", yaw=0.0, pitch=0.35, yaw_rate=0.0,
             cameras=("top",))
    assert a.random() == b.random()


@pytest.fixture(scope="module")
def penalty_log(tmp_path_factory):
    from offnao.cli.main import main
    path = tmp_path_factory.mktemp("sightings") / "pen.mcap"
    assert main(["sim", "penalty", "--shots", "2", "--seed", "2", "--out", str(path)]) == 0
    return path


def test_the_simulated_log_has_each_frame_s_sightings_of_the_kicker(penalty_log):
    """One /robot/1/vision/robots per camera frame, at the frame's time, and each sighting
    where the kicker truly is (the goalie's true pose, the kicker's true position)."""
    vision, robots_msgs, truth = set(), {}, {}
    for m in LogReader(penalty_log):
        assert m.status == "ok"
        if m.topic == tp.robot_topic(1, "vision/ball"):
            vision.add(m.log_time_ns)
        elif m.topic == tp.robot_topic(1, "vision/robots"):
            robots_msgs[m.log_time_ns] = m.record
        elif m.topic.startswith("/truth/robot/"):
            truth.setdefault(m.log_time_ns, {})[int(m.topic.rsplit("/", 1)[1])] = m.record
    assert robots_msgs.keys() == vision
    checked = 0
    for t, rec in robots_msgs.items():
        me, others = truth[t][1], [v for k, v in truth[t].items() if k != 1]
        for s in rec.robots:
            x, y = s.distance_mm * math.cos(s.heading_rad), s.distance_mm * math.sin(s.heading_rad)
            err = min(math.hypot(x - rx, y - ry) for rx, ry in
                      (to_robot(o.x_mm, o.y_mm, me.x_mm, me.y_mm, me.theta_rad) for o in others))
            assert err < 0.3 * s.distance_mm + 100.0, (t, s, err)
            checked += 1
    assert checked > 0.5 * len(robots_msgs)        # the kicker is in view most of the time


def test_the_replay_holds_the_sightings_as_the_simulator_fed_them(penalty_log, capsys):
    """The replayed tick carries the frame's sightings with their log time, so the IMM's
    outputs replay exactly (--check): a replayer that dropped them, or aged them from another
    time, would differ where the kicker stood at the ball."""
    from offnao.cli.main import main
    from offnao.pipeline import load_config, open_replay
    ticks = list(open_replay(str(penalty_log), load_config("imm")))
    assert all(len(res.tick.robots_rx) == 1 for res in ticks)          # one message a frame, not carried over
    assert all(res.tick.robots_rx[0][0] == res.tick.time_ns for res in ticks)
    assert sum(len(res.tick.robots_rx[0][1].robots) for res in ticks) > 0.5 * len(ticks)
    assert main(["replay", str(penalty_log), "--check"]) == 0
    capsys.readouterr()


# ---------------------------------------------------------------- the IMM's rule


def seen(*points):
    return r.VisionRobots(robots=[sighting(x, y) for x, y in points])


def test_a_ball_is_at_a_seen_robot_within_reach_and_while_the_sighting_is_fresh():
    reach, age_ns = IMM.imm_near_reach_mm, round(IMM.imm_seen_robot_age_s * 1e9)
    ball = (1500.0, 100.0)
    near = ((1500.0 + reach - 20.0, 100.0),)
    assert ball_at_a_seen_robot(ball, near, 0, IMM)
    assert not ball_at_a_seen_robot(ball, ((1500.0 + reach + 20.0, 100.0),), 0, IMM)
    assert ball_at_a_seen_robot(ball, ((3000.0, 0.0), (1500.0, 200.0)), 0, IMM)          # any of them
    assert ball_at_a_seen_robot(ball, near, age_ns - 1, IMM)
    assert not ball_at_a_seen_robot(ball, near, age_ns, IMM)                            # stale
    off = dataclasses.replace(IMM, imm_seen_robot_age_s=0.0)
    assert not ball_at_a_seen_robot(ball, near, 0, off)                                 # the rule off
    assert not ball_at_a_seen_robot(ball, near, -1, IMM)                                # from the log's future
    assert not ball_at_a_seen_robot(ball, (), 0, IMM)


def test_the_newest_detections_are_held_in_the_robot_frame_until_the_next():
    t = tick(5, 1500.0, (seen((1000.0, 0.0)), (4 * FRAME, seen((0.0, 2000.0), (-500.0, 0.0)))))
    pts, at = held_sightings(((9.0, 9.0),), 1, t)
    assert at == 4 * FRAME                                                       # its capture time
    assert np.allclose(pts, ((0.0, 2000.0), (-500.0, 0.0)), atol=1e-9)         # the newest message, polar -> x, y
    assert held_sightings(pts, at, tick(6, 1500.0)) == (pts, at)                 # nothing new: held
    assert held_sightings(pts, at, tick(7, 1500.0, (seen(),))) == ((), tick(7, 0.0).time_ns)   # saw none: cleared
    # a sighting that is not finite is left out (a Tick built in code; a log's JSON has none)
    odd = r.VisionRobots(robots=[r.RobotSighting(distance_mm=1000.0, heading_rad=math.inf),
                                 r.RobotSighting(distance_mm=math.nan, heading_rad=0.0), sighting(500.0, 0.0)])
    assert held_sightings((), 0, tick(8, 1500.0, (odd,)))[0] == ((500.0, 0.0),)
    # stamped after the tick (a Tick built in code): aged from the tick
    assert held_sightings((), 0, tick(8, 1500.0, ((9 * FRAME, seen((1.0, 0.0))),)))[1] == 8 * FRAME


def tick(i, ball_x, robots_rx=()):
    """Tick i; each robot-detection message captured at the tick's time unless given as (t_ns, it)."""
    v = r.VisionBall(frame=i, seen=True, distance_mm=ball_x, heading_rad=0.0)
    rx = tuple(m if isinstance(m, tuple) else (i * FRAME, m) for m in robots_rx)
    return Tick(robot=1, frame=i, time_ns=i * FRAME, vision=v, pose=POSE, robots_rx=rx)


def kicked_at(beside: bool, kick_frame=60, v_mm_s=900.0, frames=75, every=1, late=0):
    """A ball still at 1.5 m for 2 s, then kicked away; a robot the camera sees stands 200 mm
    behind it (detected every `every` frames, each detection reaching the filter `late` frames
    after its capture), or none. The first frame called moving."""
    s = None
    for i in range(frames + kick_frame):
        x = 1500.0 + (max(0, i - kick_frame) * v_mm_s / 30.0)
        rx = [((i - late) * FRAME, seen((1700.0, 0.0)) if beside else seen())] if i % every == 0 else []
        s, e = ball_step(s, tick(i, x, rx), IMM)
        if i < kick_frame:
            assert e.mode == "stationary", (i, e.mode_probability)        # still: no false alarm
        elif e.mode == "moving":
            return i - kick_frame
    return None


def test_a_seen_robot_at_the_ball_makes_its_kick_found_sooner():
    beside, alone = kicked_at(True), kicked_at(False)
    assert beside is not None and alone is not None
    assert beside < alone, (beside, alone)
    # seen every 1.5 s (the last sighting 0.5 s old at the kick, the next after it is found):
    # held 0.2 s, then nothing
    assert kicked_at(True, every=45) == alone
    # each sighting captured 0.23 s before it reaches the filter: too old when it arrives
    assert kicked_at(True, late=7) == alone
    assert kicked_at(True, late=5) == beside


def test_without_sightings_the_imm_is_what_it_was():
    """A log without the topic (every log before it existed) and one whose frames saw no robot
    give the same estimates, bit for bit."""
    a = b = None
    for i in range(90):
        x = 1500.0 + max(0, i - 40) * 30.0
        a, ea = ball_step(a, tick(i, x), IMM)
        b, eb = ball_step(b, tick(i, x, (seen(),)), IMM)
        assert msgspec.json.encode(ea) == msgspec.json.encode(eb)


# ---------------------------------------------------------------- Rerun


def test_rerun_draws_each_frame_s_sightings_in_the_field_frame(tmp_path):
    results = synthetic.make_results(12, robots=(1,))
    with_seen = []
    for k, res in enumerate(results):
        t = res.tick
        pts = [(1000.0 + 10 * k, 200.0), (2500.0, -400.0)][: k % 3]
        rx = {7: (seen((1.0, 1.0)), seen()),                                # the newest saw none
              8: (seen((1.0, 1.0), (2.0, 2.0), (3.0, 3.0)), seen(*pts))}.get(k, (seen(*pts),))   # the newest only
        rx = tuple((t.time_ns, m) for m in rx)
        with_seen.append(msgspec.structs.replace(res, tick=msgspec.structs.replace(t, robots_rx=rx)))
    path = tmp_path / "s.rrd"
    write_rrd(with_seen, path)
    rows = synthetic.read_entities(path)["field/robots/1/robots_seen"]
    for k, res in enumerate(with_seen):
        t = res.tick
        drawn = rows.get(t.time_ns, {"positions": []})["positions"]
        want = t.robots_rx[-1][1].robots
        assert len(drawn) == len(want), k
        for (gx, gy), s in zip(drawn, want):
            x, y = s.distance_mm * math.cos(s.heading_rad), s.distance_mm * math.sin(s.heading_rad)
            p = t.pose
            fx = p.x_mm + math.cos(p.theta_rad) * x - math.sin(p.theta_rad) * y
            fy = p.y_mm + math.sin(p.theta_rad) * x + math.cos(p.theta_rad) * y
            assert (gx, gy) == pytest.approx((fx, fy), abs=0.05)


def test_rerun_clears_the_sightings_in_a_batch_that_has_none(tmp_path):
    """Ticks 0-9 see a robot, 10-19 none, written in batches of 10: the second batch's ticks
    show no robot (not the first batch's last point, held on)."""
    results = synthetic.make_results(20, robots=(1,))
    rows = []
    for k, res in enumerate(results):
        rx = ((res.tick.time_ns, seen((1500.0, 0.0)) if k < 10 else seen()),)
        rows.append(msgspec.structs.replace(res, tick=msgspec.structs.replace(res.tick, robots_rx=rx)))
    path = tmp_path / "b.rrd"
    write_rrd(rows, path, flush_every=10)
    drawn = synthetic.read_entities(path)["field/robots/1/robots_seen"]
    assert [len(drawn[res.time_ns]["positions"]) for res in rows] == [1] * 10 + [0] * 10


def test_the_stepper_shows_the_robots_a_tick_saw(penalty_log):
    import io
    from argparse import Namespace

    from offnao.cli.step import run as run_step
    args = Namespace(log=str(penalty_log), robot=1, frame=None, time=None, preset=None, config=None, overrides=[],
                     team="logged")
    out = io.StringIO()
    assert run_step(args, stdin=io.StringIO("n\ns\nq\n"), stdout=out) == 0
    (line,) = [x for x in out.getvalue().splitlines() if x.startswith("  robots_rx")]
    want = next(m.record for m in LogReader(penalty_log) if m.topic == tp.robot_topic(1, "vision/robots")
                and m.log_time_ns > 0)
    shown = line.rsplit("): ", 1)[1]
    assert shown == str([[(round(s.distance_mm, 1), round(s.heading_rad, 4)) for s in want.robots]]), (shown, want)
