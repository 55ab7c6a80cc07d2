"""Behaviour the docs promise that the rest of the suite left unchecked (found by mutmut,
docs/testing.md). Expected values are worked by hand from docs/behaviour.md and the report's
rules (§4.1, §4.3): geometry in closed form, never by calling the step a second way."""

from __future__ import annotations

import math

import pytest

from behaviour import StrikerMemory, behaviour_preset, striker_step
from replay.core.records import WalkCommand

SEED = behaviour_preset("seed")
GOAL = (3000.0, 0.0)
STILL = WalkCommand(forward_mm=0.0, left_mm=0.0, turn_rad=0.0)


def robot_frame(dx: float, dy: float, theta: float) -> tuple[float, float]:
    """A field-frame offset seen from a robot heading theta (rotation by -theta, by hand)."""
    return dx * math.cos(theta) + dy * math.sin(theta), -dx * math.sin(theta) + dy * math.cos(theta)


def striker(pose, ball, v=(0.0, 0.0), m=None, goal=GOAL, **kw):
    return striker_step(m, pose, ball, v, goal, SEED, **kw)


# ------------------------------------------------------------------ the striker (§4.1.5, §6.1)
def test_striker_approach_walks_to_the_line_up_point_and_turns_towards_it():
    """Far from the line-up point: walk to it (robot-relative offset) turning towards it;
    the line-up point is 180 mm behind the ball on the ball-goal line."""
    pose = (-400.0, -700.0, 0.5)
    m, c = striker(pose, (1000.0, 500.0))
    gdir = math.atan2(0.0 - 500.0, 3000.0 - 1000.0)
    tx, ty = 1000.0 - 180.0 * math.cos(gdir), 500.0 - 180.0 * math.sin(gdir)
    assert (c.target_x_mm, c.target_y_mm, c.target_theta_rad) == pytest.approx((tx, ty, gdir), abs=1e-9)
    fwd, left = robot_frame(tx - pose[0], ty - pose[1], pose[2])
    assert (c.walk.forward_mm, c.walk.left_mm) == pytest.approx((fwd, left), abs=1e-9)
    assert c.walk.turn_rad == pytest.approx(math.atan2(left, fwd), abs=1e-12)
    assert (c.phase, c.kick, c.kick_dir_rad) == ("approach", None, None)
    assert m == StrikerMemory()                  # nothing kicked, nothing counted
    assert c.reason.startswith("striker: approach") and "kick_forward" in c.reason


def test_striker_line_up_leads_a_moving_ball_by_its_velocity_in_both_axes():
    """§6.1: the line-up is behind where the ball will be after striker_ball_lead_s."""
    _, c = striker((-1500.0, 0.0, 0.0), (0.0, 0.0), v=(400.0, -1000.0))
    px, py = 400.0 * 0.3, -1000.0 * 0.3
    gdir = math.atan2(0.0 - py, 3000.0 - px)
    assert (c.target_x_mm, c.target_y_mm) == pytest.approx((px - 180.0 * math.cos(gdir), py - 180.0 * math.sin(gdir)))
    assert c.target_theta_rad == pytest.approx(gdir)


def test_striker_align_near_the_line_up_point_turns_to_the_kick_heading():
    """Within 400 mm of the line-up point (a 240-320-400 triangle: exactly 400) the robot
    aligns: the turn is the heading error to the kick direction, not the bearing."""
    pose = (820.0 - 240.0, -320.0, 0.3)
    m, c = striker(pose, (1000.0, 0.0))
    assert c.phase == "align" and c.kick is None
    assert c.walk.turn_rad == pytest.approx(-0.3)
    fwd, left = robot_frame(240.0, 320.0, 0.3)
    assert (c.walk.forward_mm, c.walk.left_mm) == pytest.approx((fwd, left))
    assert (c.target_x_mm, c.target_y_mm, c.target_theta_rad) == pytest.approx((820.0, 0.0, 0.0))
    assert m == StrikerMemory()


@pytest.mark.parametrize("ry, side", [(100.0, 1.0), (-100.0, -1.0), (0.0, 1.0)])
def test_striker_goes_round_the_ball_on_its_own_side_of_the_kick_line(ry, side):
    """In front of the ball (between it and the goal): the target is striker_avoid_mm to
    the robot's side of the kick line and striker_behind_mm back (on the line: the left)."""
    pose = (1200.0, ry, 0.2)
    m, c = striker(pose, (1000.0, 0.0))
    assert c.phase == "around" and c.kick is None
    assert (c.target_x_mm, c.target_y_mm, c.target_theta_rad) == pytest.approx((820.0, 300.0 * side, 0.0))
    fwd, left = robot_frame(820.0 - 1200.0, 300.0 * side - ry, 0.2)
    assert (c.walk.forward_mm, c.walk.left_mm) == pytest.approx((fwd, left), abs=1e-9)
    assert c.walk.turn_rad == pytest.approx(math.atan2(left, fwd))
    assert m == StrikerMemory()


def test_striker_goes_round_only_when_near_and_past_the_ball():
    """Behind the ball (more than half striker_behind_mm before it along the kick), or far
    from it (3 x striker_avoid_mm), the robot approaches directly."""
    ball = (1000.0, 0.0)
    assert striker((1000.0 - 80.0, 200.0, 0.0), ball)[1].phase == "around"      # 80 mm before: past -90
    assert striker((1000.0 - 100.0, 600.0, 0.0), ball)[1].phase == "approach"   # 100 mm before
    assert striker((1000.0 + 100.0, 890.0, 0.0), ball)[1].phase == "around"     # 895 mm from the ball
    assert striker((1000.0 + 100.0, 910.0, 0.0), ball)[1].phase == "approach"   # 915 mm > 900 mm
    # oblique kick line (goal up and to the left): "past the ball" is measured along it
    c = striker((600.0, 300.0, 0.0), (0.0, 0.0), goal=(3000.0, 3000.0))[1]
    assert c.phase == "around"
    u = (math.sqrt(0.5), math.sqrt(0.5))
    assert (c.target_x_mm, c.target_y_mm) == pytest.approx((-u[1] * -1.0 * 300.0 - u[0] * 180.0,
                                                            u[0] * -1.0 * 300.0 - u[1] * 180.0))


def test_striker_kick_request_then_cooldown_then_the_next_kick_30_frames_later():
    """One kick request (the robot standing still), then kick_cooldown_frames frames of
    standing still; the memory counts the requests."""
    pose, ball = (0.0, 0.0, 0.0), (180.0, 0.0)
    m, c = striker(pose, ball)
    assert (c.kick, c.kick_dir_rad, c.phase, c.walk) == ("kick_forward", 0.0, "kick", STILL)
    assert (c.target_x_mm, c.target_y_mm, c.target_theta_rad) == pytest.approx((0.0, 0.0, 0.0))
    assert m == StrikerMemory("kick_forward", 0, 1)
    assert c.reason.startswith("striker: ball at (180, 0) mm in the kick box") and c.reason.endswith("kick_forward")
    kicks_at = [0]
    for f in range(1, 61):
        m, c = striker(pose, ball, m=m)
        if c.kick is not None:
            kicks_at.append(f)
            continue
        assert c.phase == "cooldown" and c.walk == STILL and c.kick_dir_rad is None
        assert c.reason.startswith(f"striker: kicked {m.frames_since_kick} < 30 frames ago")
        assert (c.target_x_mm, c.target_y_mm, c.target_theta_rad) == pytest.approx((0.0, 0.0, 0.0))
    assert kicks_at == [0, 30, 60]
    assert m == StrikerMemory("kick_forward", 0, 3)


def test_striker_cooldown_keeps_the_line_up_choice_and_kick_count():
    m0 = StrikerMemory("kick_forward", 3, 2)
    m, c = striker((0.0, -600.0, 0.0), (1000.0, 0.0), m=m0)
    assert (c.phase, c.kick, c.walk) == ("cooldown", None, STILL)
    assert m == StrikerMemory("kick_forward", 4, 2)
    assert (c.target_x_mm, c.target_y_mm, c.target_theta_rad) == pytest.approx((820.0, 0.0, 0.0))


def test_goalie_kick_reason_and_localise_request_stand_still():
    m, c = striker((0.0, 0.0, 0.0), (180.0, 0.0), goalie=True, pose_sd_mm=900.0)
    assert (c.phase, c.kick, c.kick_dir_rad, c.walk) == ("localise", None, None, STILL)
    assert m == StrikerMemory()
    assert c.reason.startswith("goalie: lined up but pose sd 900 mm >= 800 mm")
    m, c = striker((0.0, 0.0, 0.0), (180.0, 0.0), goalie=True)
    assert c.kick == "kick_forward" and c.reason.startswith("goalie: ")
    m, c = striker((0.0, 0.0, 0.0), (180.0, 0.0), goalie=True, m=m)
    assert c.phase == "cooldown" and c.reason.startswith("goalie: kicked 1 < 30")


def test_striker_pose_sd_defaults_to_a_trusted_pose():
    """pose_sd_mm = 0 means "trust it": with the default a lined-up striker kicks, and the
    threshold is strict (kick only when the sd is below kick_loc_sd_mm)."""
    cfg = behaviour_preset("seed")
    import dataclasses
    strict = dataclasses.replace(cfg, kick_loc_sd_mm=0.5)
    _, c = striker_step(None, (0.0, 0.0, 0.0), (180.0, 0.0), (0.0, 0.0), GOAL, strict)
    assert c.kick == "kick_forward"


def test_kick_box_lateral_edge_and_heading_edge_are_inclusive():
    """Kick box |y| <= kick_abs_y_mm and heading error <= kick_angle_deg both include the edge."""
    _, c = striker((0.0, 0.0, 0.0), (180.0, 120.0), goal=(180.0 + 3000.0, 120.0))
    assert c.kick == "kick_forward"
    _, c = striker((0.0, 0.0, 0.0), (180.0, 121.0), goal=(180.0 + 3000.0, 121.0))
    assert c.kick is None
    th = math.radians(15.0)
    ball = (180.0, 0.0)
    goal = (180.0 + 3000.0 * math.cos(th), 3000.0 * math.sin(th))   # kick line at exactly 15 deg
    _, c = striker((0.0, 0.0, 0.0), ball, goal=goal)
    assert c.kick == "kick_forward"


def _side(theta: float, m=None, **kw):
    """Robot at (-2800, 0) turned by theta, the ball 180 mm straight ahead, the goal at +x."""
    ball = (-2800.0 + 180.0 * math.cos(theta), 180.0 * math.sin(theta))
    return striker((-2800.0, 0.0, theta), ball, m=m, **kw)


def _saving_deg(theta: float) -> float:
    """Turning a side kick saves over a forward one, by hand (goal direction along +x)."""
    ball = (-2800.0 + 180.0 * math.cos(theta), 180.0 * math.sin(theta))
    g = math.atan2(-ball[1], 3000.0 - ball[0])
    fwd = abs(math.remainder(g - theta, 2 * math.pi))
    side = abs(math.remainder(g - math.pi / 2 - theta, 2 * math.pi))
    return math.degrees(fwd - side)


def test_side_kick_target_heading_puts_the_goal_to_the_robots_left():
    m, c = _side(-math.pi / 2)
    assert c.kick == "kick_side" and m == StrikerMemory("kick_side", 0, 1)
    assert c.kick_dir_rad == pytest.approx(math.pi / 2) and c.walk == STILL
    ball = (-2800.0, -180.0)
    gdir = math.atan2(0.0 - ball[1], 3000.0 - ball[0])
    assert c.target_theta_rad == pytest.approx(gdir - math.pi / 2)


def test_side_kick_hysteresis_keeps_a_side_line_up_down_to_margin_minus_20_deg():
    """Striker: side chosen above 60 deg of saving; once chosen kept while > 40 deg."""
    th = -math.pi / 2 + math.radians(20.0)       # saves ~50 deg: between 40 and 60
    assert 40.0 < _saving_deg(th) < 60.0
    m, c = _side(th)                               # fresh: forward preferred
    assert m.kick_type == "kick_forward" and "for kick_forward" in c.reason and "<= 60 deg" in c.reason
    m, c = _side(th, m=StrikerMemory(kick_type="kick_side"))
    assert m.kick_type == "kick_side" and "for kick_side" in c.reason and "> 40 deg" in c.reason
    th2 = -math.pi / 2 + math.radians(27.5)      # saves ~35 deg < 40: back to forward
    assert _saving_deg(th2) < 40.0
    m, c = _side(th2, m=StrikerMemory(kick_type="kick_side"))
    assert m.kick_type == "kick_forward" and "<= 40 deg" in c.reason


def test_side_kick_margin_is_strict():
    """A saving of exactly side_kick_angle_deg is not enough (forward preferred)."""
    import dataclasses
    th = -math.pi / 2 + math.radians(20.0)
    s = _saving_deg(th)
    cfg = dataclasses.replace(SEED, side_kick_angle_deg=s)
    ball = (-2800.0 + 180.0 * math.cos(th), 180.0 * math.sin(th))
    m, _ = striker_step(None, (-2800.0, 0.0, th), ball, (0.0, 0.0), GOAL, cfg)
    assert m.kick_type == "kick_forward"
    keep = dataclasses.replace(SEED, side_kick_angle_deg=s + 20.0)
    m, _ = striker_step(StrikerMemory("kick_side"), (-2800.0, 0.0, th), ball, (0.0, 0.0), GOAL, keep)
    assert m.kick_type == "kick_forward"


@pytest.mark.parametrize("deg", [-100.0, -75.0, -60.0, 100.0, 60.0])
def test_kick_choice_follows_the_turning_each_line_up_needs(deg):
    """Side iff the side line-up saves more than 60 deg of turning (worked by hand)."""
    th = math.radians(deg)
    m, _ = _side(th)
    assert m.kick_type == ("kick_side" if _saving_deg(th) > 60.0 else "kick_forward")


def test_striker_accepts_a_robot_pose_record_as_the_pose():
    """robot_field_pose may be (x, y, theta) or a RobotPose (docs/behaviour.md)."""
    from replay.core.records import RobotPose
    p = RobotPose(x_mm=-400.0, y_mm=-700.0, theta_rad=0.5, cov=[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    assert striker(p, (1000.0, 500.0)) == striker((-400.0, -700.0, 0.5), (1000.0, 500.0))
    assert striker(p, (1000.0, 500.0))[1].walk != striker((-400.0, -700.5, 0.5), (1000.0, 500.0))[1].walk


def test_fresh_side_choice_reason_states_the_comparison():
    _, c = _side(-math.pi / 2)
    assert "> 60 deg" in c.reason and "side kick saves 90 deg" in c.reason


@pytest.mark.parametrize("robot, phase", [
    ((300.0, -100.0), "approach"),     # 212 mm before the ball along a 45 deg kick line: behind it
    ((300.0, 1100.0), "around"),       # 636 mm past it along the line
])
def test_past_the_ball_is_measured_along_an_oblique_kick_line(robot, phase):
    _, c = striker((robot[0], robot[1], 0.0), (0.0, 500.0), goal=(3000.0, 3500.0))
    assert c.phase == phase


def test_going_round_starts_exactly_past_half_the_line_up_distance():
    """ahead > -striker_behind_mm / 2, strictly: at exactly -90 mm the robot is still behind."""
    _, c = striker((910.0, 200.0, 0.0), (1000.0, 0.0))
    assert c.phase == "align"


@pytest.mark.parametrize("robot, ball, goal, phase", [
    ((2500.0, 0.0), (1000.0, 0.0), GOAL, "approach"),            # 1500 mm past the ball: far, walk straight
    ((1500.0, 500.0), (1000.0, 500.0), (3000.0, 500.0), "around"),  # 500 mm past it, off the x axis
    ((1540.0, 720.0), (1000.0, 0.0), GOAL, "approach"),           # exactly 900 mm = 3 x avoid: not near
])
def test_going_round_needs_the_robot_within_three_avoid_distances(robot, ball, goal, phase):
    _, c = striker((robot[0], robot[1], 0.0), ball, goal=goal)
    assert c.phase == phase


@pytest.mark.parametrize("robot, ball, goal, side", [
    ((1200.0, 400.0), (1000.0, 500.0), (3000.0, 500.0), -1.0),   # right of the kick line (ball off the x axis)
    ((900.0, 100.0), (1000.0, 0.0), (1000.0, 3000.0), 1.0),      # kick line along +y, robot on its left
])
def test_going_round_picks_the_robots_side_of_any_kick_line(robot, ball, goal, side):
    _, c = striker((robot[0], robot[1], math.pi), ball, goal=goal)   # facing away: no kick, forward line-up
    assert c.phase == "around"
    ux, uy = (goal[0] - ball[0]), (goal[1] - ball[1])
    n = math.hypot(ux, uy)
    ux, uy = ux / n, uy / n
    # the target: avoid_mm along the left normal (times side), behind_mm back along the line
    assert (c.target_x_mm, c.target_y_mm) == pytest.approx((ball[0] - uy * side * 300.0 - ux * 180.0,
                                                            ball[1] + ux * side * 300.0 - uy * 180.0))


def test_striker_memory_keeps_the_kick_count_while_approaching_or_localising():
    m0 = StrikerMemory("kick_forward", 100, 2)
    m, c = striker((-400.0, -700.0, 0.5), (1000.0, 500.0), m=m0)
    assert c.phase == "approach" and m == StrikerMemory("kick_forward", 101, 2)
    m, c = striker((0.0, 0.0, 0.0), (180.0, 0.0), m=m0, pose_sd_mm=1000.0)
    assert c.phase == "localise" and m == StrikerMemory("kick_forward", 101, 2)


def test_kick_choice_measures_the_heading_error_from_the_robots_heading_to_an_oblique_goal():
    """Goal 0.6 rad to the left of the ball, robot facing -90 deg: forward needs ~124 deg of
    turning, side ~34 deg: side (saves ~90 > 60)."""
    rt = -math.pi / 2
    ball = (180.0 * math.cos(rt), 180.0 * math.sin(rt))
    goal = (ball[0] + 3000.0 * math.cos(0.6), ball[1] + 3000.0 * math.sin(0.6))
    m, c = striker((0.0, 0.0, rt), ball, goal=goal)
    fwd = abs(0.6 - rt)
    side = abs(0.6 - math.pi / 2 - rt)
    assert math.degrees(fwd - side) > 60.0
    assert m.kick_type == "kick_side"


def test_goalie_between_the_posts_reason_says_why_there_is_no_side_kick():
    _, c = _side(-math.pi / 2, goalie=True, between_posts=True)
    assert c.kick is None and c.reason.endswith("(between the posts: no side kick)")


# ------------------------------------------------------------------ the intercept (§4.1.4)
from behaviour.intercept import Confirmed, Intercept, confirm_block, intercept_field  # noqa: E402
from behaviour.localise import localise_trigger  # noqa: E402
from behaviour.regions import between_posts, classify_region, in_box  # noqa: E402


def test_field_rule_intercept_is_the_reports_line_crossing_on_the_goal_line():
    """Robot (-2950, 0) facing +x, ball 1200 mm ahead, 300 left, moving (-3000, -300) mm/s:
    the line through the ball meets x = -3000 at y = 300 + 0.1 * (-1250) = 175."""
    ic = intercept_field(SEED, -2950.0, 0.0, 0.0, 1200.0, 300.0, -3000.0, -300.0, 0.0)
    assert ic == Intercept("dive_left", pytest.approx(175.0), math.hypot(1200.0, 300.0),
                           "|field POI_y| 175 mm < 1000 mm, POI robot y 175 mm > 100 mm", "field", -3000.0,
                           approach_mm_s=3000.0, side_y_mm=pytest.approx(175.0))  # facing +x: robot y = field y


def test_field_rule_crossing_does_not_depend_on_t():
    import dataclasses
    cfg = dataclasses.replace(SEED, intercept_t_s=2.0)
    ic = intercept_field(cfg, -2950.0, 0.0, 0.0, 1200.0, 300.0, -3000.0, -300.0, 0.0)
    assert ic.poi_y_mm == pytest.approx(175.0) and ic.action == "dive_left"


def test_field_rule_outside_the_posts_and_not_coming():
    ic = intercept_field(SEED, -2950.0, 0.0, 0.0, 1200.0, 1300.0, -3000.0, 0.0, 0.0)
    assert ic == Intercept(None, pytest.approx(1300.0), math.hypot(1200.0, 1300.0),
                           "|field POI_y| 1300 mm >= 1000 mm: no block", "field", -3000.0, approach_mm_s=3000.0)
    ic = intercept_field(SEED, -2950.0, 0.0, 0.0, 1200.0, 300.0, 100.0, 0.0, 0.0)
    assert ic == Intercept(None, None, math.hypot(1200.0, 300.0),
                           "field x_new -1650 mm >= x_abs -1750 mm: ball not coming", "field", -3000.0,
                           approach_mm_s=-100.0)


@pytest.mark.parametrize("t, vx, coming", [
    (1.0, -150.0, False),    # exactly the minimum approach speed: not faster than it
    (1.0, -151.0, True),
    (2.0, -100.0, False),    # slower than 150 mm/s whatever t is
    (2.0, -160.0, True),
])
def test_field_rule_minimum_approach_speed(t, vx, coming):
    import dataclasses
    cfg = dataclasses.replace(SEED, intercept_t_s=t)
    ic = intercept_field(cfg, -2950.0, 0.0, 0.0, 1000.0, 0.0, vx, 0.0, 150.0)
    assert (ic.action is not None) is coming


def test_confirm_block_records_the_candidate_and_the_fired_block():
    ic = Intercept("squat", 0.0, 900.0, "|POI_y| 0 mm <= 100 mm")
    assert confirm_block(ic, None, 0, 7, 1400.0, 1000.0) == Confirmed(
        None, "squat", 1, "|POI_y| 0 mm <= 100 mm, 1/7 frames: confirming squat")
    assert confirm_block(ic, "squat", 6, 7, 1400.0, 1000.0) == Confirmed(
        "squat", "squat", 7, "|POI_y| 0 mm <= 100 mm, ball 900 mm < 1000 mm, 7/7 frames: squat")


# ------------------------------------------------------------------ regions, box, posts (§4.1.2, §6.3)
def test_region_band_edges():
    assert classify_region(SEED, -38.0, None) == ("right", "ball heading -38.0 deg in the 33-38 deg band, "
                                                           "nearer right: right")
    assert classify_region(SEED, 35.5, None)[0] == "left"          # |h| >= (33 + 38) / 2: the side
    assert classify_region(SEED, 35.4, None)[0] == "centre"
    import dataclasses
    narrow = dataclasses.replace(SEED, region_centre_deg=0.5, region_side_deg=1.5)
    assert classify_region(narrow, 1.0, None)[0] == "left"          # at the midpoint: the side, by sign
    assert classify_region(narrow, 0.7, "right")[0] == "centre"      # other side's region is not kept


def test_goal_box_and_posts_edges():
    assert in_box(SEED, -2400.0, 1100.0) and not in_box(SEED, -2399.5, 0.0) and not in_box(SEED, -2600.0, 1100.5)
    assert between_posts(SEED, -2400.0, 0.0) and between_posts(SEED, -2500.0, 699.0)
    assert not between_posts(SEED, -2500.0, 700.0) and not between_posts(SEED, -2500.0, -900.0)
    assert not between_posts(SEED, -2300.0, 0.0)


def test_rule_2_reason_says_when_the_last_scan_was():
    base = dict(is_localised=False, seen_streak=0, frames_unseen=90, sure_stationary=False, stationary=False,
                patrolling=False, reached_region=False)
    assert localise_trigger(SEED, **base, since_scan_s=None)[1].endswith("90 >= 90 frames, never scanned")
    assert localise_trigger(SEED, **base, since_scan_s=12.0)[1].endswith(
        "90 >= 90 frames, 12.0 s >= 10 s since the last scan")


def test_behaviour_presets_default_and_unknown():
    assert behaviour_preset() == behaviour_preset("physical") != behaviour_preset("seed")
    with pytest.raises(ValueError, match=r"unknown behaviour preset 'nope' \(known: physical, seed\)"):
        behaviour_preset("nope")


def test_behaviour_config_consistency_rules_allow_equality():
    import dataclasses
    for name, value in [("region_centre_deg", 38.0), ("camera_near_mm", 1200.0), ("kick_x_min_mm", 260.0)]:
        dataclasses.replace(SEED, **{name: value})               # equal to the other bound: allowed
    for changes, msg in [({"region_centre_deg": 38.5}, "behaviour.region_centre_deg = 38.5 must not exceed "
                                                       "behaviour.region_side_deg = 38 (the hysteresis band)"),
                         ({"camera_near_mm": 1200.5}, "behaviour.camera_near_mm = 1200.5 must not exceed "
                                                      "behaviour.camera_far_mm = 1200"),
                         ({"kick_x_min_mm": 260.5}, "behaviour.kick_x_min_mm = 260.5 must not exceed "
                                                    "behaviour.kick_x_max_mm = 260")]:
        with pytest.raises(ValueError) as e:
            dataclasses.replace(SEED, **changes)
        assert str(e.value) == msg


def test_pose_sd_from_the_covariance():
    from behaviour.localise import localised, pose_sd
    from replay.core.records import RobotPose

    def p(vx, vy, vt):
        return RobotPose(x_mm=0.0, y_mm=0.0, theta_rad=0.0, cov=[[vx, 0.0, 0.0], [0.0, vy, 0.0], [0.0, 0.0, vt]])

    assert pose_sd(p(0.25, 0.25, 0.0)) == (math.sqrt(0.5), 0.0)
    assert pose_sd(p(0.0, 0.0, 0.25)) == (0.0, 0.5)
    assert pose_sd(p(-1.0, 0.5, 0.1)) == (math.inf, math.inf)
    assert pose_sd(p(1.0, 1.0, -0.1)) == (math.inf, math.inf)
    assert pose_sd(p(math.nan, 1.0, 0.1)) == (math.inf, math.inf)
    assert localised(SEED, math.inf, math.inf) == (False, "not localised (no pose)")


from behaviour.intercept import intercept_robot  # noqa: E402


@pytest.mark.parametrize("t, vx, min_speed, action, why", [
    (1.0, -150.0, 150.0, None, "approach speed 150 mm/s <= 150 mm/s: not coming"),   # exactly the minimum
    (1.0, -151.0, 150.0, "squat", None),
    (2.0, -100.0, 150.0, None, "approach speed 100 mm/s <= 150 mm/s: not coming"),
    (2.0, -160.0, 150.0, "squat", None),
    (1.0, -0.3, 0.5, None, "approach speed 0 mm/s <= 0.5 mm/s: not coming"),
    (1.0, 200.0, 150.0, None, "x_new 1200 mm >= x 1000 mm: ball not coming"),        # receding
    (1.0, 0.0, 150.0, None, "x_new 1000 mm >= x 1000 mm: ball not coming"),
])
def test_robot_rule_minimum_approach_speed_and_reasons(t, vx, min_speed, action, why):
    import dataclasses
    cfg = dataclasses.replace(SEED, intercept_t_s=t)
    ic = intercept_robot(cfg, 1000.0, 0.0, vx, 0.0, min_speed)
    assert ic.action == action and ic.distance_mm == 1000.0
    if why is not None:
        assert ic == Intercept(None, None, 1000.0, why, approach_mm_s=-vx)


# ------------------------------------------------------------------ the decision record (behaviour.common)
def test_the_penalty_goalie_has_no_why_not_line_where_it_considers_no_block():
    # set state, not-ready stance, a held block: the rule is not considered, the line is ""
    # (docs/behaviour.md "Why not"; kills common.decision mutant 2: a non-empty default)
    from behaviour import goalie_step
    from behaviour.goalie import GoalieMemory

    import goalie_kit as k
    phys = behaviour_preset("physical")
    at = k.pose(-2950.0, 0.0, 0.0)
    shot = k.ball(1000.0, 0.0, -1500.0, 0.0, at=at)
    cases = [(None, dict(state="set", stance="sit"), "stand"),
             (None, dict(stance="fallen"), "none"),
             (GoalieMemory(penalty_block="dive_left", penalty_block_ns=0), dict(stance="sit"), "dive_left")]
    for m, tk, action in cases:
        _, d = goalie_step(m, k.tick(0, at=at, phase="penalty_shootout", **tk), shot, k.team(), phys)
        assert (d.state, d.action, d.why_not) == ("penalty", action, ""), tk
