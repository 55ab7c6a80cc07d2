"""find_ball, track_ball, attack, reposition, stance dwell, game states; purity and speed."""

from __future__ import annotations

import dataclasses
import math

import msgspec
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from behaviour import BehaviourConfig, behaviour_preset, goalie_step
from replay.core.records import GoalieDecision

import goalie_kit as k

SEED = behaviour_preset("seed")
STATES = {"find_ball", "track_ball", "patrol", "localise", "defend", "attack", "reposition", "penalty"}
ACTIONS = {"stand", "walk", "sit", "tall", "squat", "dive_left", "dive_right", "kick_forward", "kick_side", "none"}


def step(m, f, p, ball, cfg=SEED, team=None, **tk):
    return goalie_step(m, k.tick(f, at=p, **tk), ball, team or k.team(), cfg)


# ------------------------------------------------------------------ config
def test_presets_and_unknown():
    assert behaviour_preset("seed") == BehaviourConfig()
    phys = behaviour_preset("physical")
    assert phys.penalty_confirm_frames == 3 and phys.confirm_frames == 7
    with pytest.raises(ValueError):
        behaviour_preset("nope")
    with pytest.raises(ValueError):
        dataclasses.replace(SEED, intercept_frame="sideways")


def test_config_is_frozen_plain_scalars():
    for f in dataclasses.fields(BehaviourConfig):
        assert type(getattr(SEED, f.name)) in (float, int, bool, str), f.name
    with pytest.raises(AttributeError):
        SEED.confirm_frames = 3


def test_report_defaults():
    c = SEED
    assert (c.region_side_deg, c.region_centre_deg, c.arrive_mm, c.face_ball_deg) == (38.0, 33.0, 100.0, 45.0)
    assert (c.block_half_width_mm, c.squat_half_width_mm, c.confirm_frames) == (800.0, 100.0, 7)
    assert (c.dive_distance_mm, c.squat_distance_mm, c.defend_distance_mm) == (1400.0, 1000.0, 2000.0)
    assert (c.attack_distance_mm, c.attack_box_x_mm, c.attack_box_abs_y_mm, c.rescan_s) == (800.0, -2000.0, 1500.0, 10.0)


# ------------------------------------------------------------------ dwell (§6.3)
def test_dwell_holds_posture_changes():
    p = k.pose()
    near = k.ball(1500.0, 0.0, at=p, mode="moving")      # defend: sit
    far = k.ball(2500.0, 0.0, at=p, mode="moving")       # patrol in position: stand
    m, d = step(None, 0, p, far)
    assert d.action == "stand"
    m, d = step(m, 1, p, near)                           # stand -> sit: 33 ms after stand: held
    assert d.action == "stand" and "dwell: keep stand" in d.reason and "wanted sit" in d.reason
    f = 59                                               # 59 frames = 1.97 s < 2 s
    m, d = step(m, f, p, near)
    assert d.action == "stand"
    m, d = step(m, 61, p, near)                          # 2.03 s: sit
    assert d.action == "sit" and "dwell" not in d.reason
    m, d = step(m, 62, p, far)                           # sit -> stand held again
    assert d.action == "sit" and "dwell" in d.reason


def test_dwell_never_delays_a_block():
    p = k.pose()
    m, d = step(None, 0, p, k.ball(2500.0, 0.0, at=p, mode="moving"))
    assert d.action == "stand"
    for f in range(1, 8):                                # sit held by the dwell, block confirmed
        m, d = step(m, f, p, k.ball(1300.0, 400.0, -1000.0, 0.0, at=p), stance="stand")
    assert d.action == "dive_left" and d.state == "defend"


# ------------------------------------------------------------------ find_ball (§4.1.1)
@pytest.mark.parametrize("theta, first_turn", [(-0.3, "left"), (0.3, "right"), (0.0, "right")])
def test_find_ball_scans_then_oscillates_by_heading(theta, first_turn):
    p = k.pose(theta=theta)
    m, seen = None, []
    for f in range(0, 200):
        m, d = step(m, f, p, k.lost_ball(frames=100 + f), stance="stand")
        seen.append(d)
    assert all(d.state == "find_ball" for d in seen)
    assert seen[0].head.camera == "bottom" and seen[0].head.mode == "scan" and seen[0].action == "stand"
    assert seen[70].head.camera == "top" and seen[70].action == "stand"
    d = seen[130]
    assert d.action == "walk" and ("turn " + first_turn) in d.reason
    assert (d.walk.turn_rad > 0) is (first_turn == "left")
    # never more than the 2 x 60 deg sweep: no full rotation towards the back of the field
    assert abs(d.walk.turn_rad) <= math.radians(120) + 1e-9


def test_find_ball_oscillation_reverses_at_amplitude():
    m = None
    m, d = step(m, 0, k.pose(theta=-0.2), k.lost_ball(), stance="stand")
    m = msgspec.structs.replace(m, lost_since_ns=-10**10)   # head scans long done
    m, d = step(m, 1, k.pose(theta=-0.2), k.lost_ball())
    assert m.osc_dir == 1
    m, d = step(m, 2, k.pose(theta=math.radians(58)), k.lost_ball())
    assert m.osc_dir == -1 and d.walk.turn_rad < 0
    m, d = step(m, 3, k.pose(theta=math.radians(-58)), k.lost_ball())
    assert m.osc_dir == 1 and d.walk.turn_rad > 0


@pytest.mark.parametrize("deg, left", [(-144.0, True), (144.0, False), (179.0, False), (-100.0, True)])
def test_find_ball_facing_own_goal_turns_back_through_the_front(deg, left):
    # sim2d patrol seed 2: facing its goal at -144 deg, "turn left towards +60 deg" came out
    # as a 156 deg turn to the right (the wrapped difference), through the back of the field.
    m, d = step(None, 0, k.pose(theta=math.radians(deg)), k.lost_ball(), stance="stand")
    m = msgspec.structs.replace(m, lost_since_ns=-10**10)   # head scans long done
    m, d = step(m, 1, k.pose(theta=math.radians(deg)), k.lost_ball())
    assert d.action == "walk" and (d.walk.turn_rad > 0) is left, d.reason
    assert abs(math.radians(deg) + d.walk.turn_rad) <= math.radians(60.0) + 1e-9   # ends at an extreme


# ------------------------------------------------------------------ track_ball (§4.1.1, §4.2.4)
@pytest.mark.parametrize("fx, state", [(0.0, "track_ball"), (1500.0, "track_ball"), (-1.0, "patrol")])
def test_track_ball_far_half(fx, state):
    p = k.pose()
    m, d = step(None, 0, p, k.ball_at_field(fx, 0.0, p, mode="moving"))
    assert d.state == state
    if state == "track_ball":
        assert d.action == "tall" and d.head.mode == "track" and d.head.camera == "top"


# ------------------------------------------------------------------ attack (§4.1.5)
@pytest.mark.parametrize("rel_x, attacks", [(799.0, True), (800.0, False)])
def test_attack_distance_boundary(rel_x, attacks):
    p = k.pose(-2600.0, 0.0, 0.0)
    m, d = step(None, 0, p, k.ball(rel_x, 0.0, at=p))   # field x = -1801 / -1800 > -2000
    assert (d.state == "attack") is attacks


@pytest.mark.parametrize("fx, fy, attacks", [
    (-2100.0, 1400.0, True), (-2100.0, 1500.0, False), (-2000.0, 1000.0, False), (-2001.0, -1499.0, True),
])
def test_attack_box_boundary(fx, fy, attacks):
    p = k.pose(-2600.0, -300.0, 0.0)
    m, d = step(None, 0, p, k.ball_at_field(fx, fy, p))
    assert d.head.mode == "track"
    assert (d.state == "attack") is attacks, d.reason


def test_attack_moving_ball_is_not_attacked():
    p = k.pose()
    m, d = step(None, 0, p, k.ball(500.0, 0.0, -10.0, 0.0, at=p))
    assert d.state != "attack"


def test_attack_kicks_forward_when_lined_up():
    p = k.pose(-2600.0, 0.0, 0.0)
    m, d = step(None, 0, p, k.ball(180.0, 0.0, at=p))
    assert d.state == "attack" and d.action == "kick_forward" and d.kick == "kick_forward"
    assert m.kicks == 1
    m, d = step(m, 1, p, k.ball(180.0, 0.0, at=p))     # cooldown: no second kick request
    assert d.kick is None and d.action == "stand"


def test_attack_lined_up_but_lost_asks_to_localise():
    p = k.pose(-2600.0, 0.0, 0.0, sd_mm=900.0)
    m, d = step(None, 0, p, k.ball(180.0, 0.0, at=p))
    assert d.state == "localise" and d.head.mode == "localise_scan" and d.kick is None


# ------------------------------------------------------------------ reposition (§4.1.6) and stances
@pytest.mark.parametrize("stance", ["fallen", "getup", "dive_left", "dive_right"])
def test_not_ready_stance_keeps_and_then_repositions(stance):
    p = k.pose(-2750.0, 300.0, 0.4)
    ball = k.ball_at_field(1000.0, 0.0, p)
    m, d = step(None, 0, p, ball, stance=stance)
    assert d.action == "none" and m.reposition and stance in d.reason
    m, d = step(m, 1, p, ball, stance="stand")
    assert d.state == "reposition" and d.action == "walk" and (d.target_x_mm, d.target_y_mm) == (-2600.0, 0.0)
    m, d = step(m, 2, k.pose(-2620.0, 10.0, 0.05), ball, stance="stand")    # arrived: done
    assert not m.reposition and d.state == "track_ball"


@pytest.mark.parametrize("x, y, leaves", [(-2250.0, 0.0, False), (-2240.0, 0.0, True), (-2600.0, 1240.0, False),
                                          (-2600.0, 1260.0, True)])
def test_leaving_the_box_triggers_reposition(x, y, leaves):
    p = k.pose(x, y, 0.0)
    m, d = step(None, 0, p, k.ball_at_field(1500.0, 0.0, p))
    assert (d.state == "reposition") is leaves


def test_dive_commanded_is_held_until_the_motion_takes_it():
    p = k.pose()
    m = None
    for f in range(7):
        m, d = step(m, f, p, k.ball(1300.0 - 30 * f, 400.0, -1000.0, 0.0, at=p), stance="sit")
    assert d.action == "dive_left"
    m, d = step(m, 7, p, k.ball(1000.0, 400.0, 1000.0, 0.0, at=p), stance="sit")   # ball now going away
    assert d.action == "dive_left" and "hold" in d.reason
    m, d = step(m, 8, p, k.ball(1000.0, 400.0, 1000.0, 0.0, at=p), stance="dive_left")
    assert d.action == "none" and m.reposition


@pytest.mark.parametrize("game, state, action", [("initial", "track_ball", "stand"), ("set", "track_ball", "stand"),
                                                 ("finished", "track_ball", "stand"), ("ready", "reposition", "walk")])
def test_game_states(game, state, action):
    p = k.pose(-2900.0, 200.0, 0.0)
    m, d = step(None, 0, p, k.ball_at_field(0.0, 0.0, p), state=game)
    assert (d.state, d.action) == (state, action)


def test_no_pose_is_goal_centre_and_not_localised():
    m, d = goalie_step(None, k.tick(0, no_pose=True), k.lost_ball(frames=0), k.team(), SEED)
    assert d.state == "localise" and "no pose" in d.reason


# ------------------------------------------------------------------ purity, floats, speed
def _floats(d: GoalieDecision):
    vals = [d.target_x_mm, d.target_y_mm, d.target_theta_rad, d.rel_intercept_y_mm, d.head.yaw_rad, d.head.pitch_rad]
    if d.walk is not None:
        vals += [d.walk.forward_mm, d.walk.left_mm, d.walk.turn_rad]
    return [v for v in vals if v is not None]


@settings(max_examples=300, deadline=None)
@given(x=st.floats(-4000, 4000), y=st.floats(-3000, 3000), vx=st.floats(-4000, 4000), vy=st.floats(-4000, 4000),
       px=st.floats(-3500, 3500), py=st.floats(-2500, 2500), th=st.floats(-4, 4), sd=st.floats(0, 2000),
       seen=st.booleans(), unseen=st.integers(0, 500), mode=st.sampled_from(["moving", "stationary"]),
       stance=st.sampled_from(["stand", "sit", "walk", "fallen", "getup", "dive_left", "kick", "squat", None]),
       game=st.sampled_from(["playing", "ready", "set"]), phase=st.sampled_from(["normal", "penalty_shootout"]),
       team_ok=st.booleans(), preset=st.sampled_from(["seed", "physical"]), frame_field=st.booleans())
def test_any_input_gives_a_valid_decision(x, y, vx, vy, px, py, th, sd, seen, unseen, mode, stance, game, phase,
                                          team_ok, preset, frame_field):
    cfg = behaviour_preset(preset)
    if frame_field:
        cfg = dataclasses.replace(cfg, intercept_frame="field")
    p = k.pose(px, py, th, sd_mm=sd)
    ball = k.ball(x, y, vx, vy, at=p, mode=mode, seen=seen, frames_since_seen=0 if seen else unseen)
    m = None
    for f in range(3):
        t = k.tick(f, at=p, stance=stance, state=game, phase=phase)
        m2, d = goalie_step(m, t, ball, k.team(500.0, -300.0, valid=team_ok), cfg)
        again = goalie_step(m, t, ball, k.team(500.0, -300.0, valid=team_ok), cfg)
        assert again == (m2, d)                      # deterministic
        assert d.state in STATES and d.action in ACTIONS and d.reason
        assert all(type(v) is float and math.isfinite(v) for v in _floats(d))
        assert d.frame == f
        m = m2


def test_memory_is_frozen_and_not_mutated():
    p = k.pose()
    m, d = step(None, 0, p, k.ball(1200.0, 300.0, -900.0, 0.0, at=p))
    before = msgspec.structs.astuple(m)
    step(m, 1, p, k.ball(1170.0, 300.0, -900.0, 0.0, at=p))
    assert msgspec.structs.astuple(m) == before
    with pytest.raises(AttributeError):
        m.state = "x"


def test_expired_dive_needs_seven_new_frames():
    """A log without motion feedback (stance stays sit): after the dive hold, no instant re-dive."""
    p = k.pose()
    m, acts = None, []
    for f in range(50):
        m, d = step(m, f, p, k.ball(1300.0, 400.0, -100.0, 0.0, at=p), stance="sit")
        acts.append(d.action)
    first = acts.index("dive_left")
    hold = round(SEED.dive_hold_s * k.FPS)
    after = acts[first + hold + 1:]
    assert after[:6] == [a for a in after[:6] if not a.startswith("dive")], acts


def test_a_penalised_goalie_stands_then_repositions_when_back():
    """§4.1.6: 'If the goalie ever left its goal box, say after ... getting penalised, it
    would need to find its way back to the centre of the goals.' The log says when."""
    import msgspec

    from replay.core.records import PenaltyState
    away = k.pose(-1500.0, 2000.0, 1.0)                   # placed at the side line by the referee
    pen = msgspec.structs.replace(k.tick(0, at=away), penalty=PenaltyState(penalised=True, reason="pushing",
                                                                          secs_remaining=30.0))
    m, d = goalie_step(None, pen, k.ball(900.0, 0.0, at=away), k.team(), SEED)
    assert (d.state, d.action) == ("penalised", "stand") and "pushing, 30 s left" in d.reason
    back = msgspec.structs.replace(k.tick(1, at=away), penalty=PenaltyState(penalised=False))
    _, d = goalie_step(m, back, k.lost_ball(), k.team(), SEED)
    assert (d.state, d.action) == ("reposition", "walk") and "after a penalty" in d.reason
    assert (d.target_x_mm, d.target_y_mm) == (SEED.centre_target_x_mm, 0.0)
