"""§4.1.2 patrol: regions and their 5 degree hysteresis, targets, the walk rotation, arrival
within 100 mm, and turning to the ball only past 45 degrees."""

from __future__ import annotations

import math

import pytest

from behaviour import behaviour_preset, goalie_step
from behaviour.regions import ball_heading_deg, classify_region
from replay.core.geometry import to_robot

import goalie_kit as k

SEED = behaviour_preset("seed")


@pytest.mark.parametrize("heading, previous, expected", [
    (38.1, None, "left"), (38.1, "centre", "left"), (38.1, "right", "left"),
    (-38.1, "centre", "right"), (-38.1, "left", "right"),
    (32.9, "left", "centre"), (-32.9, "right", "centre"), (0.0, None, "centre"),
    # the band 33..38 keeps the current region, both ways
    (38.0, "centre", "centre"), (33.0, "centre", "centre"), (35.0, "centre", "centre"),
    (33.0, "left", "left"), (35.0, "left", "left"), (38.0, "left", "left"),
    (-35.0, "right", "right"), (-35.0, "centre", "centre"),
    # no (or an opposite-side) previous region: the nearer threshold decides
    (36.0, None, "left"), (34.0, None, "centre"), (-36.0, "left", "right"),
])
def test_region_table(heading, previous, expected):
    region, reason = classify_region(SEED, heading, previous)
    assert region == expected
    assert reason.endswith(expected)


def test_hysteresis_sequence_both_ways():
    seq = [(40, "left"), (35, "left"), (34, "left"), (32, "centre"), (35, "centre"), (37.9, "centre"),
           (38.5, "left"), (0, "centre"), (-35, "centre"), (-39, "right"), (-34, "right"), (-32, "centre")]
    prev = None
    for h, want in seq:
        prev, _ = classify_region(SEED, h, prev)
        assert prev == want, (h, want)


def test_heading_is_from_goal_centre():
    assert ball_heading_deg(SEED, -2000.0, 1000.0) == pytest.approx(45.0)
    assert ball_heading_deg(SEED, -3000.0 + 1000.0, -1000.0) == pytest.approx(-45.0)


def _step(m, p, fx, fy, f=0, cfg=SEED, stance="stand"):
    return goalie_step(m, k.tick(f, at=p, stance=stance), k.ball_at_field(fx, fy, p, frame=f, mode="moving",
                                                                          vx=0.0, vy=0.0), k.team(), cfg)


@pytest.mark.parametrize("ball_xy, region, target", [
    ((-1500.0, 1800.0), "left", (-2670.0, 520.0)),
    ((-1500.0, 0.0), "centre", (-2600.0, 0.0)),
    ((-1500.0, -1800.0), "right", (-2670.0, -520.0)),
])
def test_targets_and_walk_command(ball_xy, region, target):
    p = k.pose(-2900.0, 100.0, 0.3)
    m, d = _step(None, p, *ball_xy)
    assert d.state == "patrol" and d.action == "walk" and d.region == region
    assert (d.target_x_mm, d.target_y_mm) == target
    fwd, left = to_robot(target[0], target[1], p.x_mm, p.y_mm, p.theta_rad)
    assert d.walk.forward_mm == pytest.approx(fwd) and d.walk.left_mm == pytest.approx(left)
    assert "walk to " + region in d.reason


@pytest.mark.parametrize("offset, arrived", [(99.0, True), (100.0, False), (150.0, False)])
def test_arrival_within_100mm(offset, arrived):
    p = k.pose(-2670.0 - offset, 520.0, 0.0)
    m, d = _step(None, p, -1000.0, 1800.0)   # ball 3 m away in the left region
    assert (m.region == "left") is arrived
    assert d.action == ("stand" if arrived else "walk")


def test_no_move_until_ball_enters_another_region():
    p = k.pose(-2670.0, 520.0, 0.0)
    m, d = _step(None, p, -1000.0, 1800.0)
    assert m.region == "left" and d.action == "stand"
    # pushed 250 mm off the target: the report's rule does not walk back (same region)
    p2 = k.pose(-2670.0, 270.0, 0.0)
    m, d = _step(m, p2, -1000.0, 1800.0, f=1)
    assert d.action == "stand"
    # the ball rolls into the centre region: walk to the centre target
    m, d = _step(m, p2, -1000.0, 0.0, f=2)
    assert d.action == "walk" and d.region == "centre" and d.target_y_mm == 0.0


def test_physical_readjusts_after_a_push():
    cfg = behaviour_preset("physical")
    p = k.pose(-2670.0, 520.0, 0.0)
    m, d = _step(None, p, -1000.0, 1800.0, cfg=cfg)
    m, d = _step(m, k.pose(-2670.0, 120.0, 0.0), -1000.0, 1800.0, f=1, cfg=cfg)
    assert d.action == "walk" and "readjust" in d.reason


@pytest.mark.parametrize("bearing_deg, turns", [(44.0, False), (46.0, True), (-46.0, True), (-44.0, False)])
def test_turn_to_ball_only_past_45(bearing_deg, turns):
    b = math.radians(bearing_deg)
    # robot at the centre target turned by -bearing; ball straight down the field (centre region)
    p = k.pose(-2600.0, 0.0, -b)
    ball = k.ball_at_field(-100.0, 0.0, p, mode="moving")
    m, d = goalie_step(None, k.tick(0, at=p), ball, k.team(), SEED)
    assert d.region == "centre"
    if turns:
        assert d.action == "walk" and d.walk.turn_rad == pytest.approx(b)
        assert "turning to face it" in d.reason
    else:
        assert d.action == "stand" and d.walk is None


def test_turn_continues_until_within_10_degrees():
    m = None
    for f, deg in enumerate([50.0, 30.0, 11.0, 9.0]):
        p = k.pose(-2600.0, 0.0, -math.radians(deg))
        ball = k.ball_at_field(-100.0, 0.0, p, mode="moving")
        m, d = goalie_step(m, k.tick(f, at=p), ball, k.team(), SEED)
        assert (d.action == "walk") is (deg > 10.0), deg


def test_defend_sits_when_in_position_facing_and_within_2m():
    p = k.pose(-2600.0, 0.0, 0.0)
    for dist, action, state in [(1990.0, "sit", "defend"), (2010.0, "stand", "patrol")]:
        ball = k.ball(dist, 0.0, at=p, mode="moving")
        m, d = goalie_step(None, k.tick(0, at=p), ball, k.team(), SEED)
        assert (d.action, d.state) == (action, state), dist


def test_team_ball_used_when_own_ball_lost():
    p = k.pose(-2600.0, 0.0, 0.0)
    m, d = goalie_step(None, k.tick(0, at=p), k.lost_ball(), k.team(-1500.0, 1800.0, valid=True), SEED)
    assert d.state == "patrol" and d.region == "left"
    assert d.head.mode == "fixed" and d.head.yaw_rad > 0


def test_team_ball_of_only_our_own_estimate_is_not_a_team_ball():
    # The filters' team ball fuses the own estimate too; with no teammate in it, it is the
    # stale own ball we called lost, and following it never started the §4.1.1 search
    # (sim2d patrol: the goalie stared for good at where the previous trial's ball was).
    from replay.core import records as r
    p = k.pose(-2600.0, 0.0, 0.0)
    own_only = r.TeamBall(frame=0, x_mm=-1500.0, y_mm=1800.0, var_mm2=1e4, contributors=[1], valid=True)
    stale = k.ball(1000.0, 500.0, seen=False, frames_since_seen=200, at=p)
    m, d = goalie_step(None, k.tick(0, at=p), stale, own_only, SEED)
    assert d.state == "find_ball" and d.head.mode == "scan"
    with_mate = r.TeamBall(frame=0, x_mm=-1500.0, y_mm=1800.0, var_mm2=1e4, contributors=[1, 2], valid=True)
    m, d = goalie_step(None, k.tick(0, at=p), stale, with_mate, SEED)
    assert d.state == "patrol" and d.head.mode == "fixed"


@pytest.mark.parametrize("camera_dist", [400.0, 700.0])
def test_team_ball_pitch_is_the_joint_angle_for_the_chosen_camera(camera_dist):
    # Nao convention, both sides: positive HeadPitch = looking down; the joint angle is the
    # ray to the ball minus the camera's tilt, so the simulated camera sees that ball.
    from replay.core import records as r
    from sim2d.config import VisionConfig
    from sim2d.sensors import camera_height, in_view
    p = k.pose(-2600.0, 0.0, 0.0)
    tb = r.TeamBall(frame=0, x_mm=-2600.0 + camera_dist, y_mm=0.0, var_mm2=1e4, contributors=[2], valid=True)
    m = None
    for f in range(3):   # near ball: the tracking camera switches to the bottom one
        m, d = goalie_step(m, k.tick(f, at=p), k.lost_ball(), tb, SEED)
    assert d.head.mode == "fixed" and d.head.camera == "bottom"
    cam = VisionConfig().bottom
    assert in_view(cam, camera_height("stand", cam), d.head.yaw_rad, d.head.pitch_rad, camera_dist, 0.0, 6500.0)
