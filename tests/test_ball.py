"""filters.ball: each formula of report chapter 3, the scenario tests and the properties."""

from __future__ import annotations

import dataclasses
import math

import msgspec
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from filters import ball as b
from filters import ukf
from filters.ball import ball_step
from filters.config import SEED_FRICTION_PER_S, FilterConfig, filter_preset
from offnao.eval.synth import trajectory
from replay.core import records as r
from replay.core.tick import Tick

PHYS = filter_preset("physical")
SEED = filter_preset("seed")
FRAME = 33_333_333


def tick(i, d=None, h=None, t_ns=None, odo=None, head=None, pose=None, seen=None):
    seen = (d is not None) if seen is None else seen
    v = r.VisionBall(frame=i, seen=seen, distance_mm=d, heading_rad=h)
    return Tick(robot=1, frame=i, time_ns=i * FRAME if t_ns is None else t_ns, vision=v,
                odometry=odo, head=head, pose=pose)


def run(ticks, cfg=PHYS):
    st_, out = None, []
    for t in ticks:
        st_, e = ball_step(st_, t, cfg)
        out.append((st_, e))
    return out


# ---------------------------------------------------------------- config


def test_presets():
    assert SEED.friction_per_s == pytest.approx(0.9 ** 30) == SEED_FRICTION_PER_S
    assert SEED.mode_threshold == 3.5e-3 and SEED.decel_mm_s2 == 0.0
    assert PHYS.decel_mm_s2 == 400.0 and PHYS.friction_per_s == 1.0 and PHYS.mode_threshold == 4.0
    assert PHYS == FilterConfig() and PHYS.preset == "physical" and SEED.preset == "seed"
    with pytest.raises(ValueError):
        filter_preset("nope")
    for f in dataclasses.fields(FilterConfig):
        assert type(getattr(PHYS, f.name)) in (float, int, bool, str), f.name
    with pytest.raises(dataclasses.FrozenInstanceError):
        PHYS.mode_threshold = 1.0  # type: ignore[misc]


def test_override_through_replay_config():
    from offnao.pipeline.config import load_config
    cfg = load_config("physical", overrides=["filters.mode_threshold=0.01", "filters.head_compensation=false"])
    assert cfg.filters.mode_threshold == 0.01 and cfg.filters.head_compensation is False


# ---------------------------------------------------------------- formulas


def test_polar_to_cartesian_and_propagated_R():
    d, h = 2000.0, 0.7
    z, R = b.observation(r.VisionBall(frame=0, seen=True, distance_mm=d, heading_rad=h), 0.0, PHYS)
    assert z.tolist() == pytest.approx([d * math.cos(h), d * math.sin(h)])
    sd, sh = 0.05 * d + 10.0, 0.02
    J = np.array([[math.cos(h), -d * math.sin(h)], [math.sin(h), d * math.cos(h)]])
    expect = J @ np.diag([sd ** 2, sh ** 2]) @ J.T + np.eye(2) * PHYS.r_floor_mm2
    np.testing.assert_allclose(R, expect, rtol=1e-12)
    # head blur adds head_blur_s * angular speed to the heading sigma (only when compensating)
    _, Rb = b.observation(r.VisionBall(frame=0, seen=True, distance_mm=d, heading_rad=0.0), 5.0, PHYS)
    assert Rb[1, 1] == pytest.approx((d * (0.02 + PHYS.head_blur_s * 5.0)) ** 2 + 1.0)
    off = dataclasses.replace(PHYS, head_compensation=False)
    _, Rn = b.observation(r.VisionBall(frame=0, seen=True, distance_mm=d, heading_rad=0.0), 5.0, off)
    assert Rn[1, 1] == pytest.approx((d * 0.02) ** 2 + 1.0)


@pytest.mark.parametrize("d,h", [(None, 0.1), (1000.0, None), (float("nan"), 0.0), (1000.0, float("inf")),
                                 (-5.0, 0.0), (0.0, 0.0), (1e7, 0.0)])
def test_unusable_detections_are_rejected_and_counted(d, h):
    out = run([tick(0, 1000.0, 0.0), tick(1, d, h, seen=True)])
    st1, e1 = out[-1]
    assert st1.rejected == 1 and not e1.seen and e1.frames_since_seen == 1 and e1.valid


def test_friction_per_second_so_dropped_frames_change_nothing():
    s = np.array([[0.0, 0.0, 900.0, -300.0]])
    one = b.fx_moving(s, 1.0, friction_per_s=SEED_FRICTION_PER_S)
    assert one[0, 2:] == pytest.approx([900.0 * 0.9 ** 30, -300.0 * 0.9 ** 30])
    two = b.fx_moving(b.fx_moving(s, 1 / 30, SEED_FRICTION_PER_S), 1 / 30, SEED_FRICTION_PER_S)
    skip = b.fx_moving(s, 2 / 30, SEED_FRICTION_PER_S)
    assert skip[0, 2:] == pytest.approx(two[0, 2:], rel=1e-12)      # velocity: exact
    assert b.fx_moving(s, 1 / 30, SEED_FRICTION_PER_S)[0, :2] == pytest.approx([30.0, -10.0])


def test_linear_deceleration_stops_and_never_reverses():
    s = np.array([[0.0, 0.0, 800.0, 0.0], [0.0, 0.0, 0.0, 0.0], [10.0, 5.0, 0.0, -100.0]])
    out = b.fx_moving(s, 0.5, decel_mm_s2=400.0)
    assert out[0].tolist() == pytest.approx([800 * 0.5 - 0.5 * 400 * 0.25, 0.0, 600.0, 0.0])
    assert out[1].tolist() == [0.0, 0.0, 0.0, 0.0]
    assert out[2].tolist() == pytest.approx([10.0, 5.0 - 100 ** 2 / 800, 0.0, 0.0])   # stopped at v^2/2a
    steps = s
    for _ in range(60):
        steps = b.fx_moving(steps, 1 / 30, decel_mm_s2=400.0)
    assert steps[0].tolist() == pytest.approx([800 ** 2 / 800, 0.0, 0.0, 0.0])


def test_mode_weight_formula():
    x = np.array([0.0, 0.0, 120.0, -40.0])
    P = np.diag([1.0, 1.0, 900.0, 400.0])
    P[2, 3] = P[3, 2] = 150.0
    v = x[2:]
    assert b.mode_weight(x, P) == pytest.approx(float(v @ np.linalg.solve(P[2:, 2:], v)), rel=1e-12)
    assert b.mode_weight(np.zeros(4), P) == 0.0


def test_linear_update_equals_the_ukf_update():
    x = np.array([1000.0, 200.0, 50.0, -30.0])
    P = np.diag([900.0, 700.0, 1e4, 2e4])
    P[0, 2] = P[2, 0] = 300.0
    z, R = np.array([1040.0, 180.0]), np.array([[400.0, 30.0], [30.0, 250.0]])
    xu, Pu = b.linear_update(x, P, z, P[:2, :2] + R)
    wm, wc, c = ukf.merwe_weights(4, 1.0, 2.0, 0.0)
    u = ukf.update(x, P, z, R, b.hx_position, wm, wc, c)
    np.testing.assert_allclose(xu, u.x, rtol=1e-9)
    np.testing.assert_allclose(Pu, u.P, rtol=1e-9, atol=1e-9)


def test_odometry_transform_formula():
    x, P = np.array([1000.0, 0.0, 100.0, 0.0]), np.eye(4)
    xn, Pn, Qo = b.odometry_transform(x, P, 100.0, 50.0, math.pi / 2, PHYS)
    assert xn.tolist() == pytest.approx([-50.0, -900.0, 0.0, -100.0])   # (x-f, y-l) rotated by -turn
    np.testing.assert_allclose(Pn, np.eye(4), atol=1e-12)
    assert Qo[0, 0] == pytest.approx((0.1 * math.hypot(100, 50)) ** 2 + (0.1 * math.pi / 2 * 900) ** 2)


# ---------------------------------------------------------------- scenarios


def test_odometry_keeps_a_field_fixed_ball_while_walking_and_turning():
    """Ball fixed on the field; robot walks forward and turns; unseen from 1 s to 3.5 s."""
    rng = np.random.default_rng(3)
    ball = np.array([2500.0, 400.0])
    results = {}
    for comp in (True, False):
        cfg = dataclasses.replace(PHYS, odometry_compensation=comp)
        px = py = th = fwd = turn = 0.0
        st_, errs_unseen, errs_field = None, [], []
        for i in range(150):
            t = i / 30
            rel = ball - (px, py)
            bx, by = math.cos(th) * rel[0] + math.sin(th) * rel[1], -math.sin(th) * rel[0] + math.cos(th) * rel[1]
            d, h = math.hypot(bx, by), math.atan2(by, bx)
            seen = t < 1.0 or t > 3.5
            pose = r.RobotPose(x_mm=px, y_mm=py, theta_rad=th, cov=[[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1e-6]])
            tk = tick(i, d + rng.normal(0, 0.05 * d + 10) if seen else None, h + rng.normal(0, 0.02) if seen else None,
                      odo=r.Odometry(forward_mm=fwd, left_mm=0.0, turn_rad=turn), pose=pose)
            st_, e = ball_step(st_, tk, cfg)
            if not seen:
                errs_unseen.append(math.hypot(e.x_mm - bx, e.y_mm - by))
            errs_field.append(math.hypot(e.field_x_mm - ball[0], e.field_y_mm - ball[1]))
            # move: translate in the current heading, then turn (what odometry integrates)
            px, py = px + 200 / 30 * math.cos(th), py + 200 / 30 * math.sin(th)
            fwd += 200 / 30
            th += 0.3 / 30
            turn += 0.3 / 30
        results[comp] = (max(errs_unseen), max(errs_field[20:]))
    assert results[True][0] < 150.0 and results[True][1] < 150.0
    assert results[False][0] > 600.0


@pytest.mark.parametrize("seed", [100, 101, 102, 103])
def test_head_scan_over_a_stationary_ball(seed):
    """Head yaw +-1 rad at 1 Hz (up to 6.3 rad/s): blur up to 0.19 rad in the detections."""
    ticks, _ = trajectory("stationary", seed, seconds=6.0, head_yaw=lambda t: math.sin(2 * math.pi * t), cfg=PHYS)
    moving = {}
    for comp in (True, False):
        cfg = dataclasses.replace(PHYS, head_compensation=comp)
        moving[comp] = sum(e.mode == "moving" for _, e in run(ticks, cfg))
    assert moving[True] == 0
    assert moving[False] > 20


def test_stationary_rolling_and_kicked():
    for seed in range(6):
        outs = run(trajectory("stationary", seed, seconds=4.0)[0])
        assert sum(e.mode == "moving" for _, e in outs) == 0
        ticks, truth = trajectory("kicked", seed, seconds=6.0)
        outs = run(ticks)
        kick = int(np.argmax(np.hypot(truth[:, 2], truth[:, 3]) > 0))
        modes = [e.mode for _, e in outs]
        assert "moving" not in modes[:kick]
        fast = np.hypot(*truth[kick, 2:]) > 1000.0
        assert "moving" in modes[kick:kick + (10 if fast else 30)]        # 1/3 s (fast) or 1 s (slow)
        stop = int(np.argmax((np.arange(len(truth)) > kick) & (np.hypot(truth[:, 2], truth[:, 3]) == 0)))
        if stop:                                                          # stopped: stationary again
            assert modes[-1] == "stationary"


def test_seed_threshold_calls_a_stationary_ball_moving():
    """The report's 3.5e-3, taken literally with realistic noise (the issue's warning)."""
    outs = run(trajectory("stationary", 5, seconds=4.0)[0], SEED)
    assert sum(e.mode == "moving" for _, e in outs) > 0.8 * len(outs)


def test_hysteresis_and_dwell():
    cfg = dataclasses.replace(PHYS, mode_threshold=1.0, mode_exit_ratio=0.5, mode_min_dwell_s=0.2)
    mode, since, trace = "stationary", 0, []
    ws = [0.5, 1.2, 0.9, 0.6, 0.4, 0.4, 1.5, 0.3, 0.8, 0.7, 0.6, 0.4]
    for k, w in enumerate(ws):
        mode, since = b._mode(mode, since, k * 100_000_000, w, cfg)     # 0.1 s apart
        trace.append(mode[0])
    # 1.2 at t=0.1 is blocked by the dwell; 1.5 enters; 0.3 right after is blocked by the dwell;
    # 0.8, 0.7, 0.6 are below the threshold but above exit (0.5): hysteresis keeps it moving
    assert "".join(trace) == "ssssssmmmmms"
    seed_like = dataclasses.replace(cfg, mode_exit_ratio=1.0, mode_min_dwell_s=0.0)
    mode, since, flips = "stationary", 0, 0
    for k, w in enumerate([0.9, 1.1] * 10):
        new, since = b._mode(mode, since, k * 100_000_000, w, seed_like)
        flips += new != mode
        mode = new
    assert flips == 19                                                 # every crossing
    mode, since, flips = "stationary", 0, 0
    for k, w in enumerate([0.9, 1.1] * 10):
        new, since = b._mode(mode, since, k * 100_000_000, w, cfg)
        flips += new != mode
        mode = new
    assert flips == 1


def test_lost_then_found_and_gate_reinitialisation():
    # unseen for 20 frames (< lost_reinit_frames): the gate still applies
    ticks = [tick(i, 1500.0, 0.2) for i in range(30)] + [tick(i) for i in range(30, 50)]
    ticks += [tick(50, 3500.0, -0.5), tick(51, 3500.0, -0.5), tick(52, 3500.0, -0.5)]
    outs = run(ticks)
    var = [e.stationary.cov[0][0] + e.stationary.cov[1][1] for _, e in outs]
    assert all(v2 > v1 for v1, v2 in zip(var[30:49], var[31:50]))     # unseen: variance only grows
    assert [e.frames_since_seen for _, e in outs[29:33]] == [0, 1, 2, 3]
    assert outs[49][1].x_mm == pytest.approx(outs[29][1].x_mm)          # unseen: no measurement
    # far outside the gate: the first detection is held as an outlier (not "seen": the
    # unseen count goes on), the second, agreeing, re-initialises
    assert outs[50][0].stationary.outliers == 1
    assert outs[50][1].x_mm == pytest.approx(outs[49][1].x_mm)
    assert not outs[50][1].seen and outs[50][1].frames_since_seen == 21
    assert outs[50][0].last_gated and outs[50][0].gated == 1
    assert outs[51][1].seen and outs[51][1].frames_since_seen == 0
    assert math.hypot(outs[51][1].x_mm - 3500 * math.cos(-0.5), outs[51][1].y_mm - 3500 * math.sin(-0.5)) < 1e-6
    assert outs[51][0].moving.x[2:].tolist() == [0.0, 0.0]
    assert outs[51][1].mode == "stationary" and outs[51][1].weight == 0.0


def test_lost_and_found_reinitialises_at_once():
    """The patrol failure: after a long unseen stretch a correct sighting far from the stale
    estimate was gated out by the stationary mode (estimate stale, yet reported seen) and the
    head kept tracking the stale spot, so no second sighting came."""
    n = 137
    ticks = [tick(i, 2100.0, -0.05) for i in range(30)] + [tick(i) for i in range(30, 30 + n)]
    ticks += [tick(30 + n, 1440.0, 1.38)] + [tick(i) for i in range(31 + n, 41 + n)]
    outs = run(ticks)
    s, e = outs[30 + n]
    z = (1440.0 * math.cos(1.38), 1440.0 * math.sin(1.38))
    assert e.seen and e.frames_since_seen == 0 and e.mode == "stationary"
    assert math.hypot(e.x_mm - z[0], e.y_mm - z[1]) < 1e-6                 # at the sighting
    assert math.hypot(s.moving.x[0] - z[0], s.moving.x[1] - z[1]) < 1e-6   # both modes
    assert s.moving.x[2:].tolist() == [0.0, 0.0] and e.weight == 0.0       # no velocity from it
    assert all(not e2.seen and math.hypot(e2.x_mm - z[0], e2.y_mm - z[1]) < 1e-6 for _, e2 in outs[31 + n:])
    # a short gap that ends inside the gates is an ordinary update (position kept, fused)
    short = run([tick(i, 2100.0, -0.05) for i in range(30)] + [tick(i) for i in range(30, 40)] + [tick(40, 2150.0, -0.05)])
    assert short[40][1].seen and short[40][0].stationary.x[0] < 2140.0


def test_gated_detection_is_not_seen_and_the_mode_is_not_stale():
    """When every mode gates a detection out it is not 'seen'; when one mode re-initialises,
    the others that gated the same detection out re-initialise too (never a stale estimate)."""
    ticks = [tick(i, 1500.0, 0.0) for i in range(40)] + [tick(40, 1500.0, 1.0)]
    s, e = run(ticks)[-1]
    assert not e.seen and e.frames_since_seen == 1 and s.last_gated
    assert e.x_mm == pytest.approx(run(ticks[:40])[-1][1].x_mm)
    # moving mode re-initialised by its position variance, stationary gated the detection out
    big = dataclasses.replace(PHYS, lost_reinit_var_mm2=10.0 ** 2)
    s, e = run([tick(i, 1500.0, 0.0) for i in range(5)] + [tick(5, 2500.0, 0.5)], big)[-1]
    assert e.seen and math.hypot(e.x_mm - 2500 * math.cos(0.5), e.y_mm - 2500 * math.sin(0.5)) < 1e-6


def _still_then(extra, gap=0, n=60, d=2000.0, h=0.1):
    """A tracked still ball, ``gap`` unseen frames, then the detections ``extra`` (d, h) or
    None, then the ball again."""
    rng = np.random.default_rng(7)
    ticks = [tick(i, d + rng.normal(0, 0.05 * d + 10), h + rng.normal(0, 0.02)) for i in range(n)]
    ticks += [tick(i) for i in range(n, n + gap)]
    k = n + gap
    for x in extra:
        ticks.append(tick(k, *x) if x else tick(k))
        k += 1
    ticks += [tick(i, d + rng.normal(0, 0.05 * d + 10), h + rng.normal(0, 0.02)) for i in range(k, k + 30)]
    return run(ticks), n + gap


def test_isolated_false_positive_cannot_flip_the_mode_or_relocate():
    """One detection 1.2 m off after a short unseen stretch (the moving mode's gate has grown and
    accepts it, the stationary mode's does not): no "moving", no jump, no velocity left."""
    outs, k = _still_then([(2600.0, -0.4)], gap=25)      # before the fix: 7 frames "moving", 1.1 m off
    assert all(e.mode == "stationary" for _, e in outs)
    assert all(math.hypot(e.x_mm - 2000 * math.cos(0.1), e.y_mm - 2000 * math.sin(0.1)) < 300.0 for _, e in outs[k:])
    assert max(math.hypot(*s.moving.x[2:]) for s, _ in outs[k + 1:]) < 300.0
    assert not outs[k][1].seen


def test_outliers_must_agree_to_reinitialise():
    """Two false positives in a row at different places are not a relocated ball."""
    outs, k = _still_then([(2600.0, -0.4), (1200.0, 0.6)])
    assert all(math.hypot(e.x_mm - 2000 * math.cos(0.1), e.y_mm - 2000 * math.sin(0.1)) < 300.0 for _, e in outs[k:])
    assert all(e.mode == "stationary" for _, e in outs)
    # two that agree are (the ball was kicked or replaced)
    outs, k = _still_then([(2600.0, -0.4), (2610.0, -0.4)])
    assert math.hypot(outs[k + 1][1].x_mm - 2610 * math.cos(-0.4), outs[k + 1][1].y_mm - 2610 * math.sin(-0.4)) < 1e-6


def test_heading_wrap_at_pi():
    ticks = [tick(i, 2000.0, (math.pi - 0.004) * (1 if i % 2 else -1)) for i in range(90)]
    for st_, e in run(ticks)[30:]:
        assert e.x_mm == pytest.approx(-2000.0, abs=60.0) and abs(e.y_mm) < 30.0
        assert e.mode == "stationary" and abs(st_.moving.x[3]) < 150.0


def test_output_record_before_and_after_the_first_detection():
    pose = r.RobotPose(x_mm=100.0, y_mm=-200.0, theta_rad=math.pi / 2, cov=[[1, 0, 0], [0, 1, 0], [0, 0, 0]])
    outs = run([tick(0, pose=pose), tick(1, 1000.0, 0.0, pose=pose), tick(2, 1000.0, 0.0)])
    e0, e1, e2 = (e for _, e in outs)
    assert not e0.valid and e0.mode == "stationary" and (e0.field_x_mm, e0.field_y_mm) == (100.0, -200.0)
    assert e1.valid and e1.seen and e1.x_mm == pytest.approx(1000.0)
    assert (e1.field_x_mm, e1.field_y_mm) == pytest.approx((100.0, 800.0))
    assert (e2.field_x_mm, e2.field_y_mm) == pytest.approx((e2.x_mm, e2.y_mm))   # no pose: (0, 0, 0)
    for e in (e0, e1, e2):
        msgspec.json.decode(msgspec.json.encode(e), type=r.BallEstimate)
        _check_floats(e)


def _check_floats(e):
    vals = [e.weight, e.x_mm, e.y_mm, e.vx_mm_s, e.vy_mm_s, e.field_x_mm, e.field_y_mm]
    vals += [v for row in e.cov for v in row] + e.moving.x + e.stationary.x
    vals += [v for row in e.moving.cov + e.stationary.cov for v in row]
    assert all(type(v) is float and math.isfinite(v) for v in vals)


def test_pure_deterministic_and_checkpointable():
    ticks, _ = trajectory("kicked", 9, seconds=4.0)
    first = run(ticks)
    snapshot = [(s.moving.x.copy(), s.moving.P.copy()) for s, _ in first]
    again = run(ticks)
    assert [msgspec.json.encode(e) for _, e in first] == [msgspec.json.encode(e) for _, e in again]
    # restore a checkpoint and re-run: bit-identical, and no earlier state was mutated
    st_ = first[60][0]
    for k, t in enumerate(ticks[61:]):
        st_, e = ball_step(st_, t, PHYS)
        assert msgspec.json.encode(e) == msgspec.json.encode(first[61 + k][1])
    for (s, _), (x, P) in zip(first, snapshot):
        assert np.array_equal(s.moving.x, x) and np.array_equal(s.moving.P, P)
        assert not s.moving.x.flags.writeable and not s.stationary.P.flags.writeable


def test_dt_zero_is_safe():
    ticks = [tick(0, 1500.0, 0.1, t_ns=0)] + [tick(i, 1500.0 + i, 0.1, t_ns=5 * FRAME) for i in range(1, 20)]
    for s, e in run(ticks):
        _check_floats(e)
        np.linalg.cholesky(s.moving.P)


# ---------------------------------------------------------------- properties

_step = st.tuples(
    st.sampled_from([0, 0, FRAME, FRAME, 2 * FRAME, 500_000_000, 10**12]),                # dt (ns)
    st.booleans(),                                                                        # seen
    st.sampled_from([1e-6, 0.5, 30.0, 1000.0, 4000.0, 19999.0, 1e7, 1e12]),               # distance
    st.one_of(st.floats(-math.pi, math.pi), st.sampled_from([math.pi, -math.pi, math.pi - 1e-9])),
    st.tuples(st.floats(-500, 500), st.floats(-500, 500), st.floats(-1.0, 1.0)),          # odometry delta
    st.tuples(st.floats(-1.0, 1.0), st.floats(-0.5, 0.5)),                                # head angles
)


@settings(max_examples=120, deadline=None)
@given(st.lists(_step, min_size=1, max_size=30), st.sampled_from(["physical", "seed", "far"]))
def test_property_covariances_stay_symmetric_positive_definite(steps, preset):
    """'far' accepts detections up to 1e13 mm, so huge distances reach the filter too."""
    cfg = (dataclasses.replace(PHYS, max_obs_distance_mm=1e13) if preset == "far" else filter_preset(preset))
    s, t_ns, odo = None, 0, [0.0, 0.0, 0.0]
    for i, (dt, seen, d, h, dodo, head) in enumerate(steps):
        t_ns += dt
        odo = [a + b_ for a, b_ in zip(odo, dodo)]
        tk = tick(i, d if seen else None, h if seen else None, t_ns=t_ns,
                  odo=r.Odometry(forward_mm=odo[0], left_mm=odo[1], turn_rad=odo[2]),
                  head=r.HeadAngles(yaw_rad=head[0], pitch_rad=head[1]))
        s, e = ball_step(s, tk, cfg)
        _check_floats(e)
        if s.moving is not None:
            for P in (s.moving.P, s.stationary.P):
                assert np.array_equal(P, P.T)
                np.linalg.cholesky(P)


def _fallen_at(d, h, frames):
    fallen = r.MotionState(stance="fallen")
    return [Tick(robot=1, frame=i, time_ns=i * FRAME, motion=fallen,
                 vision=r.VisionBall(frame=i, seen=True, distance_mm=d, heading_rad=h)) for i in frames]


def test_unstable_stance_with_sd_frac_zero_ignores_detections_and_grows_variance():
    cfg = dataclasses.replace(PHYS, unstable_sd_frac=0.0)
    outs = run([tick(i, 1500.0, 0.0) for i in range(20)] + _fallen_at(300.0, 2.0, range(20, 30)), cfg)
    s19, e19 = outs[19]
    s29, e29 = outs[29]
    assert e29.x_mm == pytest.approx(e19.x_mm) and not e29.seen and s29.rejected == 0
    assert e29.cov[0][0] > e19.cov[0][0] + PHYS.unstable_var_mm2_s * 9 / 30


def test_unstable_stance_uses_detections_with_a_wider_distance_sigma():
    """A fallen robot's detections still say where the ball is (the ball rolled away while it
    fell: it must not be lost for the whole get-up), with the distance sigma widened by
    unstable_sd_frac x distance."""
    outs = run([tick(i, 1500.0, 0.0) for i in range(20)] + _fallen_at(900.0, 1.0, range(20, 30)))
    e29 = outs[29][1]
    assert e29.seen and math.hypot(e29.x_mm - 900 * math.cos(1.0), e29.y_mm - 900 * math.sin(1.0)) < 50.0
    cfg = PHYS
    z, R = b.observation(r.VisionBall(frame=0, seen=True, distance_mm=2000.0, heading_rad=0.0), 0.0, cfg,
                         cfg.unstable_sd_frac)
    sd = (cfg.sigma_d_frac + cfg.unstable_sd_frac) * 2000.0 + cfg.sigma_d_mm
    assert R[0, 0] == pytest.approx(sd * sd + cfg.r_floor_mm2)
    # and the variance still grows by unstable_var_mm2_s while fallen (odometry slips)
    unseen = run([tick(i, 1500.0, 0.0) for i in range(20)] + [
        Tick(robot=1, frame=i, time_ns=i * FRAME, motion=r.MotionState(stance="fallen"),
             vision=r.VisionBall(frame=i, seen=False)) for i in range(20, 30)])
    assert unseen[29][1].cov[0][0] > unseen[19][1].cov[0][0] + PHYS.unstable_var_mm2_s * 9 / 30


def test_non_finite_head_and_odometry_are_ignored():
    nan = float("nan")
    ticks = [tick(i, 1500.0, 0.1, odo=r.Odometry(forward_mm=0.0, left_mm=0.0, turn_rad=0.0),
                  head=r.HeadAngles(yaw_rad=0.0, pitch_rad=0.0)) for i in range(10)]
    ticks += [tick(10, 1500.0, 0.1, odo=r.Odometry(forward_mm=nan, left_mm=0.0, turn_rad=0.0),
                   head=r.HeadAngles(yaw_rad=nan, pitch_rad=0.0))]
    ticks += [tick(i, 1500.0, 0.1, odo=r.Odometry(forward_mm=0.0, left_mm=0.0, turn_rad=0.0),
                   head=r.HeadAngles(yaw_rad=0.0, pitch_rad=0.0)) for i in range(11, 15)]
    for s, e in run(ticks):
        _check_floats(e)
        assert math.isfinite(s.odometry.forward_mm) and math.isfinite(s.head.yaw_rad)
    assert e.x_mm == pytest.approx(1500 * math.cos(0.1), abs=20.0)
