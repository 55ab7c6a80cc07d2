"""The striker skill: line up behind the ball towards the goal, kick; goalie flag rules."""

from __future__ import annotations

import math

import pytest

from behaviour import StrikerCommand, StrikerMemory, behaviour_preset, striker_step

CFG = behaviour_preset("seed")
GOAL = (3000.0, 0.0)


def run(pose, ball, v=(0.0, 0.0), m=None, **kw):
    return striker_step(m, pose, ball, v, GOAL, CFG, **kw)


def test_kicks_forward_when_lined_up():
    m, c = run((0.0, 0.0, 0.0), (180.0, 0.0))
    assert isinstance(c, StrikerCommand) and c.kick == "kick_forward" and c.kick_dir_rad == 0.0
    assert c.phase == "kick" and m.kicks == 1 and "kick box" in c.reason
    m, c = run((0.0, 0.0, 0.0), (180.0, 0.0), m=m)
    assert c.kick is None and c.phase == "cooldown"


@pytest.mark.parametrize("bx, kicks", [(79.0, False), (80.0, True), (260.0, True), (261.0, False)])
def test_kick_box_boundary(bx, kicks):
    _, c = run((0.0, 0.0, 0.0), (bx, 0.0))
    assert (c.kick is not None) is kicks


@pytest.mark.parametrize("theta_deg, goalie, kicks", [(14.0, False, True), (16.0, False, False),
                                                      (29.0, True, True), (31.0, True, False)])
def test_heading_tolerance_lower_for_goalie(theta_deg, goalie, kicks):
    th = math.radians(theta_deg)
    _, c = run((0.0, 0.0, th), (180.0, 0.0), goalie=goalie)   # ball-goal line along +x; robot turned
    assert (c.kick is not None) is kicks, c.reason


@pytest.mark.parametrize("sd, goalie, phase", [(299.0, False, "kick"), (300.0, False, "localise"),
                                               (799.0, True, "kick"), (800.0, True, "localise")])
def test_localisation_threshold_lower_for_goalie(sd, goalie, phase):
    _, c = run((0.0, 0.0, 0.0), (180.0, 0.0), goalie=goalie, pose_sd_mm=sd)
    assert c.phase == phase


def test_walks_to_line_up_point_behind_the_ball():
    m, c = run((-1500.0, 500.0, 0.0), (0.0, 0.0))
    assert c.kick is None and c.phase == "approach"
    # line-up point 180 mm behind the ball on the ball-goal line
    assert (c.target_x_mm, c.target_y_mm) == pytest.approx((-180.0, 0.0))
    assert c.walk.forward_mm == pytest.approx(1320.0) and c.walk.left_mm == pytest.approx(-500.0)


def test_goes_round_when_in_front_of_the_ball():
    _, c = run((300.0, 0.0, math.pi), (0.0, 0.0))
    assert c.phase == "around" and c.kick is None


def test_uses_ball_velocity_lead():
    _, c = run((-1500.0, 0.0, 0.0), (0.0, 0.0), v=(1000.0, 0.0))
    assert c.target_x_mm == pytest.approx(1000.0 * CFG.striker_ball_lead_s - 180.0)


def _side_case(theta, **kw):
    """Robot at the goalie's spot, ball 180 mm straight ahead, turned by theta."""
    pose = (-2800.0, 0.0, theta)
    ball = (-2800.0 + 180.0 * math.cos(theta), 180.0 * math.sin(theta))
    return run(pose, ball, **kw)[1]


def test_side_kick_when_it_saves_turning_but_never_for_goalie_between_posts():
    # goal straight along +x; robot facing -90 deg: a side kick (ball to the robot's left) needs no turn
    c = _side_case(-math.pi / 2)
    assert c.kick == "kick_side" and c.kick_dir_rad == pytest.approx(math.pi / 2)
    c = _side_case(-math.pi / 2, goalie=True)                      # saves ~90 deg > 80: allowed off the posts
    assert c.kick == "kick_side"
    c = _side_case(-math.pi / 2 + math.radians(15), goalie=True)   # saves ~75 deg <= 80: forward preferred
    assert c.kick is None and "for kick_forward" in c.reason
    c = _side_case(-math.pi / 2 + math.radians(15))                # the striker side-kicks (75 > 60)
    assert "kick_side" in c.reason
    c = _side_case(-math.pi / 2, goalie=True, between_posts=True)  # between the posts: never
    assert c.kick is None and "between the posts: no side kick" in c.reason


def test_memory_frozen_and_default():
    m = StrikerMemory()
    with pytest.raises(AttributeError):  # frozen (slots) dataclass
        m.kicks = 3
    m2, _ = run((0.0, 0.0, 0.0), (180.0, 0.0), m=m)
    assert m.kicks == 0 and m2.kicks == 1
