"""A hand-made approach of the ball from the left, replayed tick by tick: the goalie walks to
its left patrol target, sits as the ball comes within 2 m, confirms for 7 frames and dives
left once the ball is within 1.4 m, with the expected reasons."""

from __future__ import annotations

import math
import re

from behaviour import behaviour_preset, goalie_step
from replay.core.records import RobotPose

import goalie_kit as k

SEED = behaviour_preset("seed")
WALK_MM_PER_FRAME = 8.0     # a crude walk: 240 mm/s straight towards the target ...
TURN_RAD_PER_FRAME = 0.05   # ... turning at 1.5 rad/s towards the target heading


def _walk(p: RobotPose, d) -> RobotPose:
    if d.action != "walk" or d.target_x_mm is None:
        return p
    dx, dy = d.target_x_mm - p.x_mm, d.target_y_mm - p.y_mm
    n = math.hypot(dx, dy)
    s = min(1.0, WALK_MM_PER_FRAME / n) if n > 0 else 0.0
    dt = d.target_theta_rad - p.theta_rad
    th = p.theta_rad + max(-TURN_RAD_PER_FRAME, min(TURN_RAD_PER_FRAME, dt))
    return k.pose(p.x_mm + dx * s, p.y_mm + dy * s, th)


def _expected_poi(p: RobotPose, bx, by, vx, vy) -> float:
    c, s = math.cos(-p.theta_rad), math.sin(-p.theta_rad)
    x, y = c * (bx - p.x_mm) - s * (by - p.y_mm), s * (bx - p.x_mm) + c * (by - p.y_mm)
    rvx, rvy = c * vx - s * vy, s * vx + c * vy
    return y - x * rvy / rvx


def test_approach_from_the_left_ends_in_dive_left():
    p = k.pose(-2600.0, 0.0, 0.0)              # starts at the centre target
    start = (-800.0, 2000.0)                   # ball on the left of our half (45 deg from goal centre)
    m, log = None, []
    # 1) ball stationary for 3 s while the goalie walks to the left target
    for f in range(90):
        b = k.ball_at_field(*start, p, frame=f)
        m, d = goalie_step(m, k.tick(f, at=p, stance="walk" if log and log[-1].action == "walk" else "stand"),
                           b, k.team(), SEED)
        log.append(d)
        p = _walk(p, d)
    assert log[0].state == "patrol" and log[0].region == "left" and log[0].action == "walk"
    assert "ball heading 42.3 deg > 38 deg: left" in log[0].reason
    assert m.region == "left" and log[-1].action == "stand"
    assert math.hypot(p.x_mm + 2670.0, p.y_mm - 520.0) < 100.0
    assert abs(p.theta_rad - math.atan2(2000.0 - p.y_mm, -800.0 - p.x_mm)) < math.radians(10)  # faces the ball
    # 2) the ball is kicked and rolls towards the goal at 1.5 m/s, aimed 400 mm to the goalie's left
    aim = (p.x_mm - 400.0 * math.sin(p.theta_rad), p.y_mm + 400.0 * math.cos(p.theta_rad))
    dx, dy = aim[0] - start[0], aim[1] - start[1]
    n = math.hypot(dx, dy)
    vx, vy = 1500.0 * dx / n, 1500.0 * dy / n
    dive = None
    for i in range(60):
        f = 90 + i
        t = i / k.FPS
        b = k.ball_at_field(start[0] + vx * t, start[1] + vy * t, p, vx=vx, vy=vy, frame=f)
        m, d = goalie_step(m, k.tick(f, at=p, stance="sit" if log[-1].action == "sit" else "stand"),
                           b, k.team(), SEED)
        log.append(d)
        if d.action.startswith("dive"):
            dive = d
            break
    assert dive is not None
    assert dive.action == "dive_left" and dive.state == "defend" and dive.confirm_frames == 7
    got = re.fullmatch(r"POI_y (\d+) mm > 100 mm, ball 13\d\d mm < 1400 mm, 7/7 frames: dive_left", dive.reason)
    assert got, dive.reason
    poi = _expected_poi(p, start[0] + vx * t, start[1] + vy * t, vx, vy)
    assert 100.0 < poi < 800.0
    assert int(got.group(1)) == round(poi) and abs(dive.rel_intercept_y_mm - poi) < 1e-6
    before = log[-2]
    assert before.state == "defend" and "7/7 frames, but ball" in before.reason and "wait to dive_left" in before.reason
    states = [d.state for d in log]
    assert states.index("defend") > states.index("patrol")
    # the 7 frames of confirmation are visible, 1/7 .. 7/7
    counts = [d.confirm_frames for d in log[90:]]
    assert counts[counts.index(1):counts.index(1) + 7] == [1, 2, 3, 4, 5, 6, 7]
