"""Robots the camera sees (``VisionRobots``): the simulator's detector, the log topic and its
replay, the stepper and the Rerun points (docs/log-format.md, docs/sim2d.md). The IMM's rule
that uses them: tests/test_imm_seen.py."""

from __future__ import annotations

import math

import msgspec
import numpy as np
import pytest

from offnao.sinks import shapes as draw
from offnao.sinks.rerun.rrd import write_rrd
from replay.core import records as r
from replay.core import topics as tp
from replay.core.geometry import to_robot
from replay.io.reader import LogReader
from sim2d.config import VisionConfig
from sim2d.sensors import Vision

import synthetic


def sighting(x, y):
    return r.RobotSighting(distance_mm=math.hypot(x, y), heading_rad=math.atan2(y, x))


def seen(*points):
    return r.VisionRobots(robots=[sighting(x, y) for x, y in points])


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


def test_the_video_draws_the_robots_a_tick_saw(tmp_path):
    """Every other tick sees a robot standing at field (2500, 1800) mm (away from every other
    mark): the video shows a dot there in the sightings' colour on those frames only."""
    import av
    from test_sink_content import Pixels, near, patch

    from offnao.sinks.video import write_mp4
    from replay.core.field import SPL2011
    size = (960, 640)
    spot = (2500.0, 1800.0)
    rows = []
    for k, res in enumerate(synthetic.make_results(12, robots=(1,), goalie_state_every=10_000)):
        p = res.tick.pose
        rx = ((res.tick.time_ns, seen(to_robot(*spot, p.x_mm, p.y_mm, p.theta_rad)) if k % 2 == 0 else seen()),)
        rows.append(msgspec.structs.replace(res, tick=msgspec.structs.replace(res.tick, robots_rx=rx)))
    path = tmp_path / "s.mp4"
    write_mp4(rows, path, robot=1, size=size)
    with av.open(str(path)) as c:
        frames = [f.to_ndarray(format="rgb24") for f in c.decode(video=0)]
    px = Pixels(SPL2011, size)
    drawn = [near(patch(img, px(spot)), draw.SIGHTED, 40) for img in frames]
    assert drawn == [k % 2 == 0 for k in range(12)], drawn
