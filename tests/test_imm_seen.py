"""The IMM's rule for robots the camera sees: a ball within reach of a robot in the newest robot
detections, while they are young, raises the chain's kick rate (docs/filters.md, "Robots the
camera sees"). The detector, the log topic, the bags and Rerun: tests/test_robot_sightings.py."""

from __future__ import annotations

import dataclasses
import math

import msgspec
import numpy as np

from filters.ball import ball_step
from filters.config import filter_preset
from filters.mates import ball_at_a_seen_robot, held_sightings
from replay.core import records as r
from replay.core.tick import Tick

from kick_kit import frames_to_moving

IMM = filter_preset("imm")
FRAME = 33_333_333
# not the identity: sightings and ball are compared in the robot frame, whatever the pose
POSE = r.RobotPose(x_mm=-2000.0, y_mm=500.0, theta_rad=0.7, cov=[[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1e-4]])


def sighting(x, y):
    return r.RobotSighting(distance_mm=math.hypot(x, y), heading_rad=math.atan2(y, x))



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
    # both coordinates count: the same x on the other side is not at the ball
    assert not ball_at_a_seen_robot(ball, ((1500.0, 100.0 - reach - 20.0),), 0, IMM)
    # within reach means closer than it
    assert not ball_at_a_seen_robot((0.0, 0.0), ((reach, 0.0),), 0, IMM)
    assert ball_at_a_seen_robot((0.0, 0.0), ((reach - 1e-9, 0.0),), 0, IMM)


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


def kicked_at(beside: bool, every=1, late=0):
    """The kicked ball of kick_kit; a robot the camera sees stands 200 mm behind it (detected
    every `every` frames, each detection reaching the filter `late` frames after its capture),
    or none. The first frame called moving."""
    def tick_at(i, x):
        rx = [((i - late) * FRAME, seen((1700.0, 0.0)) if beside else seen())] if i % every == 0 else []
        return tick(i, x, rx)
    return frames_to_moving(tick_at, IMM)


def test_a_seen_robot_at_the_ball_makes_its_kick_found_sooner():
    beside, alone = kicked_at(True), kicked_at(False)
    assert beside is not None and alone is not None
    assert beside < alone, (beside, alone)
    # seen every 3 frames (as a bag's detector publishes only now and then): held between them
    assert kicked_at(True, every=3) == beside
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
