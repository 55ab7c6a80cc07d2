"""The goalie's decisions field by field (docs/behaviour.md "The decision" and "Rule priority"),
for cases the rest of the suite checked only by state or action (found by mutmut,
docs/testing.md). Every expected value is worked by hand from docs/behaviour.md: the
targets (-2600, 0), (-2670, +-520), the thresholds of the seed preset, and closed-form
geometry."""

from __future__ import annotations

import dataclasses
import math

import msgspec
import pytest

from behaviour import behaviour_preset, goalie_step
from behaviour.common import View
from behaviour.goalie import GoalieMemory
from behaviour.striker import StrikerMemory
from replay.core.records import GoalieDecision, HeadCommand, TeamBall, WalkCommand

import goalie_kit as k

SEED = behaviour_preset("seed")
NS = 1_000_000_000
HOME = k.pose()                     # (-2600, 0, 0), localised
# (why_not is checked by tests/test_whynot.py)
FIELDS = [f for f in msgspec.structs.fields(GoalieDecision) if f.name not in ("frame", "reason", "why_not")]


def _same(got, want) -> bool:
    if isinstance(want, msgspec.Struct):
        return type(got) is type(want) and all(_same(getattr(got, f), getattr(want, f)) for f in want.__struct_fields__)
    if isinstance(want, float):
        return isinstance(got, float) and got == pytest.approx(want, abs=1e-9)
    return got == want and type(got) is type(want)


def check(d: GoalieDecision, **want) -> None:
    """Every field of the decision (but frame and reason) is the wanted one, or its default."""
    for f in FIELDS:
        w = want.get(f.name, f.default)
        assert _same(getattr(d, f.name), w), (f.name, getattr(d, f.name), w)


def step(m, ball, *, at=HOME, team=None, cfg=SEED, t=0.0, frame=0, **tk):
    return goalie_step(m, k.tick(frame, at=at, time_ns=int(round(t * NS)), **tk), ball, team or k.team(), cfg)


def robot_frame(dx, dy, theta):
    return dx * math.cos(theta) + dy * math.sin(theta), -dx * math.sin(theta) + dy * math.cos(theta)


# ------------------------------------------------------------------ find_ball (§4.1.1)
def test_find_ball_head_scans_bottom_then_top_for_exactly_2_s_each():
    m, d = step(None, k.lost_ball(), t=0.0)
    check(d, state="find_ball", action="stand", head=HeadCommand(mode="scan", camera="bottom"))
    assert m.lost_since_ns == 0 and m.state == "find_ball"
    m, d = step(m, k.lost_ball(), t=2.0)               # 2 s of bottom camera are over
    check(d, state="find_ball", action="stand", head=HeadCommand(mode="scan", camera="top"))
    assert "top camera (2.0 s < 4 s)" in d.reason
    m2, d = step(m, k.lost_ball(), t=3.999)
    check(d, state="find_ball", action="stand", head=HeadCommand(mode="scan", camera="top"))


@pytest.mark.parametrize("theta, osc, turn_dir", [
    (0.3, 0, -1),                                        # positive heading: start right
    (-0.3, 0, 1),                                        # negative: start left
    (math.radians(60.0) - 0.1, 1, -1),                   # turning left, reached +60 deg - tolerance: reverse
    (math.radians(60.0) - 0.11, 1, 1),                   # not yet
    (-math.radians(60.0) + 0.1, -1, 1),                  # turning right, reached -60 deg + tolerance
    (-math.radians(60.0) + 0.11, -1, -1),
])
def test_find_ball_oscillates_by_heading_after_4_s(theta, osc, turn_dir):
    at = k.pose(-2600.0, 100.0, theta)
    m = GoalieMemory(lost_since_ns=0, osc_dir=osc, state="find_ball")
    m, d = step(m, k.lost_ball(), at=at, t=4.0)
    amp = math.radians(60.0)
    check(d, state="find_ball", action="walk", head=HeadCommand(mode="scan", camera="top"),
          walk=WalkCommand(forward_mm=0.0, left_mm=0.0, turn_rad=turn_dir * amp - theta),
          target_x_mm=-2600.0, target_y_mm=100.0, target_theta_rad=turn_dir * amp)
    assert m.osc_dir == turn_dir
    assert f"turn {'left' if turn_dir > 0 else 'right'} towards {60 * turn_dir:+d} deg" in d.reason


def test_find_ball_without_a_pose_only_scans():
    m = GoalieMemory(lost_since_ns=0, last_scan_ns=0)     # scanned 5 s ago: no rule-2 scan yet
    m, d = step(m, k.lost_ball(), no_pose=True, t=5.0)
    check(d, state="find_ball", action="stand", head=HeadCommand(mode="scan", camera="top"))
    assert d.reason.startswith("find_ball: ball unseen 1000 frames, no team ball: no pose")


# ------------------------------------------------------------------ game states (rule 2)
def test_game_not_playing_stands_and_forgets_attack_scan_and_block():
    busy = GoalieMemory(attacking=True, striker=StrikerMemory("kick_side", 3, 1), localise_start_ns=5,
                        localise_rule=2, confirm_action="squat", confirm_count=4, block_action="squat", block_ns=7)
    m, d = step(busy, k.lost_ball(), state="set")
    check(d, state="find_ball", action="stand", head=HeadCommand(mode="scan", camera="top"))
    assert d.reason == "game state set: stand still, head scan"
    assert (m.attacking, m.striker, m.localise_start_ns, m.localise_rule) == (False, None, None, 0)
    assert (m.confirm_action, m.confirm_count, m.block_action, m.block_ns) == (None, 0, None, None)
    b = k.ball(3000.0, 0.0)
    m, d = step(busy, b, state="initial")
    check(d, state="track_ball", action="stand", head=HeadCommand(mode="track", camera="top", yaw_rad=0.0))
    assert d.reason == "game state initial: stand still, track the own ball"
    assert m.state == "track_ball" and m.posture == "stand"


def test_game_ready_repositions_to_the_goal_centre_and_stands_there():
    m, d = step(None, k.lost_ball(), state="ready")
    check(d, state="reposition", action="stand", head=HeadCommand(mode="scan", camera="top"),
          target_x_mm=-2600.0, target_y_mm=0.0, target_theta_rad=0.0)
    assert d.reason.startswith("reposition (game state ready): at the goal centre, 0 mm < 100 mm")
    away = k.pose(-2000.0, 800.0, 0.0)
    m, d = step(None, k.lost_ball(), at=away, state="ready")
    assert d.state == "reposition" and d.action == "walk" and "(game state ready)" in d.reason


# ------------------------------------------------------------------ reposition (§4.1.6)
def test_reposition_far_walks_turning_towards_the_centre_target():
    at = k.pose(-1500.0, 1500.0, 0.4)                   # outside the box
    m, d = step(None, k.lost_ball(), at=at)
    tx, ty = -2600.0, 0.0
    f, l = robot_frame(tx - at.x_mm, ty - at.y_mm, 0.4)
    turn = math.remainder(math.atan2(ty - at.y_mm, tx - at.x_mm) - 0.4, 2 * math.pi)
    check(d, state="reposition", action="walk", head=HeadCommand(mode="scan", camera="top"),
          walk=WalkCommand(forward_mm=f, left_mm=l, turn_rad=turn), target_x_mm=tx, target_y_mm=ty,
          target_theta_rad=0.0)
    assert m.reposition and m.reposition_why == "pose (-1500, 1500) outside the goal box"
    assert "walk to the goal centre (-2600, 0), 1860 mm / heading error 23 deg" in d.reason


def test_reposition_near_turns_to_face_the_field_and_keeps_its_region():
    at = k.pose(-2600.0, -900.0, -0.5)                  # 900 mm < 1 m from the target
    m0 = GoalieMemory(reposition=True, reposition_why="after fallen", region="right")
    m, d = step(m0, k.lost_ball(), at=at)
    f, l = robot_frame(0.0, 900.0, -0.5)
    check(d, state="reposition", action="walk", head=HeadCommand(mode="scan", camera="top"),
          walk=WalkCommand(forward_mm=f, left_mm=l, turn_rad=0.5), target_x_mm=-2600.0, target_y_mm=0.0,
          target_theta_rad=0.0, region="right")
    assert d.reason.startswith("reposition (after fallen): walk to the goal centre")


@pytest.mark.parametrize("dy, theta_deg, done", [
    (99.0, 19.0, True), (100.0, 19.0, False), (50.0, 20.0, False), (50.0, -19.9, True),
])
def test_reposition_arrives_strictly_within_100_mm_and_20_deg(dy, theta_deg, done):
    at = k.pose(-2600.0, dy, math.radians(theta_deg))
    m0 = GoalieMemory(reposition=True, reposition_why="after getup", region="left")
    m, d = step(m0, k.lost_ball(), at=at)
    if done:
        assert (m.reposition, m.reposition_why, m.region) == (False, "", "centre")
        assert d.state == "find_ball"
    else:
        assert m.reposition and m.reposition_why == "after getup" and d.state == "reposition"

# ------------------------------------------------------------------ attack (§4.1.5)
def _lineup(bx, by, goal=(3000.0, 0.0), behind=180.0):
    g = math.atan2(goal[1] - by, goal[0] - bx)
    return bx - behind * math.cos(g), by - behind * math.sin(g), g


def test_attack_walks_to_the_strikers_line_up_point():
    b = k.ball(600.0, 300.0)                                    # stationary, 671 mm: near
    m, d = step(None, b)
    lx, ly, g = _lineup(-2000.0, 300.0)
    check(d, state="attack", action="walk",
          head=HeadCommand(mode="track", camera="bottom", yaw_rad=math.atan2(300.0, 600.0)),
          walk=WalkCommand(forward_mm=lx + 2600.0, left_mm=ly, turn_rad=math.atan2(ly, lx + 2600.0)),
          target_x_mm=lx, target_y_mm=ly, target_theta_rad=g)
    assert d.reason.startswith("attack: ball stationary, 671 mm < 800 mm; goalie: approach")
    assert m.attacking and m.striker == StrikerMemory("kick_forward", 1_000_000, 0)


def test_attack_kick_then_cooldown_stand():
    b = k.ball(180.0, 0.0)
    m, d = step(None, b)
    check(d, state="attack", action="kick_forward", kick="kick_forward",
          head=HeadCommand(mode="track", camera="bottom", yaw_rad=0.0),
          target_x_mm=-2600.0, target_y_mm=0.0, target_theta_rad=0.0)
    assert m.kicks == 1 and m.striker == StrikerMemory("kick_forward", 0, 1) and m.attacking
    m, d = step(m, b, t=1 / 30, frame=1)
    check(d, state="attack", action="stand", head=HeadCommand(mode="track", camera="bottom", yaw_rad=0.0),
          target_x_mm=-2600.0, target_y_mm=0.0, target_theta_rad=0.0)
    assert m.kicks == 1 and m.striker == StrikerMemory("kick_forward", 1, 1)


@pytest.mark.parametrize("posture, region, yaw_cfg, action, yaw", [
    (None, None, 1.0, "stand", 1.0),
    ("sit", "right", 1.0, "none", -1.0),
    ("tall", "left", 0.5, "none", 0.5),
])
def test_attack_lined_up_but_lost_asks_to_localise_keeping_the_posture(posture, region, yaw_cfg, action, yaw):
    cfg = dataclasses.replace(SEED, localise_side_yaw_rad=yaw_cfg)
    at = k.pose(sd_mm=900.0)
    m0 = GoalieMemory(posture=posture, region=region, ball_region=region)
    m, d = step(m0, k.ball(180.0, 0.0, at=at), at=at, cfg=cfg)
    check(d, state="localise", action=action, head=HeadCommand(mode="localise_scan", camera="top", yaw_rad=yaw),
          target_x_mm=-2600.0, target_y_mm=0.0, target_theta_rad=0.0)
    assert "pose sd 900 mm >= 800 mm: localise before kicking" in d.reason
    assert m.attacking and m.kicks == 0


def test_attack_uses_the_goalies_lowered_kick_thresholds():
    at = k.pose(sd_mm=500.0)                                    # 500 mm: above the striker's 300, below 800
    m, d = step(None, k.ball(180.0, 0.0, at=at), at=at)
    assert d.action == "kick_forward" and d.kick == "kick_forward"
    th = math.radians(20.0)                                     # 20 deg off: above 15, below 30
    at = k.pose(theta=th)
    m, d = step(None, k.ball_at_field(-2600.0 + 180.0, 0.0, at), at=at)
    assert d.action == "kick_forward"


def test_attack_between_the_posts_never_side_kicks():
    at = k.pose(-2900.0, 0.0, -math.pi / 2)                     # between the posts, facing right
    m, d = step(None, k.ball(180.0, 0.0, at=at), at=at)
    assert d.state == "attack" and d.action == "walk" and d.kick is None
    assert "(between the posts: no side kick)" in d.reason
    at = k.pose(-2900.0, -800.0, -math.pi / 2)                  # beside the posts: the side kick is fine
    m, d = step(None, k.ball(180.0, 0.0, at=at), at=at)
    assert d.action == "kick_side" and d.kick == "kick_side"


def test_attack_hysteresis_grows_both_rules_by_the_exit_margin():
    near = k.ball(900.0, 0.0)                                   # 900 mm: > 800, < 1000
    assert step(None, near)[1].state != "attack"
    m, d = step(GoalieMemory(attacking=True), near)
    assert d.state == "attack" and d.reason.startswith("attack: ball stationary, 900 mm < 1000 mm")
    at = k.pose(-2600.0, -1000.0, 0.0)
    box = k.ball_at_field(-1850.0, 600.0, at)                   # x < -2000 + 200 only
    assert step(None, box, at=at)[1].state != "attack"
    m, d = step(GoalieMemory(attacking=True), box, at=at)
    assert d.state == "attack" and "x < -1800 mm and |y| < 1700 mm" in d.reason
    wide = k.ball_at_field(-2100.0, 1600.0, at)                 # |y| < 1500 + 200 only
    assert step(None, wide, at=at)[1].state != "attack"
    assert step(GoalieMemory(attacking=True), wide, at=at)[1].state == "attack"


def test_attack_ends_when_the_ball_leaves_and_the_striker_is_forgotten():
    m0 = GoalieMemory(attacking=True, striker=StrikerMemory("kick_forward", 5, 2))
    m, d = step(m0, k.ball(3000.0, 0.0))
    assert d.state == "track_ball" and m.attacking is False and m.striker is None


def test_attack_stops_a_running_localise_scan():
    m0 = GoalieMemory(localise_start_ns=0, localise_rule=2)
    m, d = step(m0, k.ball(600.0, 0.0), t=1.0)
    assert d.state == "attack" and (m.localise_start_ns, m.localise_rule) == (None, 0)


# ------------------------------------------------------------------ localise (§4.1.3)
LOST = k.pose(sd_mm=400.0)                                      # not localised


def test_localise_rule_1_starts_a_scan_on_the_left_post_keeping_still():
    m0 = GoalieMemory(seen_streak=29, stationary_streak=14)
    b = k.ball(1500.0, 0.0, at=LOST)
    m, d = step(m0, b, at=LOST, t=3.0)
    check(d, state="localise", action="stand", head=HeadCommand(mode="localise_scan", camera="top", yaw_rad=1.0))
    assert d.reason.startswith("localise rule 1: not localised, ball seen 30 >= 30 frames")
    assert ": start scan, left post first; not localised (pos sd 400 mm" in d.reason
    assert (m.localise_start_ns, m.last_scan_ns, m.localise_rule) == (3 * NS, 3 * NS, 1)


def test_localise_scan_continues_on_the_right_post_for_a_right_region():
    m0 = GoalieMemory(localise_start_ns=0, localise_rule=3, region="right", posture="sit")
    m, d = step(m0, k.ball(1500.0, 0.0, at=LOST), at=LOST, t=1.0)
    check(d, state="localise", action="none", head=HeadCommand(mode="localise_scan", camera="top", yaw_rad=-1.0))
    assert d.reason.startswith("localise (rule 3): scan 1.00 s < 4 s, right post first; not localised")
    assert (m.localise_start_ns, m.localise_rule) == (0, 3)


@pytest.mark.parametrize("at, t, ball, note", [
    (HOME, 1.0, k.ball(2500.0, 0.0), "; localise scan done after 1.0 s: localised (pos sd 50 mm < 300 mm"),
    (LOST, 4.0, k.ball(2500.0, 0.0, at=LOST), "; localise scan timed out (4.0 s >= 4 s)"),
    (LOST, 1.0, k.ball(1500.0, 300.0, 500.0, 0.0, at=LOST),
     "; localise scan aborted: ball moving at 1530 mm < 2000 mm"),
])
def test_localise_scan_ends_and_the_deciding_rule_says_why(at, t, ball, note):
    m0 = GoalieMemory(localise_start_ns=0, localise_rule=1, last_scan_ns=0)
    m, d = step(m0, ball, at=at, t=t)
    assert d.state in ("patrol", "defend") and note in d.reason
    assert (m.localise_start_ns, m.localise_rule) == (None, 0)


@pytest.mark.parametrize("ball", [
    k.ball(1500.0, 300.0, at=LOST),                             # own ball near but stationary
    k.ball(2000.0, 0.0, 500.0, 0.0, at=LOST),                   # moving, exactly 2 m: not within
])
def test_localise_scan_is_not_aborted_by_a_still_or_not_near_ball(ball):
    m0 = GoalieMemory(localise_start_ns=0, localise_rule=1, last_scan_ns=0)
    m, d = step(m0, ball, at=LOST, t=1.0)
    assert d.state == "localise" and m.localise_start_ns == 0


def test_localise_rules_3_and_4_apply_only_in_our_half():
    b = k.ball_at_field(0.0, 0.0, LOST)                          # on the halfway line: far half
    m, d = step(None, b, at=LOST)
    assert d.state == "track_ball" and m.localise_rule == 0
    b = k.ball_at_field(-1.0, 0.0, LOST)
    m, d = step(None, b, at=LOST)
    assert d.state == "localise" and m.localise_rule == 3


# ------------------------------------------------------------------ patrol and defend (§4.1.2, §4.1.4)
def test_patrol_walks_to_the_left_target_turning_to_face_a_ball_past_45_deg():
    b = k.ball_at_field(-1900.0, 1100.0, HOME)                  # heading 45 deg from the goal: left
    m, d = step(None, b)
    bearing = math.atan2(1100.0, 700.0)
    f, l = robot_frame(-2670.0 + 2600.0, 520.0, 0.0)
    check(d, state="patrol", action="walk", region="left",
          head=HeadCommand(mode="track", camera="top", yaw_rad=bearing),
          walk=WalkCommand(forward_mm=f, left_mm=l, turn_rad=bearing),
          target_x_mm=-2670.0, target_y_mm=520.0, target_theta_rad=bearing)
    assert d.reason.startswith("patrol: ball heading 45.0 deg > 38 deg: left; walk to left target (-2670, 520), "
                               "525 mm >= 100 mm; ball bearing 58 deg, turning to face it (until < 10 deg)")
    assert (m.ball_region, m.region, m.facing_turn) == ("left", None, True)


def test_patrol_walks_without_turning_while_facing_the_ball():
    b = k.ball_at_field(-600.0, -1950.0, HOME)                  # heading -39.1 deg from the goal: right
    m, d = step(None, b)
    bearing = math.atan2(-1950.0, 2000.0)                       # -44.3 deg relative: within 45
    assert d.state == "patrol" and d.action == "walk" and d.region == "right"
    assert d.walk == WalkCommand(forward_mm=-70.0, left_mm=-520.0, turn_rad=0.0)
    assert (d.target_x_mm, d.target_y_mm, d.target_theta_rad) == pytest.approx((-2670.0, -520.0, 0.0))
    assert f"facing the ball ({abs(math.degrees(bearing)):.0f} deg <= 45 deg)" in d.reason
    assert m.facing_turn is False


def test_patrol_at_the_region_turns_in_place_until_within_10_deg():
    at = k.pose(-2670.0, 520.0, 0.0)
    b = k.ball(866.0, 500.0, at=at)                             # bearing 30 deg; field heading 40.5 deg: left
    m0 = GoalieMemory(region="left", ball_region="left", facing_turn=True)
    m, d = step(m0, b, at=at)
    bearing = math.atan2(500.0, 866.0)
    check(d, state="patrol", action="walk", region="left",
          head=HeadCommand(mode="track", camera="top", yaw_rad=bearing),
          walk=WalkCommand(forward_mm=0.0, left_mm=0.0, turn_rad=bearing),
          target_x_mm=-2670.0, target_y_mm=520.0, target_theta_rad=bearing)
    assert d.reason.startswith("patrol: at left target; ball bearing 30 deg, turning to face it")
    assert m.facing_turn is True and m.region == "left"


def test_face_the_ball_thresholds_are_strict():
    at = k.pose(-2600.0, 0.0, 0.0)
    b = k.ball(1000.0, -1000.0, at=at)                          # exactly -45 deg relative
    m0 = GoalieMemory(ball_region="right")                        # walking to the right target
    m, d = step(m0, b, at=at)
    assert d.state == "patrol" and d.action == "walk" and d.walk.turn_rad == 0.0 and m.facing_turn is False
    cfg = dataclasses.replace(SEED, face_ball_done_deg=45.0)
    m, d = step(msgspec.structs.replace(m0, facing_turn=True), b, at=at, cfg=cfg)
    assert m.facing_turn is True                                 # 45 is not < 45: keep turning


def test_defend_sits_in_position_facing_the_ball_with_the_intercept_so_far():
    b = k.ball(1500.0, 0.0, -500.0, 0.0)                        # coming straight at the robot
    m0 = GoalieMemory(region="centre", ball_region="centre")
    m, d = step(m0, b)
    check(d, state="defend", action="sit", region="centre", rel_intercept_y_mm=0.0, confirm_frames=1,
          head=HeadCommand(mode="track", camera="top", yaw_rad=0.0))
    assert d.reason.startswith("defend: ball 1500 mm < 2000 mm, in position (centre), facing the ball (0 deg <= 45 deg): "
                               "sit; |POI_y| 0 mm <= 100 mm, 1/7 frames: confirming squat")
    assert (m.confirm_action, m.confirm_count) == ("squat", 1)
    still = k.ball(1500.0, 0.0)
    m, d = step(m0, still)
    check(d, state="defend", action="sit", region="centre", head=HeadCommand(mode="track", camera="top", yaw_rad=0.0))
    assert d.reason.endswith("sit; ball stationary: no intercept")
    assert (m.confirm_action, m.confirm_count) == (None, 0)


def test_defend_with_a_team_ball_never_intercepts():
    at = HOME
    team = k.team(-1100.0, 0.0, valid=True)
    m0 = GoalieMemory(region="centre", ball_region="centre", confirm_action="squat", confirm_count=3)
    m, d = step(m0, k.lost_ball(), team=team, at=at)
    tilt = SEED.top_camera_tilt_rad
    check(d, state="defend", action="sit", region="centre",
          head=HeadCommand(mode="fixed", camera="top", yaw_rad=0.0, pitch_rad=math.atan2(480.0, 1500.0) - tilt))
    assert d.reason.endswith("sit; no own ball: no intercept")
    assert (m.confirm_action, m.confirm_count) == (None, 0)


def test_no_intercept_at_exactly_the_defend_distance():
    b = k.ball(2000.0, 0.0, -500.0, 0.0)
    m, d = step(GoalieMemory(region="centre", ball_region="centre"), b)
    check(d, state="patrol", action="stand", region="centre", head=HeadCommand(mode="track", camera="top", yaw_rad=0.0))
    assert (m.confirm_action, m.confirm_count) == (None, 0)
    assert d.reason == "patrol: at centre target (|ball heading| 0.0 deg < 33 deg: centre); ball 2000 mm >= 2000 mm: stand"
    b = k.ball(2500.0, 0.0, -500.0, 0.0)
    m, d = step(GoalieMemory(region="centre", ball_region="centre", confirm_action="squat", confirm_count=2), b)
    assert (m.confirm_action, m.confirm_count) == (None, 0)


def test_goalie_squats_after_7_frames_of_a_ball_straight_at_it_within_1_m():
    b = k.ball(900.0, 0.0, -1000.0, 0.0)
    m = GoalieMemory(region="centre", ball_region="centre")
    for f in range(6):
        m, d = step(m, b, t=f / 30, frame=f)
        assert d.action == "sit" and d.confirm_frames == f + 1
    m, d = step(m, b, t=6 / 30, frame=6)
    check(d, state="defend", action="squat", rel_intercept_y_mm=0.0, confirm_frames=7,
          head=HeadCommand(mode="track", camera="top", yaw_rad=0.0))     # 900 mm: between 800 and 1200, kept
    assert (m.block_action, m.block_ns) == ("squat", int(round(6 / 30 * NS)))


def test_patrol_keeps_the_region_in_the_hysteresis_band():
    b = k.ball_at_field(-3000.0 + 2500.0 * math.cos(math.radians(34.0)), 2500.0 * math.sin(math.radians(34.0)), HOME)
    m, d = step(GoalieMemory(ball_region="left"), b)
    assert m.ball_region == "left" and d.region == "left"
    m, d = step(None, b)
    assert m.ball_region == "centre"


@pytest.mark.parametrize("readjust, off, walks", [(0.5, 200.0, True), (350.0, 350.0, False), (350.0, 351.0, True)])
def test_patrol_readjusts_only_when_pushed_further_than_patrol_readjust_mm(readjust, off, walks):
    cfg = dataclasses.replace(SEED, patrol_readjust_mm=readjust)
    at = k.pose(-2600.0, off, 0.0)
    b = k.ball_at_field(-200.0, 0.0, at)                         # on the centre line, beyond 2 m: centre region
    m, d = step(GoalieMemory(region="centre", ball_region="centre"), b, at=at, cfg=cfg)
    assert (d.action == "walk") is walks
    if walks:
        assert m.region is None and "mm off target: readjust" in d.reason
    else:
        assert d.reason.endswith("mm: stand") and m.region == "centre"


# ------------------------------------------------------------------ the penalty goalie (§4.3)
PHYS = behaviour_preset("physical")
SPOT_GOALIE = k.pose(-2950.0, 0.0, 0.0, sd_mm=600.0)
SHOT = k.ball(1200.0, 300.0, -3000.0, -300.0, at=SPOT_GOALIE)   # crosses the goalie's line at y = 180


def pstep(m, ball, t, cfg=PHYS, state="playing", frame=0, stance="sit"):
    return goalie_step(m, k.tick(frame, at=SPOT_GOALIE, stance=stance, phase="penalty_shootout", state=state,
                                 time_ns=int(round(t * NS))), ball, k.team(), cfg)


def test_penalty_confirms_fires_and_then_holds_the_block():
    head = HeadCommand(mode="track", camera="bottom", yaw_rad=math.atan2(300.0, 1200.0))
    m = None
    for f in range(2):
        m, d = pstep(m, SHOT, f / 30, frame=f)
        check(d, state="penalty", action="sit", head=head, rel_intercept_y_mm=180.0, confirm_frames=f + 1)
        assert d.reason == (f"penalty: stay at the placed spot, sit; POI_y 180 mm > 100 mm, {f + 1}/3 frames: "
                            "confirming dive_left")
        assert (m.state, m.camera, m.confirm_action, m.confirm_count) == ("penalty", "bottom", "dive_left", f + 1)
    m, d = pstep(m, SHOT, 2 / 30, frame=2)
    check(d, state="penalty", action="dive_left", head=head, rel_intercept_y_mm=180.0, confirm_frames=3)
    assert d.reason == "penalty: POI_y 180 mm > 100 mm, ball 1237 mm < 1400 mm, 3/3 frames: dive_left"
    assert (m.penalty_block, m.penalty_block_ns) == ("dive_left", int(round(2 / 30 * NS)))
    m, d = pstep(m, k.lost_ball(), 2 / 30 + 1.5, frame=3)
    check(d, state="penalty", action="dive_left",
          head=HeadCommand(mode="scan", camera="bottom", pitch_rad=PHYS.penalty_scan_pitch_rad))
    assert d.reason == "penalty: blocked with dive_left 1.5 s ago; hold it, never move after the block (§4.3)"
    assert (m.confirm_action, m.confirm_count, m.penalty_block) == (None, 0, "dive_left")


def test_penalty_block_held_from_a_memory_without_its_time():
    m, d = pstep(GoalieMemory(penalty_block="squat", confirm_action="squat", confirm_count=3), SHOT, 9.0)
    assert d.action == "squat" and d.reason.startswith("penalty: blocked with squat 0.0 s ago")
    assert (m.confirm_action, m.confirm_count) == (None, 0)


def test_penalty_new_shot_set_state_forgets_the_block_and_stands():
    m0 = GoalieMemory(penalty_block="dive_left", penalty_block_ns=0, posture="dive_left", confirm_action="squat",
                      confirm_count=2)
    m, d = pstep(m0, SHOT, 3.0, state="set")
    check(d, state="penalty", action="stand", head=HeadCommand(mode="track", camera="bottom",
                                                               yaw_rad=math.atan2(300.0, 1200.0)))
    assert d.reason == "penalty shoot-out, game set: wait at the placed spot"
    assert (m.penalty_block, m.penalty_block_ns, m.confirm_action, m.confirm_count) == (None, None, None, 0)
    assert (m.state, m.posture, m.posture_since_ns) == ("penalty", "stand", 3 * NS)


def test_penalty_stand_to_sit_waits_for_the_dwell():
    m, d = pstep(None, k.ball(1800.0, 0.0, at=SPOT_GOALIE), 0.0, state="set")
    assert d.action == "stand"
    m, d = pstep(m, k.ball(1800.0, 0.0, at=SPOT_GOALIE), 1.0)
    assert d.action == "stand" and d.reason.endswith("; dwell: keep stand 1.0 s < 2 s (wanted sit)")
    assert (m.posture, m.posture_since_ns, m.state) == ("stand", 0, "penalty")


def test_penalty_watch_reasons_and_the_reset_confirmation():
    busy = GoalieMemory(confirm_action="squat", confirm_count=2)
    m, d = pstep(busy, k.lost_ball(), 0.0)
    check(d, state="penalty", action="sit",
          head=HeadCommand(mode="scan", camera="bottom", pitch_rad=PHYS.penalty_scan_pitch_rad))
    assert d.reason == ("penalty: ball not seen (1000 frames): bottom-camera scan, pitch -0.44 rad; "
                        "stay at the placed spot")
    assert (m.confirm_action, m.confirm_count) == (None, 0)
    m, d = pstep(busy, k.ball(1800.0, 0.0, at=SPOT_GOALIE), 0.0)
    check(d, state="penalty", action="sit", head=HeadCommand(mode="track", camera="bottom", yaw_rad=0.0))
    assert d.reason == "penalty: ball stationary at 1800 mm: stay at the placed spot, sit and watch (bottom camera)"
    assert (m.confirm_action, m.confirm_count) == (None, 0)
    m, d = pstep(busy, k.ball(1800.0, 0.0, at=SPOT_GOALIE), 0.0, state="set")
    assert (m.confirm_action, m.confirm_count) == (None, 0)


def test_penalty_field_rule_reports_the_crossing_on_the_goal_line():
    cfg = dataclasses.replace(PHYS, intercept_frame="field")
    m, d = pstep(None, SHOT, 0.0, cfg=cfg)
    check(d, state="penalty", action="sit", head=HeadCommand(mode="track", camera="bottom",
                                                             yaw_rad=math.atan2(300.0, 1200.0)),
          field_intercept_x_mm=-3000.0, field_intercept_y_mm=175.0, confirm_frames=1)


def test_team_ball_at_the_robots_feet_points_the_head_down_at_1_mm():
    team = k.team(-2600.0, 0.0, valid=True)
    m, d = step(GoalieMemory(camera="bottom"), k.lost_ball(), team=team)
    assert d.head == HeadCommand(mode="fixed", camera="bottom", yaw_rad=0.0,
                                 pitch_rad=math.atan2(480.0, 1.0) - SEED.bottom_camera_tilt_rad)


@pytest.mark.parametrize("region, ball_region, y, yaw", [
    ("left", None, -300.0, 0.5), (None, "left", -300.0, 0.5), (None, None, -300.0, -0.5), (None, None, 300.0, 0.5),
    ("right", "left", 300.0, -0.5),
])
def test_localise_scan_looks_at_the_near_post_first(region, ball_region, y, yaw):
    """yaw = +-localise_side_yaw_rad: the region's side (the reached one first, else the
    ball's), else the side of the robot's y."""
    cfg = dataclasses.replace(SEED, localise_side_yaw_rad=0.5)
    at = k.pose(-2600.0, y, 0.0, sd_mm=400.0)
    m0 = GoalieMemory(localise_start_ns=0, localise_rule=2, region=region, ball_region=ball_region)
    m, d = step(m0, k.ball(2500.0, 0.0, at=at), at=at, cfg=cfg, t=1.0)
    assert d.state == "localise" and d.head == HeadCommand(mode="localise_scan", camera="top", yaw_rad=yaw)
    assert f"{'left' if yaw > 0 else 'right'} post first" in d.reason


def test_patrol_stops_turning_within_10_deg_and_remembers_it():
    at = k.pose(-2670.0, 520.0, 0.0)
    b = k.ball(1000.0, 80.0, at=at)                              # 4.6 deg: done turning
    m0 = GoalieMemory(region="left", ball_region="left", facing_turn=True)
    m, d = step(m0, b, at=at)
    assert m.facing_turn is False and "facing the ball (5 deg <= 45 deg)" in d.reason


# ------------------------------------------------------------------ stances, held blocks, memory upkeep (rules 3-5)
def test_not_ready_stance_keeps_the_posture_and_flags_the_reposition():
    busy = GoalieMemory(attacking=True, striker=StrikerMemory(), localise_start_ns=3, localise_rule=1,
                        confirm_action="squat", confirm_count=5, block_action="squat", block_ns=1, posture="sit",
                        posture_since_ns=7)
    m, d = step(busy, k.lost_ball(), stance="fallen", t=1.0)
    check(d, state="reposition", action="none", head=HeadCommand(mode="scan", camera="top"))
    assert d.reason == "stance fallen: not ready, keep; reposition to the goal centre when up"
    assert (m.reposition, m.reposition_why, m.attacking, m.striker) == (True, "after fallen", False, None)
    assert (m.localise_start_ns, m.localise_rule, m.confirm_action, m.confirm_count) == (None, 0, None, 0)
    assert (m.block_action, m.block_ns, m.posture, m.posture_since_ns) == (None, None, "sit", 7)
    m, d = step(None, k.lost_ball(), stance="dive_left")
    assert d.state == "defend" and d.action == "none" and m.reposition_why == "after dive_left"


def test_kick_stance_keeps_the_kick_going():
    m, d = step(None, k.ball(180.0, 0.0), stance="kick")
    check(d, state="attack", action="none", head=HeadCommand(mode="track", camera="bottom", yaw_rad=0.0))
    assert d.reason == "kick in progress (stance kick): keep"


def test_a_squat_is_held_squat_hold_s_and_then_the_confirmation_restarts():
    b = k.ball(900.0, 0.0, -1000.0, 0.0)                         # still asking for a squat
    m0 = GoalieMemory(block_action="squat", block_ns=0, confirm_action="squat", confirm_count=7,
                      region="centre", ball_region="centre")
    m, d = step(m0, b, t=1.5)
    check(d, state="defend", action="squat", confirm_frames=7, head=HeadCommand(mode="track", camera="top", yaw_rad=0.0))
    assert d.reason == "squat commanded 1.50 s ago: hold (1.50 s < 2 s)"
    m, d = step(m0, b, t=2.0)                                    # 2 s: the hold is over
    assert d.action != "squat" and (m.block_action, m.block_ns) == (None, None)
    assert (m.confirm_action, m.confirm_count) == ("squat", 1) and not m.reposition
    off = k.pose(-2600.0, 400.0, 0.0)                            # off the centre: a squat asks for no reposition
    m, d = step(m0, k.ball(900.0, 0.0, -1000.0, 0.0, at=off), at=off, t=2.0)
    assert not m.reposition and d.state != "reposition"


def test_an_unreported_dive_is_held_dive_hold_s_then_repositions():
    m0 = GoalieMemory(block_action="dive_left", block_ns=0, confirm_action="dive_left", confirm_count=7)
    m, d = step(m0, k.lost_ball(), t=0.5)
    assert d.state == "defend" and d.action == "dive_left"
    m, d = step(m0, k.lost_ball(), t=1.0, at=k.pose(-2600.0, 400.0, 0.0))
    assert (m.reposition, m.reposition_why) == (True, "dive_left not reported by the motion in 1 s")
    assert d.state == "reposition" and d.reason.startswith("reposition (dive_left not reported by the motion in 1 s)")
    assert (m.confirm_action, m.confirm_count, m.block_action) == (None, 0, None)
    m, d = step(GoalieMemory(block_action="squat"), k.lost_ball(), t=3.0)     # no time: held from now
    assert d.action == "squat" and d.reason.startswith("squat commanded 0.00 s ago")


def test_a_fired_block_stops_attacking_and_scanning():
    b = k.ball(900.0, 0.0, -1000.0, 0.0)
    m0 = GoalieMemory(confirm_action="squat", confirm_count=6, attacking=True, striker=StrikerMemory(),
                      localise_start_ns=0, localise_rule=1)
    m, d = step(m0, b, t=0.5)
    assert d.action == "squat" and (m.block_action, m.block_ns) == ("squat", NS // 2)
    assert (m.attacking, m.striker, m.localise_start_ns, m.localise_rule) == (False, None, None, 0)


def test_an_unreported_dive_outside_the_box_says_why_it_repositions():
    at = k.pose(-1500.0, 1500.0, 0.0)
    m0 = GoalieMemory(block_action="dive_right", block_ns=0)
    m, d = step(m0, k.lost_ball(), at=at, t=1.0)
    assert m.reposition_why == "dive_right not reported by the motion in 1 s"
    assert d.reason.startswith("reposition (dive_right not reported by the motion in 1 s)")


def test_an_earlier_reposition_reason_is_kept_outside_the_box():
    at = k.pose(-1500.0, 1500.0, 0.0)
    m, d = step(GoalieMemory(reposition=True, reposition_why="after getup"), k.lost_ball(), at=at)
    assert d.reason.startswith("reposition (after getup)") and m.reposition_why == "after getup"


def test_track_ball_reports_the_region_reached():
    m, d = step(GoalieMemory(region="left"), k.ball(3000.0, 0.0))
    assert d.state == "track_ball" and d.action == "tall" and d.region == "left"
    assert d.reason == "track_ball: own ball field x 400 mm >= 0 mm (far half): stand tall and track"


def test_without_a_pose_the_goalie_assumes_the_goal_centre_facing_the_field():
    team = k.team(-1500.0, 500.0, valid=True)
    m, d = step(GoalieMemory(last_scan_ns=0), k.lost_ball(), team=team, no_pose=True)
    assert d.head.mode == "fixed" and d.head.yaw_rad == pytest.approx(math.atan2(500.0, 1500.0))


def test_own_ball_is_known_up_to_ball_lost_frames_unseen():
    m, d = step(None, k.ball(3000.0, 0.0, seen=False, frames_since_seen=60))
    assert d.state == "track_ball" and d.head.mode == "track"
    m, d = step(None, k.ball(3000.0, 0.0, seen=False, frames_since_seen=61))
    assert d.state == "find_ball"


@pytest.mark.parametrize("dist, before, after", [(800.0, "top", "top"), (799.0, "top", "bottom"),
                                                 (1200.0, "bottom", "bottom"), (1201.0, "bottom", "top")])
def test_camera_switch_thresholds_are_strict(dist, before, after):
    m, d = step(GoalieMemory(camera=before), k.ball(dist, 0.0, 500.0, 0.0))      # moving away: no attack
    assert m.camera == after and d.head.camera == after


def test_posture_dwell_ends_at_exactly_stance_dwell_s():
    p = HOME
    m0 = GoalieMemory(posture="stand", posture_since_ns=0, region="centre", ball_region="centre")
    m, d = step(m0, k.ball(1500.0, 0.0, at=p), t=2.0)           # wants sit after exactly 2 s of stand
    assert d.action == "sit" and (m.posture, m.posture_since_ns) == ("sit", 2 * NS)
    assert d.reason.endswith("sit; ball stationary: no intercept")


def test_ball_known_resets_the_search_and_unseen_resets_the_streak():
    m, d = step(GoalieMemory(lost_since_ns=5, osc_dir=1, seen_streak=9), k.ball(3000.0, 0.0, seen=False,
                                                                              frames_since_seen=3))
    assert (m.lost_since_ns, m.osc_dir, m.seen_streak) == (None, 0, 0)


# ------------------------------------------------------------------ the robot's own penalty (rule 2)
def _penalised(m, penalised, at, frame=0, **pen):
    from replay.core.records import PenaltyState
    t = msgspec.structs.replace(k.tick(frame, at=at), penalty=PenaltyState(penalised=penalised, **pen))
    return goalie_step(m, t, k.lost_ball(), k.team(), SEED)


def test_a_penalised_goalie_forgets_attack_scan_and_block_and_repositions_after_a_penalty():
    # kills _Step.run mutants 51, 52, 55-58, 60, 62, 63, 66, 68, 79, 80
    m0 = GoalieMemory(attacking=True, striker=StrikerMemory(kicks=2), localise_start_ns=5, localise_rule=2,
                      confirm_action="squat", confirm_count=3, block_action="squat", block_ns=1)
    at = k.pose(-2600.0, 300.0, 0.0)                      # in the box, 300 mm left of the centre target
    m, d = _penalised(m0, True, at, reason="pushing")     # the GameController gives no time left
    check(d, state="penalised", action="stand", head=HeadCommand(mode="scan", camera="top"))
    assert d.reason == "penalised (pushing): stand still; reposition to the goal centre when back (§4.1.6)"
    assert m.attacking is False and m.striker is None
    assert m.localise_start_ns is None and m.localise_rule == 0 and type(m.localise_rule) is int
    assert (m.confirm_action, m.confirm_count, m.block_action, m.block_ns) == (None, 0, None, None)
    assert (m.reposition, m.reposition_why) == (True, "after a penalty")
    m, d = _penalised(m, False, at, frame=1)              # back: walk 300 mm right to (-2600, 0)
    check(d, state="reposition", action="walk", head=HeadCommand(mode="scan", camera="top"),
          walk=WalkCommand(forward_mm=0.0, left_mm=-300.0, turn_rad=0.0),
          target_x_mm=-2600.0, target_y_mm=0.0, target_theta_rad=0.0)
    assert d.reason.startswith("reposition (after a penalty): walk to the goal centre (-2600, 0), 300 mm")


def test_with_no_ball_the_why_not_line_names_the_middle_block_even_with_no_squat_band():
    # no ball, so no side: the nearest block is the squat, also when squat_half_width_mm = 0
    # (kills _Step.intercept mutant 127: a made-up ball y of 1 mm asked for dive_left)
    cfg = dataclasses.replace(SEED, squat_half_width_mm=0.0)
    _, d = step(None, k.lost_ball(1000), cfg=cfg)
    assert d.state == "find_ball"
    assert d.why_not == "squat not taken: own ball ✗ (unseen 1000 frames)"


# ------------------------------------------------------------------ View: what a non-finite input makes
# Kills behaviour.common.View.__init__'s finiteness tests one operand at a time (each of the
# pose's three numbers and the ball's six must each be checked).
@pytest.mark.parametrize("name", ["x_mm", "y_mm", "theta_rad"])
def test_a_non_finite_pose_number_is_no_pose(name):
    cfg = behaviour_preset("physical")
    good = View(k.tick(), k.ball(), _no_team(), cfg)
    assert good.pose_ok and good.loc
    bad_pose = msgspec.structs.replace(k.pose(), **{name: math.nan})
    v = View(k.tick(at=bad_pose), k.ball(), _no_team(), cfg)
    assert not v.pose_ok and not v.loc and (v.px, v.py, v.pth) == (cfg.goal_line_x_mm, 0.0, 0.0)
    assert v.loc_why == "not localised (no pose)"


@pytest.mark.parametrize("name", ["x_mm", "y_mm", "vx_mm_s", "vy_mm_s", "field_x_mm", "field_y_mm"])
@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_a_non_finite_ball_number_is_no_own_ball(name, bad):
    cfg = behaviour_preset("physical")
    good = View(k.tick(), k.ball(800.0, 100.0, -300.0, 0.0), _no_team(), cfg)
    assert good.own and good.seen and good.moving and good.source == "own"
    v = View(k.tick(), msgspec.structs.replace(k.ball(800.0, 100.0, -300.0, 0.0), **{name: bad}), _no_team(), cfg)
    assert not (v.own or v.seen or v.moving or v.stationary) and v.source is None
    assert v.frames_unseen >= cfg.not_seen_while_frames


def _no_team():
    return TeamBall(frame=0, x_mm=0.0, y_mm=0.0, var_mm2=1e12, contributors=[], valid=False)


def test_no_ball_in_view_is_all_zeros():
    """Neither an own ball nor a team ball: the view's ball is at the origin, still, with no
    bearing (what the rules read when the source is None)."""
    cfg = behaviour_preset("physical")
    v = View(k.tick(), k.lost_ball(), _no_team(), cfg)
    assert v.source is None
    assert (v.rx, v.ry, v.fx, v.fy, v.vx, v.vy, v.dist, v.bearing) == (0.0,) * 8
    team = TeamBall(frame=0, x_mm=-1500.0, y_mm=300.0, var_mm2=100.0, contributors=[2], valid=True)
    t = View(k.tick(), k.lost_ball(), team, cfg)           # the team ball: a position, no velocity
    assert t.source == "team" and (t.vx, t.vy) == (0.0, 0.0) and (t.fx, t.fy) == (-1500.0, 300.0)


def test_localised_is_strictly_below_both_limits():
    from behaviour.localise import is_localised
    cfg = behaviour_preset("physical")
    p, th = cfg.localised_pos_sd_mm, cfg.localised_theta_sd_rad
    assert is_localised(cfg, p * 0.99, th * 0.99)
    assert not is_localised(cfg, p, th * 0.99) and not is_localised(cfg, p * 0.99, th)
