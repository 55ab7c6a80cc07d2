"""§4.3 penalty goalie: stays at the placed spot, bottom camera only, same block rule, and
keeps the block after it (never moves again)."""

from __future__ import annotations

import dataclasses
import math

import pytest

from behaviour import behaviour_preset, goalie_step

import goalie_kit as k

SEED = behaviour_preset("seed")
PHYS = behaviour_preset("physical")
GOALIE = k.pose(-2950.0, 0.0, 0.0, sd_mm=600.0)    # placed in the goal; localisation poor
SPOT = (-1200.0, 0.0)                               # penalty spot, 1800 mm from the goal line


def pstep(m, f, ball, cfg=SEED, stance="sit", state="playing"):
    return goalie_step(m, k.tick(f, at=GOALIE, stance=stance, phase="penalty_shootout", state=state),
                       ball, k.team(), cfg)


def test_penalty_watches_with_bottom_camera_and_never_walks():
    m = None
    balls = [k.ball_at_field(*SPOT, GOALIE), k.lost_ball(), k.ball_at_field(1000.0, 0.0, GOALIE)]
    for f, b in enumerate(balls):
        m, d = pstep(m, f, b)
        assert d.state == "penalty" and d.head.camera == "bottom" and d.walk is None
        assert d.action in ("sit", "stand")
    m, d = pstep(m, 5, k.lost_ball())
    assert d.head.mode == "scan" and d.head.pitch_rad == pytest.approx(SEED.penalty_scan_pitch_rad)


def test_penalty_never_attacks_or_localises():
    m, d = pstep(None, 0, k.ball(300.0, 0.0, at=GOALIE))   # stationary ball 300 mm away
    assert d.state == "penalty" and d.action == "sit" and d.kick is None


def _shot(speed, aim_y, cfg, n=60):
    """A shot from the spot towards (goal line, aim_y); perfect estimates every frame."""
    ang = math.atan2(aim_y - SPOT[1], -3000.0 - SPOT[0])
    vx, vy = speed * math.cos(ang), speed * math.sin(ang)
    m, out = None, []
    for f in range(n):
        t = f / k.FPS
        fx, fy = SPOT[0] + vx * t, SPOT[1] + vy * t
        if fx <= GOALIE.x_mm:
            break
        b = k.ball_at_field(fx, fy, GOALIE, vx=vx, vy=vy, frame=f)  # robot theta 0: same axes
        m, d = pstep(m, f, b, cfg)
        out.append((t, d))
    t_cross = (GOALIE.x_mm - SPOT[0]) / vx
    return out, t_cross


@pytest.mark.parametrize("speed", [1000.0, 2000.0, 3000.0])
@pytest.mark.parametrize("aim_y, block", [(500.0, "dive_left"), (-450.0, "dive_right"), (30.0, "squat")])
def test_penalty_blocks_with_the_right_action(speed, aim_y, block):
    out, t_cross = _shot(speed, aim_y, PHYS)
    fired = [(t, d) for t, d in out if d.action in ("dive_left", "dive_right", "squat")]
    assert fired and fired[0][1].action == block
    assert fired[0][1].reason.startswith("penalty: ")
    if block != "squat":
        # physical preset: the dive starts >= 0.45 s before the ball reaches the goalie's line
        assert t_cross - fired[0][0] >= 0.45


def test_seed_confirmation_is_too_slow_for_fast_shots_physical_is_not():
    out, t_cross = _shot(3000.0, 550.0, SEED)
    t_seed = next(t for t, d in out if d.action == "dive_left")
    out, _ = _shot(3000.0, 550.0, PHYS)
    t_phys = next(t for t, d in out if d.action == "dive_left")
    assert t_cross - t_seed < 0.45 <= t_cross - t_phys
    assert next(d for t, d in _shot(3000.0, 550.0, SEED)[0] if d.action == "dive_left").confirm_frames == 7


def test_after_block_it_keeps_the_action_forever():
    # a shot to the left until the dive, then anything at all
    ang = math.atan2(500.0, -1800.0)
    m = None
    for f in range(40):
        t = f / k.FPS
        b = k.ball_at_field(SPOT[0] + 2000 * math.cos(ang) * t, SPOT[1] + 2000 * math.sin(ang) * t, GOALIE,
                            vx=2000 * math.cos(ang), vy=2000 * math.sin(ang))
        m, d = pstep(m, f, b)
        if d.action == "dive_left":
            break
    assert m.penalty_block == "dive_left"
    for f2, b in enumerate([k.ball(200.0, 0.0, at=GOALIE), k.lost_ball(), k.ball(600.0, -300.0, -900.0, 0.0, at=GOALIE)]):
        m, d = pstep(m, f + 1 + f2, b, stance="fallen")
        assert d.action == "dive_left" and d.walk is None and "never move" in d.reason


def test_physical_ignores_slow_creep_on_the_spot():
    ball = k.ball_at_field(*SPOT, GOALIE, vx=-100.0, vy=0.0)  # "moving" at 100 mm/s: filter noise
    m = None
    for f in range(10):
        m, d = pstep(m, f, ball, PHYS)
        assert d.action == "sit" and "approach speed" in d.reason


def test_penalty_scans_again_soon_when_the_tracked_ball_is_not_there():
    # sim2d penalty seed 2, shots 4/38/39: one false positive pulled the estimate 90 deg to
    # the side; tracking it for the normal 2 s (ball_lost_frames) never looked at the spot,
    # and the shot was seen 1 m out or not at all. After penalty_lost_frames: scan.
    for cfg in (SEED, PHYS):
        stale = k.ball(500.0, -2600.0, seen=False, frames_since_seen=cfg.penalty_lost_frames + 1, at=GOALIE)
        m, d = pstep(None, 0, stale, cfg)
        assert d.head.mode == "scan" and d.head.camera == "bottom" and d.action == "sit", d.reason
        assert d.head.pitch_rad == pytest.approx(cfg.penalty_scan_pitch_rad)
        assert cfg.penalty_lost_frames < cfg.ball_lost_frames
        fresh = k.ball(1700.0, 0.0, seen=False, frames_since_seen=cfg.penalty_lost_frames, at=GOALIE)
        m, d = pstep(None, 0, fresh, cfg)
        assert d.head.mode == "track"


@pytest.mark.parametrize("stance", ["sit", "stand"])
def test_penalty_scan_pitch_sees_the_spot_in_the_simulated_bottom_camera(stance):
    # Nao convention on both sides: positive HeadPitch looks down, so -0.44 raises the
    # bottom camera's 39.7 deg tilt to ~14.5 deg, whose band holds the spot from sit or stand.
    from sim2d.config import VisionConfig
    from sim2d.sensors import camera_height, in_view
    cam = VisionConfig().bottom
    d = SPOT[0] - (-2920.0)          # the scenario's goalie at goal line + 80 mm
    h = camera_height(stance, cam)
    assert in_view(cam, h, 0.0, SEED.penalty_scan_pitch_rad, d, 0.0, 6500.0)
    assert not in_view(cam, h, 0.0, -SEED.penalty_scan_pitch_rad, d, 0.0, 6500.0)  # sign flipped: no


# The "why not" line of the penalty goalie's non-blocking ticks (behaviour/whynot.py): the
# nearest block is the ball's side before there is a crossing point, and the centre (squat)
# when there is no ball at all. Expected lines worked by hand from the ball placed.
def test_penalty_why_not_when_the_ball_is_stale_or_stationary_names_the_balls_side():
    # kills behaviour.penalty.penalty_step 24, 39, 169, 173 (stale), 39, 186, 190 (stationary)
    stale = k.ball(500.0, -2600.0, seen=False, frames_since_seen=SEED.penalty_lost_frames + 1, at=GOALIE)
    m, d = pstep(None, 0, stale)
    assert d.action == "sit" and d.why_not == f"dive_right not taken: own ball ✗ (unseen {SEED.penalty_lost_frames + 1} frames)"
    for cfg in (SEED, PHYS):
        m, d = pstep(None, 0, k.ball(1200.0, 300.0, at=GOALIE), cfg)     # on the spot, 300 mm to the left
        assert d.action == "sit" and "stationary" in d.reason
        assert d.why_not == "dive_left not taken: own ball ✓, moving ✗ (stationary mode)"


def test_penalty_why_not_without_any_ball_names_the_centre_block():
    # kills behaviour.penalty.penalty_step 41: no ball, no side; even with no squat zone
    # (squat_half_width_mm 0, allowed) the centre is a squat, not a dive
    for cfg in (SEED, dataclasses.replace(SEED, squat_half_width_mm=0.0)):
        m, d = pstep(None, 0, k.lost_ball(), cfg)
        assert d.why_not == "squat not taken: own ball ✗ (unseen 1000 frames)"
