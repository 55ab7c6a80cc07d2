"""filters/ behaviour that docs/filters.md promises and the rest of the suite left unchecked
(found by mutmut, docs/testing.md). Oracles: filterpy's initial attributes, the Kalman
update written out for a linear h, numpy's eigenvalues, the §3.2.5 fusion formulas and
the report's preset values."""

from __future__ import annotations

import dataclasses
import math
import warnings

import msgspec
import numpy as np
import pytest
from ball_kit import est, no_ball_yet

from filters import ukf
from filters.config import SEED_FRICTION_PER_S, FilterConfig, filter_preset
from filters.team import TeamState, own_variance, team_packet, team_step
from filters.ukf import NonFiniteMeasurement, UnscentedKalmanFilter
from replay.core import records as r
from replay.core.tick import Tick

S = 1_000_000_000


def fx_cv(s, dt, gain=1.0):
    """Constant velocity on (x, vx), batched over sigma points (rows); ``gain`` scales the
    velocity (to see fx_args arrive)."""
    out = s.copy()
    out[:, 0] += gain * s[:, 1] * dt
    return out


def hx_x(s, offset=0.0):
    return s[:, :1] + offset


# the class's default models are filterpy's: functions of one point (docs/filters.md, "Models")
def fx_cv_point(x, dt, gain=1.0):
    return np.array([x[0] + gain * x[1] * dt, x[1]])


def hx_x_point(x, offset=0.0):
    return x[:1] + offset


# ------------------------------------------------------------------ the UKF class (filterpy conventions)
def test_ukf_defaults_are_filterpys_and_the_physical_weights():
    """alpha = 1, beta = 2, kappa = 0 by default: Wm0 = 0, Wc0 = 2 (docs/filters.md); x = 0,
    P = Q = I, R = I, K, y, S zero like filterpy's UnscentedKalmanFilter."""
    from filterpy.kalman import MerweScaledSigmaPoints
    from filterpy.kalman import UnscentedKalmanFilter as FP
    f = UnscentedKalmanFilter(4, 2, lambda x, dt: x, lambda x: x[:2])
    np.testing.assert_array_equal(f.Wm, [0.0] + [0.125] * 8)
    np.testing.assert_array_equal(f.Wc, [2.0] + [0.125] * 8)
    g = FP(4, 2, 0.1, lambda x, dt: x, lambda x: x[:2], MerweScaledSigmaPoints(4, 1.0, 2.0, 0.0))
    for name in ("x", "P", "Q", "R", "K", "y", "S"):
        assert np.array_equal(getattr(f, name), getattr(g, name)), name
    assert f.mahalanobis2 == 0.0 and f.z is None and f.rejected == 0 and f.repairs == 0


def test_ukf_default_Q_and_R_are_identity_in_use():
    f = UnscentedKalmanFilter(2, 1, lambda s, dt: s, hx_x_point)
    f.predict(1.0)
    np.testing.assert_allclose(f.P, 2.0 * np.eye(2))           # P + Q, Q = I
    assert f.update([4.0]) is True                             # R = I: gain P_xx / (P_xx + 1) = 2 / 3
    assert f.x == pytest.approx([4.0 * 2.0 / 3.0, 0.0])
    assert f.mahalanobis2 == pytest.approx(16.0 / 3.0)          # y^2 / S, S = 2 + 1
    np.testing.assert_array_equal(f.z, [4.0])


@pytest.mark.parametrize("fx, hx, batched", [(fx_cv_point, hx_x_point, False), (fx_cv, hx_x, True)])
def test_ukf_passes_fx_and_hx_keyword_arguments(fx, hx, batched):
    """Per point (the default, filterpy's) and with ``batched=True`` (all sigma points at once)."""
    f = UnscentedKalmanFilter(2, 1, fx, hx, batched=batched)
    f.x = np.array([0.0, 10.0])
    f.predict(1.0, gain=3.0)
    assert f.x == pytest.approx([30.0, 10.0])
    f.update([31.0], offset=1.0)                                  # z - h(x) = 31 - (30 + 1) = 0
    assert f.y == pytest.approx([0.0]) and f.x == pytest.approx([30.0, 10.0])


def test_ukf_scalar_R_means_R_times_identity():
    a = UnscentedKalmanFilter(2, 2, lambda s, dt: s, lambda s: s)
    b = UnscentedKalmanFilter(2, 2, lambda s, dt: s, lambda s: s)
    a.update([1.0, 2.0], R=4.0)
    b.update([1.0, 2.0], R=4.0 * np.eye(2))
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.P, b.P)
    assert a.x == pytest.approx([1.0 / 5.0, 2.0 / 5.0])         # P = I, R = 4 I: gain 1 / 5


def test_ukf_update_without_z_keeps_the_prior_as_posterior():
    f = UnscentedKalmanFilter(2, 1, lambda s, dt: s, hx_x_point)
    f.x = np.array([1.0, 2.0])
    assert f.update(None) is False
    np.testing.assert_array_equal(f.x_post, [1.0, 2.0])
    np.testing.assert_array_equal(f.P_post, np.eye(2))
    f.update([[5.0]])                                           # any shape with dim_z elements
    assert f.z.shape == (1,)


def test_ukf_repairs_and_rejections_accumulate():
    f = UnscentedKalmanFilter(2, 1, lambda s, dt: s, hx_x_point)
    f.Q = np.zeros((2, 2))
    for _ in range(2):
        f.P = np.array([[1.0, 2.0], [2.0, 1.0]])                # indefinite: each predict repairs once
        f.predict(0.1)
    assert f.repairs == 2
    g = UnscentedKalmanFilter(2, 2, lambda s, dt: s, lambda s: s)
    g.P = np.array([[1.0, 2.0], [2.0, 1.0]])
    g.Q = np.zeros((2, 2))
    g.predict(0.1)                                              # one repair (sigma points)
    g.P = np.diag([1e16, 1e16])
    g.update([1.0, 2.0], R=np.diag([1e-12, 1e-12]))             # one more (lost definiteness)
    assert g.repairs == 2


def test_ukf_computes_in_float64_whatever_is_assigned():
    f = UnscentedKalmanFilter(2, 1, lambda s, dt: s * 1.0000001, hx_x_point)
    g = UnscentedKalmanFilter(2, 1, lambda s, dt: s * 1.0000001, hx_x_point)
    f.x, f.P, f.Q = np.array([1.1, 2.3], np.float32), np.eye(2, dtype=np.float32) * 3.3, np.eye(2, dtype=np.float32)
    g.x, g.P, g.Q = f.x.astype(float), f.P.astype(float), f.Q.astype(float)
    f.predict(0.1)
    g.predict(0.1)
    f.update(np.float32([1.7]), R=np.float32([[0.3]]))
    g.update(np.float64([np.float32(1.7)]), R=np.float64([[np.float32(0.3)]]))
    assert f.x.dtype == np.float64 and f.P.dtype == np.float64
    np.testing.assert_array_equal(f.x, g.x)
    np.testing.assert_array_equal(f.P, g.P)


def test_non_finite_warning_points_outside_the_filter_and_counts():
    f = UnscentedKalmanFilter(2, 1, lambda s, dt: s, hx_x_point)
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        f.update([math.nan])
        f.update([math.inf])
    assert [str(x.message) for x in w] == ["non-finite measurement ignored (1 so far)",
                                         "non-finite measurement ignored (2 so far)"]
    # stacklevel=2: the warning names the caller's line, not filters/ukf.py
    assert all(x.category is NonFiniteMeasurement and x.filename != ukf.__file__ for x in w)


# ------------------------------------------------------------------ the pure update and the repair
def test_pure_update_returns_the_kalman_quantities_of_a_linear_h():
    """h(x) = x[0]: y = z - x0, S = P00 + R, K = P[:, 0] / S, m2 = y^2 / S (written out)."""
    wm, wc, c = ukf.merwe_weights(2, 1.0, 2.0, 0.0)
    x = np.array([1.0, -2.0])
    P = np.array([[4.0, 1.0], [1.0, 3.0]])
    u = ukf.update(x, P, np.array([3.0]), np.array([[2.0]]), hx_x, wm, wc, c, offset=0.5)
    y = 3.0 - (1.0 + 0.5)
    s = 4.0 + 2.0
    k = np.array([4.0, 1.0]) / s
    assert u.y == pytest.approx([y]) and u.S.shape == (1, 1) and u.S[0, 0] == pytest.approx(s)
    assert u.K[:, 0] == pytest.approx(k)
    assert u.x == pytest.approx(x + k * y)
    np.testing.assert_allclose(u.P, P - np.outer(k, k) * s, rtol=1e-12)
    assert u.mahalanobis2 == pytest.approx(y * y / s) and u.repairs == 0


def test_pure_update_counts_a_lost_definiteness_once():
    wm, wc, c = ukf.merwe_weights(2, 1.0, 2.0, 0.0)
    u = ukf.update(np.zeros(2), np.diag([1e16, 1e16]), np.array([1.0, 2.0]), np.diag([1e-12, 1e-12]),
                   lambda s: s, wm, wc, c)
    assert u.repairs == 1
    u = ukf.update(np.zeros(2), np.array([[1.0, 2.0], [2.0, 1.0]]), np.array([1.0, 2.0]), np.diag([1e-12, 1e-12]),
                   lambda s: s, wm, wc, c)
    assert u.repairs == 2                                       # sigma points and the posterior


def test_repair_floor_scales_with_the_largest_eigenvalue():
    """floor = max(1e-12 max|l|, 1e-9): for eigenvalues 1e6 and -1 the floor is 1e-6."""
    fixed = ukf.repair_psd(np.diag([1e6, -1.0]))
    assert np.linalg.eigvalsh(fixed)[0] == pytest.approx(1e-6, rel=1e-9)
    fixed = ukf.repair_psd(np.diag([1.0, -1.0]))
    assert np.linalg.eigvalsh(fixed)[0] == pytest.approx(1e-9, rel=1e-6)


# ------------------------------------------------------------------ presets (report chapter 3)
def test_seed_preset_is_the_report_and_differs_nowhere_else():
    seed, phys = filter_preset("seed"), filter_preset("physical")
    report = dict(preset="seed", ukf_alpha=0.5, friction_per_s=SEED_FRICTION_PER_S, decel_mm_s2=0.0,
                  mode_threshold=3.5e-3, mode_exit_ratio=1.0, mode_min_dwell_s=0.0,
                  # docs/filters.md: the rules that are ours and off in seed (items 6, 7, 9; kick-off placement)
                  unstable_sd_frac=0.0, unseen_hold=False, kickoff_placement=False, reinit_velocity=False)
    assert SEED_FRICTION_PER_S == pytest.approx(0.9 ** 30)
    for f in dataclasses.fields(FilterConfig):
        want = report.get(f.name, getattr(phys, f.name))
        assert getattr(seed, f.name) == want and type(getattr(seed, f.name)) is type(want), f.name
    assert filter_preset() == phys == FilterConfig() and phys.preset == "physical"
    with pytest.raises(ValueError, match=r"unknown filter preset 'x' \(known: physical, seed, imm\)"):
        filter_preset("x")


def test_stances_unstable_is_the_comma_separated_set():
    assert FilterConfig().stances_unstable() == frozenset({"fallen", "getup", "dive_left", "dive_right"})
    assert dataclasses.replace(FilterConfig(), unstable_stances="").stances_unstable() == frozenset()
    assert dataclasses.replace(FilterConfig(), unstable_stances="kick,").stances_unstable() == frozenset({"kick"})


# ------------------------------------------------------------------ the team ball (§3.2.5)
CFG = filter_preset("physical")




def tk(t_ns=10 * S, rx=(), p=None, robot=1, frame=7):
    return Tick(robot=robot, frame=frame, time_ns=t_ns, vision=r.VisionBall(frame=frame, seen=False), pose=p,
                team_rx=tuple(rx))


def pkt(sender, x, y, var, sent_ns=10 * S):
    return r.TeamPacket(sender=sender, ball_x_mm=x, ball_y_mm=y, ball_var_mm2=var, sent_ns=sent_ns)


def test_own_variance_heading_term_uses_the_ball_distance_squared():
    p = r.RobotPose(x_mm=0.0, y_mm=0.0, theta_rad=0.0, cov=[[30.0, 0, 0], [0, 50.0, 0], [0, 0, 1e-3]])
    e = est(0.0, 0.0, var=100.0, x=1000.0, y=500.0)
    assert own_variance(tk(p=p), e) == pytest.approx(100.0 + 40.0 + 1e-3 * (1000.0 ** 2 + 500.0 ** 2))


def test_an_echo_of_our_own_number_does_not_hide_later_packets():
    own = est(0.0, 0.0, valid=False)
    _, tb = team_step(None, tk(rx=[pkt(1, 5.0, 5.0, 10.0), pkt(2, 300.0, 600.0, 200.0)]), own, CFG)
    assert tb.contributors == [2] and (tb.x_mm, tb.y_mm) == (300.0, 600.0)


def test_an_unusable_contributor_does_not_hide_the_next():
    own = est(1e12, 0.0)                                        # absurd own position: dropped
    _, tb = team_step(None, tk(rx=[pkt(2, 300.0, 600.0, 200.0)]), own, CFG)
    assert tb.contributors == [2] and tb.valid


def test_same_time_packets_from_one_sender_the_later_arrival_wins():
    rx = [pkt(2, 100.0, 0.0, 50.0, sent_ns=9 * S), pkt(2, 200.0, 0.0, 50.0, sent_ns=9 * S)]
    st, tb = team_step(None, tk(rx=rx), est(0.0, 0.0, valid=False), CFG)
    assert tb.x_mm == pytest.approx(200.0) and st.packets == (rx[1],)


def test_a_packet_exactly_team_max_age_old_is_kept():
    rx = [pkt(2, 100.0, 0.0, 50.0, sent_ns=8 * S)]              # 2.0 s old: not older than 2 s
    st, tb = team_step(None, tk(rx=rx), est(0.0, 0.0, valid=False), CFG)
    assert tb.contributors == [2] and len(st.held) == 1
    assert tb.var_mm2 == pytest.approx(50.0 + 250000.0 * 2.0)


def test_an_expired_packet_leaves_the_others_held_the_ones_exactly_max_age_old_too():
    """Senders 2 and 5 sent exactly team_max_age_s ago, 3 just now, 4 too long ago: only 4 goes,
    whichever side of it the others are (the held tuple is rebuilt only when one expires)."""
    rx = [pkt(2, 100.0, 0.0, 50.0, sent_ns=8 * S), pkt(3, 200.0, 0.0, 50.0, sent_ns=10 * S),
          pkt(4, 300.0, 0.0, 50.0, sent_ns=8 * S - 1), pkt(5, 400.0, 0.0, 50.0, sent_ns=8 * S)]
    st, tb = team_step(None, tk(rx=rx), est(0.0, 0.0, valid=False), CFG)
    assert [h.packet.sender for h in st.held] == [2, 3, 5] and tb.contributors == [2, 3, 5]
    st, tb = team_step(st, tk(t_ns=10 * S + S // 2), est(0.0, 0.0, valid=False), CFG)
    assert [h.packet.sender for h in st.held] == [3] and tb.contributors == [3]


def test_the_own_ball_is_weighed_at_its_field_position_in_both_axes():
    _, tb = team_step(None, tk(rx=[pkt(2, 100.0, 300.0, 300.0)]), est(400.0, -600.0, var=100.0), CFG)
    assert tb.contributors == [1, 2]
    assert (tb.x_mm, tb.y_mm) == (pytest.approx(325.0), pytest.approx(-375.0))     # weights 3 : 1


def test_an_own_ball_at_minus_zero_gives_plus_zero_as_the_sums_start_at_zero():
    """The sums start at 0.0 and the own ball is added (0.0 + -0.0 is 0.0): the bits the team
    ball had before it was written as one pass (docs/performance.md, "Ninth pass")."""
    _, tb = team_step(None, tk(), est(-0.0, -0.0), CFG)
    assert tb.contributors == [1]
    assert math.copysign(1.0, tb.x_mm) == 1.0 and math.copysign(1.0, tb.y_mm) == 1.0


def test_no_contributor_gives_the_invalid_ball_at_the_origin():
    st, tb = team_step(None, tk(frame=11), est(5.0, 5.0, valid=False), CFG)
    assert tb == r.TeamBall(frame=11, x_mm=0.0, y_mm=0.0, var_mm2=1e12, contributors=[], valid=False)
    assert st == TeamState((), None)


@pytest.mark.parametrize("var, kept", [(0.0, False), (0.5, True), (1.0, True)])
def test_variance_must_be_positive_and_is_floored(var, kept):
    _, tb = team_step(None, tk(rx=[pkt(2, 100.0, 0.0, var), pkt(3, 300.0, 0.0, 1.0)]), est(0.0, 0.0, valid=False), CFG)
    assert tb.contributors == ([2, 3] if kept else [3])
    if kept:                                                     # floored at team_min_var_mm2 = 1: equal weights
        assert tb.x_mm == pytest.approx(200.0)


def test_packet_for_no_ball_is_at_the_origin_with_the_invalid_variance():
    p = team_packet(tk(robot=3), est(700.0, -400.0, valid=False), None, CFG)
    assert p == r.TeamPacket(sender=3, ball_x_mm=0.0, ball_y_mm=0.0, ball_var_mm2=1e12, sent_ns=10 * S)
    p = team_packet(tk(robot=3), est(2e9, -400.0), None, CFG)      # an absurd position is no ball either
    assert (p.ball_x_mm, p.ball_y_mm, p.ball_var_mm2) == (0.0, 0.0, 1e12)


# ------------------------------------------------------------------ the ball model, one step at a time (docs/filters.md)
from filters import ball as b  # noqa: E402
from filters.ball import ModeState, ball_step  # noqa: E402

FRAME = 33_333_333
LIN = dataclasses.replace(filter_preset("physical"), decel_mm_s2=0.0, friction_per_s=0.5)   # a linear moving model


def btick(i, d=None, h=None, t_ns=None, odo=None, head=None, pose=None, stance=None):
    v = r.VisionBall(frame=i, seen=d is not None, distance_mm=d, heading_rad=h)
    return Tick(robot=1, frame=i, time_ns=i * FRAME if t_ns is None else t_ns, vision=v, odometry=odo, head=head,
                pose=pose, motion=None if stance is None else r.MotionState(stance=stance))


def polar_J(d, h):
    return np.array([[math.cos(h), -d * math.sin(h)], [math.sin(h), d * math.cos(h)]])


def ref_predict(x, P, dt, dodo, dhead, extra, cfg):
    """docs/filters.md steps 2-4 written out for a linear model (decel 0): odometry exactly,
    then x' = F x, P' = F P F^T + Q with Q = process + odometry + head (+ unstable) noise."""
    x, P = np.array(x, float), np.array(P, float)
    n = len(x)
    Q = np.zeros((n, n))
    if n == 4:
        q = cfg.q_acc_mm2_s3
        blk = q * np.array([[dt ** 3 / 3, dt ** 2 / 2], [dt ** 2 / 2, dt]])
        for i in range(2):
            Q[np.ix_([i, i + 2], [i, i + 2])] = blk
    else:
        Q += cfg.q_stat_mm2_s * dt * np.eye(2)
    Q[0, 0] += extra
    Q[1, 1] += extra
    if dodo is not None:
        f, l, t = dodo
        rot = np.array([[math.cos(t), math.sin(t)], [-math.sin(t), math.cos(t)]])     # R(-turn)
        T = np.kron(np.eye(n // 2), rot)
        x = T @ (x - np.array([f, l, 0.0, 0.0][:n]))
        P = T @ P @ T.T
        jac = np.array([x[1], -x[0]] + ([x[3], -x[2]] if n == 4 else [])) * cfg.odo_turn_frac * abs(t)
        Q += np.outer(jac, jac)
        Q[0, 0] += (cfg.odo_trans_frac * math.hypot(f, l)) ** 2
        Q[1, 1] += (cfg.odo_trans_frac * math.hypot(f, l)) ** 2
    if dhead is not None:
        d, hh = math.hypot(x[0], x[1]), math.atan2(x[1], x[0])
        J = polar_J(d, hh)
        Q[:2, :2] += J @ np.diag([(cfg.head_pitch_gain * abs(dhead[1]) * d) ** 2,
                                  (cfg.head_yaw_gain * abs(dhead[0])) ** 2]) @ J.T
    if n == 4:
        F = np.eye(4)
        F[0, 2] = F[1, 3] = dt
        F[2, 2] = F[3, 3] = cfg.friction_per_s ** dt
        x, P = F @ x, F @ P @ F.T
    return x, P + Q


def ref_obs(d, h, head_speed, cfg, unstable=False):
    """docs/filters.md item 5; item 7: an unstable robot's distance sigma gains unstable_sd_frac x d."""
    sd = (cfg.sigma_d_frac + (cfg.unstable_sd_frac if unstable else 0.0)) * d + cfg.sigma_d_mm
    sh = cfg.sigma_h_rad + cfg.head_blur_s * head_speed
    J = polar_J(d, h)
    return np.array([d * math.cos(h), d * math.sin(h)]), J @ np.diag([sd * sd, sh * sh]) @ J.T + cfg.r_floor_mm2 * np.eye(2)


def ref_update(x, P, z, R):
    n = len(x)
    H = np.eye(2, n)
    S = H @ P @ H.T + R
    K = P @ H.T @ np.linalg.inv(S)
    return x + K @ (z - H @ x), P - K @ H @ P


def close(mode: ModeState, x, P):
    np.testing.assert_allclose(mode.x, x, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(mode.P, P, rtol=1e-8, atol=1e-6)


def test_each_tick_is_the_documented_linear_filter():
    """Odometry, head motion (inflation and blur), an unstable stance (its detection used with
    the distance sigma widened by unstable_sd_frac x d, item 7), dt = 0 ticks with only
    odometry or only the head changed: each step of both modes is docs/filters.md's model."""
    head0, odo0 = r.HeadAngles(yaw_rad=0.0, pitch_rad=0.0), r.Odometry(forward_mm=0.0, left_mm=0.0, turn_rad=0.0)
    st, e = ball_step(None, btick(0, 2000.0, 0.3, head=head0, odo=odo0), LIN)
    z, R = ref_obs(2000.0, 0.3, 0.0, LIN)                     # the first detection: no head speed
    close(st.stationary, z, R)
    P4 = np.zeros((4, 4))
    P4[:2, :2] = R
    P4[2, 2] = P4[3, 3] = LIN.init_vel_var_mm2_s2
    close(st.moving, [z[0], z[1], 0.0, 0.0], P4)
    plan = [  # (frame, time, odometry (cumulative), head, stance, detect?)
        (1, FRAME, (10.0, 5.0, 0.02), (0.1, -0.05), None, True),
        (2, 2 * FRAME, (10.0, 5.0, 0.02), (0.1, 0.25), None, True),           # pitch only
        (3, 3 * FRAME, (30.0, 5.0, 0.05), (0.1, 0.25), "fallen", True),      # unstable: distance sigma widened
        (4, 3 * FRAME, (40.0, -5.0, 0.05), (0.1, 0.25), None, False),        # dt = 0, odometry only
        (5, 3 * FRAME, (40.0, -5.0, 0.05), (-0.2, 0.25), None, False),       # dt = 0, head only
        (6, 4 * FRAME, (40.0, -5.0, 0.0), (-0.2, 0.25), None, True),
    ]
    for i, t, (f, l, tr), (yw, pt), stance, det in plan:
        prev = st
        po, ph = prev.odometry, prev.head
        dt = (t - prev.time_ns) * 1e-9
        dodo = (f - po.forward_mm, l - po.left_mm, tr - po.turn_rad)
        dhead = (yw - ph.yaw_rad, pt - ph.pitch_rad)
        speed = math.hypot(*dhead) / dt if dt > 0 else 0.0
        extra = LIN.unstable_var_mm2_s * dt if stance else 0.0
        xs, Ps = ref_predict(prev.stationary.x, prev.stationary.P, dt, dodo if any(dodo) else None,
                             dhead if any(dhead) else None, extra, LIN)
        xm, Pm = ref_predict(prev.moving.x, prev.moving.P, dt, dodo if any(dodo) else None,
                             dhead if any(dhead) else None, extra, LIN)
        d = h = None
        if det:                                           # detect the ball where the stationary mode predicts it
            d, h = math.hypot(xs[0], xs[1]) + 5.0, math.atan2(xs[1], xs[0]) + 0.002
        st, e = ball_step(prev, btick(i, d, h, t_ns=t, odo=r.Odometry(forward_mm=f, left_mm=l, turn_rad=tr),
                                      head=r.HeadAngles(yaw_rad=yw, pitch_rad=pt), stance=stance), LIN)
        if det:
            z, R = ref_obs(d, h, speed, LIN, unstable=stance is not None)
            xs, Ps = ref_update(xs, Ps, z, R)
            xm, Pm = ref_update(xm, Pm, z, R)
        close(st.stationary, xs, Ps)
        close(st.moving, xm, Pm)
        assert st.rejected == 0 and st.repairs == 0


def test_head_compensation_off_neither_inflates_nor_blurs():
    cfg = dataclasses.replace(LIN, head_compensation=False)
    st, _ = ball_step(None, btick(0, 2000.0, 0.3, head=r.HeadAngles(yaw_rad=0.0, pitch_rad=0.0)), cfg)
    prev = st
    st, _ = ball_step(prev, btick(1, 2005.0, 0.302, head=r.HeadAngles(yaw_rad=0.5, pitch_rad=0.2)), cfg)
    xs, Ps = ref_predict(prev.stationary.x, prev.stationary.P, FRAME * 1e-9, None, None, 0.0, cfg)
    z, R = ref_obs(2005.0, 0.302, 0.0, cfg)
    close(st.stationary, *ref_update(xs, Ps, z, R))


def test_a_dt_zero_tick_with_nothing_changed_leaves_the_state_bit_identical():
    st, _ = ball_step(None, btick(0, 2000.0, 0.3), filter_preset("physical"))
    st, _ = ball_step(st, btick(1, 2001.0, 0.3), filter_preset("physical"))
    again, _ = ball_step(st, btick(2, t_ns=st.time_ns), filter_preset("physical"))
    assert np.array_equal(again.moving.P, st.moving.P) and np.array_equal(again.moving.x, st.moving.x)
    assert np.array_equal(again.stationary.P, st.stationary.P)


PHYS = filter_preset("physical")


def _p(*rows):
    return np.array(rows, dtype=float)


def test_odometry_transform_both_states_with_a_correlated_covariance():
    """p' = R(-turn)(p - (f, l)), v' = R(-turn) v, P' = T P T^T; translation noise isotropic,
    turn noise through (p'_y, -p'_x, v'_y, -v'_x) (docs/filters.md step 2)."""
    f, l, t = 120.0, -40.0, 0.3
    rot = _p([math.cos(t), math.sin(t)], [-math.sin(t), math.cos(t)])
    st2 = (0.1 * math.hypot(f, l)) ** 2
    x4 = np.array([1500.0, 700.0, -300.0, 200.0])
    P4 = _p([5, 1, 0.5, 0.2], [1, 4, 0.1, 0.3], [0.5, 0.1, 9, 2], [0.2, 0.3, 2, 8])
    xn, Pn, Qo = b.odometry_transform(x4, P4, f, l, t, PHYS)
    T = np.kron(np.eye(2), rot)
    want = T @ (x4 - [f, l, 0.0, 0.0])
    np.testing.assert_allclose(xn, want, rtol=1e-12)
    np.testing.assert_allclose(Pn, T @ P4 @ T.T, rtol=1e-12)
    J = np.array([want[1], -want[0], want[3], -want[2]]) * 0.1 * t
    np.testing.assert_allclose(Qo, np.outer(J, J) + np.diag([st2, st2, 0.0, 0.0]), rtol=1e-12)
    x2, P2 = x4[:2], P4[:2, :2]
    xn, Pn, Qo = b.odometry_transform(x2, P2, f, l, t, PHYS)
    np.testing.assert_allclose(xn, want[:2], rtol=1e-12)
    np.testing.assert_allclose(Pn, rot @ P2 @ rot.T, rtol=1e-12)
    np.testing.assert_allclose(Qo, np.outer(J[:2], J[:2]) + st2 * np.eye(2), rtol=1e-12)


def test_head_inflation_is_a_polar_covariance_at_the_position():
    cfg = dataclasses.replace(PHYS, head_pitch_gain=0.7, head_yaw_gain=0.4)
    px, py, dyaw, dpitch = 1200.0, -500.0, -0.05, 0.02
    d, h = math.hypot(px, py), math.atan2(py, px)
    J = polar_J(d, h)
    C = J @ np.diag([(0.7 * 0.02 * d) ** 2, (0.4 * 0.05) ** 2]) @ J.T
    assert b.head_inflation(px, py, dyaw, dpitch, cfg) == pytest.approx((C[0, 0], C[0, 1], C[1, 1]), rel=1e-12)
    d = math.hypot(0.6, 0.8)                                    # 1 mm away: still a polar covariance
    J = polar_J(d, math.atan2(0.8, 0.6))
    C = J @ np.diag([(0.7 * 0.02 * d) ** 2, (0.4 * 0.05) ** 2]) @ J.T
    assert b.head_inflation(0.6, 0.8, dyaw, dpitch, cfg) == pytest.approx((C[0, 0], C[0, 1], C[1, 1]), rel=1e-12)
    assert b.head_inflation(0.0, 0.0, dyaw, dpitch, cfg) == (0.0, 0.0, 0.0)


def test_forget_velocity_keeps_the_position_and_resets_the_velocity_prior():
    P = _p([5, 1, 3, 2], [1, 4, 1, 3], [3, 1, 9, 2], [2, 3, 2, 8])
    cand, candP = np.array([1.0, 2.0]), np.eye(2)
    m = b._forget_velocity(ModeState(np.array([10.0, 20.0, 30.0, 40.0]), P, 1, cand, candP, 0.2, 5.0), PHYS)
    assert m.x.tolist() == [10.0, 20.0, 0.0, 0.0]
    np.testing.assert_array_equal(m.P, _p([5, 1, 0, 0], [1, 4, 0, 0], [0, 0, 1e6, 0], [0, 0, 0, 1e6]))
    # the run of outliers is the mode's, not the velocity's: kept whole (with its age and growth)
    assert m.outliers == 1 and m.cand is cand and m.cand_P is candP and (m.cand_age_s, m.cand_grow_mm2) == (0.2, 5.0)


def test_a_held_outlier_may_move_at_the_agree_speed():
    """The held outlier's covariance grows by (outlier_agree_speed_mm_s dt)^2 per axis; that
    growth is returned too (two-point re-initialisation takes it back out, item 6)."""
    c, cP = np.array([1000.0, 200.0]), _p([50, 5], [5, 40])
    g = (3000.0 * 0.1) ** 2
    c2, cP2, g2 = b._carry_candidate(c, cP, 0.1, None, PHYS)
    assert c2.tolist() == [1000.0, 200.0] and g2 == pytest.approx(g, rel=1e-12)
    np.testing.assert_allclose(cP2, cP + g * np.eye(2), rtol=1e-12)
    c3, cP3, g3 = b._carry_candidate(c, cP, 0.1, (100.0, 0.0, 0.0), PHYS)   # walked 100 mm towards it
    assert c3.tolist() == pytest.approx([900.0, 200.0]) and g3 == pytest.approx(g, rel=1e-12)
    st2 = (0.1 * 100.0) ** 2
    np.testing.assert_allclose(cP3, cP + (g + st2) * np.eye(2), rtol=1e-12)


@pytest.mark.parametrize("y, S", [((30.0, -20.0), _p([400, 120], [120, 300])), ((5.0, 1.0), _p([0.5, 0.1], [0.1, 0.5]))])
def test_gate_distance_is_the_squared_mahalanobis_distance(y, S):
    want = float(np.array(y) @ np.linalg.inv(S) @ np.array(y))
    assert b._mahalanobis2(*y, S[0, 0], S[0, 1], S[1, 1]) == pytest.approx(want, rel=1e-12)


def test_gate_distance_of_a_singular_covariance_is_infinite():
    assert b._mahalanobis2(1.0, 1.0, 1.0, 1.0, 1.0) == math.inf      # det = 0
    assert b._mahalanobis2(1.0, 1.0, 1.0, 2.0, 1.0) == math.inf      # det < 0


def test_agreeing_outliers_need_a_held_one_and_the_gate_is_inclusive():
    cfg = dataclasses.replace(PHYS, gate_chi2=4.0)
    R = _p([0.5, 0.25], [0.25, 0.5])
    held = ModeState(np.zeros(2), np.eye(2), 1, np.array([100.0, 0.0]), _p([0.5, -0.25], [-0.25, 0.5]))
    # cand_P + R = I: distance^2 of (2, 0) is exactly 4
    assert b._agrees(held, np.array([102.0, 0.0]), R, cfg)
    assert not b._agrees(held, np.array([102.01, 0.0]), R, cfg)
    R2 = _p([1.5, 0.7], [0.7, 2.5])                              # distinct entries: each is used where it belongs
    S = held.cand_P + R2
    y = np.array([1.0, -1.5])
    assert b._agrees(held, held.cand + y, R2, dataclasses.replace(PHYS, gate_chi2=float(y @ np.linalg.inv(S) @ y) + 1e-9))
    assert not b._agrees(held, held.cand + y, R2, dataclasses.replace(PHYS, gate_chi2=float(y @ np.linalg.inv(S) @ y) - 1e-9))
    assert not b._agrees(msgspec.structs.replace(held, outliers=0), np.array([100.0, 0.0]), R, cfg)
    assert not b._agrees(ModeState(np.zeros(2), np.eye(2), 2), np.array([100.0, 0.0]), R, cfg)


def test_an_agreeing_outlier_extends_the_run_by_one():
    cfg = dataclasses.replace(PHYS, gate_reinit_frames=3)
    held = ModeState(np.zeros(2), np.eye(2), 1, np.array([100.0, 0.0]), np.eye(2))
    m, what = b._outlier(held, np.array([100.0, 0.0]), np.eye(2), cfg)
    assert what == b.OUTLIER and m.outliers == 2
    m, what = b._outlier(m, np.array([100.0, 0.0]), np.eye(2), cfg)
    assert what == b.REINIT


def test_measure_gate_lost_and_variance_rules():
    R = np.eye(2) * 100.0
    far = np.array([1000.0, 0.0])
    m = ModeState(np.zeros(4), np.diag([100.0, 100.0, 1e4, 1e4]))
    mm, rep, what = b._measure(m, far, R, PHYS)                  # not lost by default: held as an outlier
    assert (what, rep, mm.outliers) == (b.OUTLIER, 0, 1)
    mm, rep, what = b._measure(m, far, R, PHYS, True)            # lost: re-initialised at the detection
    assert (what, rep) == (b.REINIT, 0) and mm.x.tolist() == [1000.0, 0.0, 0.0, 0.0] and mm.P[2, 2] == 1e6
    near = np.array([20.0, 0.0])
    mm, rep, what = b._measure(m, near, R, PHYS)
    assert (what, rep, mm.outliers) == (b.ACCEPTED, 0, 0)
    for var, what_ in [(1e6, b.ACCEPTED), (0.5e6, b.ACCEPTED), (1e6 + 1.0, b.REINIT)]:   # trace / 2 > 1e6 only
        big = ModeState(np.zeros(2), np.diag([var, var]))
        mm, rep, what = b._measure(big, near, R, PHYS)
        assert what == what_ and rep == 0
    # S = 200 I, innovation (60, 0): distance^2 exactly 18; a gate of 18 lets it in
    mm, rep, what = b._measure(ModeState(np.zeros(2), np.eye(2) * 100.0), np.array([60.0, 0.0]), R,
                               dataclasses.replace(PHYS, gate_chi2=18.0))
    assert what == b.ACCEPTED


def test_measure_repairs_a_posterior_that_lost_definiteness_once():
    """A nearly singular prior (correlation 0.999999) and R = 1e-12 I: P - K P cancels to a
    matrix with negative eigenvalues (the report's "negative variances"); the posterior is
    repaired, once, and is positive definite."""
    m = ModeState(np.zeros(2), 1e6 * _p([1.0, 0.999999], [0.999999, 1.0]))
    mm, rep, what = b._measure(m, np.array([0.1, 0.1]), np.eye(2) * 1e-12, PHYS)
    assert (what, rep) == (b.ACCEPTED, 1)
    assert np.all(np.linalg.eigvalsh(mm.P) > 0) and mm.x.tolist() == pytest.approx([0.1, 0.1])


@pytest.mark.parametrize("P, pd", [
    (_p([2, -0.5], [-0.5, 2]), True), (_p([0.5, 0.0], [0.0, 0.5]), True), (_p([1, 2], [2, 1]), False),
    (_p([-1, 0.1], [0.1, -1]), False), (_p([0, 0], [0, 1]), False),
    (_p([1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 2], [0, 0, 2, 1]), False),     # 4x4: the whole matrix counts
    (np.eye(4), True),
])
def test_positive_definite_test(P, pd):
    assert bool(b._is_pd(P)) is pd


@pytest.mark.parametrize("P, v, w", [
    (_p([1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 0.5, 0.1], [0, 0, 0.1, 0.25]), (3.0, -2.0), None),
    (_p([1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 1], [0, 0, 1, 1]), (3.0, -2.0), 0.0),            # det = 0
    (_p([1, 0, 0, 0], [0, 1, 0, 0], [0, 0, -1, 0], [0, 0, 0, -1]), (3.0, -2.0), 0.0),          # not PD: w < 0
    (_p([1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1e-3, 0], [0, 0, 0, 1e-3]), (math.inf, 0.0), 0.0),
])
def test_mode_weight_is_v_sigma_inverse_v_or_zero(P, v, w):
    x = np.array([0.0, 0.0, *v])
    if w is None:
        S = P[2:, 2:]
        w = float(np.array(v) @ np.linalg.inv(S) @ np.array(v))
        assert b.mode_weight(x, P) == pytest.approx(w, rel=1e-12)
    else:
        assert b.mode_weight(x, P) == w


def test_mode_switch_thresholds_and_dwell_are_strict():
    """Enter moving when w > threshold, leave when w < threshold * exit ratio, no switch until
    mode_min_dwell_s has passed (at exactly 0.1 s it has)."""
    ms = 100_000_000
    assert b._mode("stationary", 0, ms, 5.0, PHYS) == ("moving", ms)
    assert b._mode("stationary", 0, ms - 1, 5.0, PHYS) == ("stationary", 0)
    assert b._mode("stationary", 0, ms, 4.0, PHYS) == ("stationary", 0)
    assert b._mode("moving", 0, ms, 2.0, PHYS) == ("moving", 0)
    assert b._mode("moving", 0, ms, 1.99, PHYS) == ("stationary", ms)


def test_fx_moving_decelerates_slow_balls_and_gentle_decelerations_too():
    """p += v t - a t^2 v / (2|v|) with t = min(dt, |v|/a); |v| -= a dt, not below 0."""
    s = np.array([[0.0, 0.0, 0.3, 0.4]])                         # 0.5 mm/s, decel 400: stops after 1.25 ms
    out = b.fx_moving(s, 0.1, decel_mm_s2=400.0)
    t = 0.5 / 400.0
    assert out[0].tolist() == pytest.approx([0.3 * (t - 400.0 * t * t / 2 / 0.5), 0.4 * (t - 400.0 * t * t / 2 / 0.5), 0.0, 0.0])
    s = np.array([[0.0, 0.0, 300.0, -400.0]])                    # 500 mm/s, a gentle 0.5 mm/s^2
    out = b.fx_moving(s, 2.0, decel_mm_s2=0.5)
    k = (2.0 - 0.5 * 0.5 * 4.0 / 500.0)
    assert out[0].tolist() == pytest.approx([300.0 * k, -400.0 * k, 300.0 * (1 - 0.5 * 2 / 500), -400.0 * (1 - 0.5 * 2 / 500)])


@pytest.mark.parametrize("d, ok", [(0.5, True), (20000.0, True), (20000.5, False), (0.0, False)])
def test_detection_distance_range(d, ok):
    assert (b.observation(r.VisionBall(frame=0, seen=True, distance_mm=d, heading_rad=0.1), 0.0, PHYS) is not None) is ok


def test_output_before_the_first_detection_is_an_all_zero_invalid_estimate():
    pose = r.RobotPose(x_mm=-1000.0, y_mm=250.0, theta_rad=0.4, cov=[[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]])
    st, e = ball_step(None, btick(4, pose=pose), PHYS)
    assert e == no_ball_yet(4, -1000.0, 250.0)


def test_moving_output_is_the_moving_mode_and_stationary_output_has_no_velocity():
    cfg = dataclasses.replace(PHYS, mode_threshold=1e-9, mode_min_dwell_s=0.0)     # moving as soon as w > 0
    st = None
    for i in range(6):
        st, e = ball_step(st, btick(i, 1500.0 + 30.0 * i, 0.2), cfg)
    assert e.mode == "moving"
    assert [e.x_mm, e.y_mm, e.vx_mm_s, e.vy_mm_s] == st.moving.x.tolist() and e.cov == st.moving.P.tolist()
    cfg = dataclasses.replace(PHYS, mode_threshold=1e12)
    st = None
    for i in range(6):
        st, e = ball_step(st, btick(i, 1500.0 + 30.0 * i, 0.2), cfg)
    assert e.mode == "stationary" and (e.vx_mm_s, e.vy_mm_s) == (0.0, 0.0) and st.moving.x[2] != 0.0
    assert [e.x_mm, e.y_mm] == st.stationary.x.tolist() and e.cov == st.stationary.P.tolist()


def _still(n=30, d=1500.0, h=0.2, cfg=PHYS, st=None):
    for i in range(n):
        st, e = ball_step(st, btick(i, d, h), cfg)
    return st


def _unseen(st, k0, n, cfg=PHYS):
    for i in range(k0, k0 + n):
        st, e = ball_step(st, btick(i), cfg)
    return st


@pytest.mark.parametrize("unseen, lost", [(30, True), (29, False)])
def test_lost_after_exactly_lost_reinit_frames_a_far_detection_is_used_at_once(unseen, lost):
    """After lost_reinit_frames (30) frames without a used detection, a detection outside a
    mode's gate re-initialises that mode at once (the stationary one here); the moving mode,
    whose gate has grown enough to take it, updates with it and is not re-initialised."""
    st = _unseen(_still(), 30, unseen)
    z = np.array([2400.0 * math.cos(0.2), 2400.0 * math.sin(0.2)])
    st, e = ball_step(st, btick(30 + unseen, 2400.0, 0.2), PHYS)
    if lost:
        assert e.seen and e.frames_since_seen == 0
        assert st.stationary.x.tolist() == pytest.approx(z.tolist(), abs=1e-9)            # re-initialised
        assert math.hypot(*(st.moving.x[:2] - z)) > 50.0                                  # fused, not re-initialised
        assert st.moving.P[0, 0] < PHYS.init_vel_var_mm2_s2 and st.stationary.outliers == 0
    else:
        assert not e.seen and e.frames_since_seen == unseen + 1 and st.stationary.outliers == 1


def test_a_mode_that_accepted_the_detection_is_not_reinitialised_with_the_other():
    """The moving mode re-initialises (its position variance passed lost_reinit_var_mm2), the
    stationary one took the detection: only the moving mode is re-initialised."""
    cfg = dataclasses.replace(PHYS, lost_reinit_var_mm2=5e4)
    st = _unseen(_still(cfg=cfg), 30, 29, cfg)
    z = np.array([2100.0 * math.cos(0.2), 2100.0 * math.sin(0.2)])
    prior = st.stationary
    st, e = ball_step(st, btick(59, 2100.0, 0.2), cfg)
    assert st.moving.x.tolist() == pytest.approx([z[0], z[1], 0.0, 0.0], abs=1e-9)
    assert math.hypot(*(st.stationary.x - z)) > 50.0 and math.hypot(*(st.stationary.x - prior.x)) > 10.0
    assert e.seen and e.mode == "stationary"


def test_a_rolling_ball_is_seen_every_frame_while_moving():
    """'seen' is the reported mode's use of the detection: while moving, the moving mode's,
    even on the frames the stationary mode gates the rolling ball out."""
    st, gated_while_moving = None, 0
    for i in range(45):
        t = i / 30
        st, e = ball_step(st, btick(i, 800.0 + 2000.0 * t - 200.0 * t * t, 0.1), PHYS)
        if e.mode == "moving":
            gated_while_moving += st.stationary.outliers == 1
            assert e.seen and e.frames_since_seen == 0
    assert gated_while_moving >= 1 and e.mode == "moving"


def _held_outlier(cfg):
    """A tracked still ball, 25 unseen frames, one detection 1.2 m off (the moving mode's
    grown gate takes it, the stationary mode's does not): the outlier is held."""
    rng = np.random.default_rng(7)
    st = None
    for i in range(60):
        st, e = ball_step(st, btick(i, 2000.0 + rng.normal(0, 110.0), 0.1 + rng.normal(0, 0.02)), cfg)
    st = _unseen(st, 60, 25, cfg)
    before = st
    st, e = ball_step(st, btick(85, 2600.0, -0.4), cfg)
    return before, st, e


def test_a_held_outlier_keeps_its_w_and_its_rollback_state_follows_the_robot():
    before, st, e = _held_outlier(LIN)
    assert st.moving_alt is not None and st.pending_w > 0.0 and e.mode == "stationary"
    xa, Pa = ref_predict(before.moving.x, before.moving.P, FRAME * 1e-9, None, None, 0.0, LIN)
    close(st.moving_alt, xa, Pa)                                  # the moving mode without the outlier
    w0 = st.pending_w
    odo0 = r.Odometry(forward_mm=0.0, left_mm=0.0, turn_rad=0.0)
    head0 = r.HeadAngles(yaw_rad=0.0, pitch_rad=0.0)
    prev, st = st, ball_step(st, btick(86, odo=odo0, head=head0), LIN)[0]     # first odometry/head: held only
    close(st.moving_alt, *ref_predict(prev.moving_alt.x, prev.moving_alt.P, FRAME * 1e-9, None, None, 0.0, LIN))
    odo1 = r.Odometry(forward_mm=40.0, left_mm=-10.0, turn_rad=0.05)
    head1 = r.HeadAngles(yaw_rad=0.2, pitch_rad=-0.1)
    prev, (st, e) = st, ball_step(st, btick(87, odo=odo1, head=head1), LIN)
    assert st.pending_w == w0 and st.moving_alt is not None          # no detection: nothing decided yet
    close(st.moving_alt, *ref_predict(prev.moving_alt.x, prev.moving_alt.P, FRAME * 1e-9, (40.0, -10.0, 0.05),
                                      (0.2, -0.1), 0.0, LIN))
    fallen = btick(88, 2000.0, 0.1, odo=odo1, head=head1, stance="fallen")
    unstable = LIN.unstable_var_mm2_s * FRAME * 1e-9
    # the seed's rule (unstable_sd_frac = 0): a fallen robot's detection is not used, nothing is decided
    prev, (st0, e) = st, ball_step(st, fallen, dataclasses.replace(LIN, unstable_sd_frac=0.0))
    assert st0.pending_w == w0
    close(st0.moving_alt, *ref_predict(prev.moving_alt.x, prev.moving_alt.P, FRAME * 1e-9, None, None, unstable, LIN))
    # physical (item 7): it is used, with the distance sigma widened; it does not agree with the held
    # outlier, so the moving mode rolls back to the state without it and takes this detection instead
    st, e = ball_step(st, fallen, LIN)
    assert st.moving_alt is None and st.pending_w == 0.0 and e.seen and e.mode == "stationary"
    z, R = ref_obs(2000.0, 0.1, 0.0, LIN, unstable=True)
    close(st.moving, *ref_update(*ref_predict(prev.moving_alt.x, prev.moving_alt.P, FRAME * 1e-9, None, None,
                                              unstable, LIN), z, R))


def test_without_hold_unconfirmed_the_outlier_stays_in_the_moving_mode():
    cfg = dataclasses.replace(LIN, hold_unconfirmed=False)
    before, st, e = _held_outlier(cfg)
    assert st.moving_alt is None and st.pending_w == 0.0
    xa, _ = ref_predict(before.moving.x, before.moving.P, FRAME * 1e-9, None, None, 0.0, cfg)
    assert math.hypot(*(st.moving.x[:2] - xa[:2])) > 100.0          # the outlier moved it


def _state(moving, stationary, repairs=5, alt=None):
    return b.BallState(time_ns=0, moving=moving, stationary=stationary, repairs=repairs, mode_since_ns=0, moving_alt=alt)


def test_repairs_of_every_mode_and_step_add_up():
    """BallState.repairs counts covariance repairs (filters.ukf): from a checkpoint whose
    moving (and held) covariance is indefinite and whose stationary covariance overflows, one
    tick adds one repair per mode and time update; the overflowing mode keeps its last state."""
    bad4 = np.diag([1e4, 1e4, 1e4, -1.0])
    huge = ModeState(np.array([1500.0, 0.0]), np.eye(2) * 1.7e308)
    st0 = _state(ModeState(np.array([5000.0, 0.0, 0.0, 0.0]), bad4), huge,
                 alt=ModeState(np.array([5000.0, 0.0, 0.0, 0.0]), bad4))
    with np.errstate(over="ignore"):
        st, e = ball_step(st0, btick(1, t_ns=FRAME), PHYS)      # no detection: time updates only
    assert st.repairs == 5 + 1 + 1 + 1                           # moving, stationary (overflow), held
    assert st.stationary is huge and np.all(np.linalg.eigvalsh(st.moving.P) > 0)
    assert np.all(np.linalg.eigvalsh(st.moving_alt.P) > 0)


def test_a_measurement_repair_is_added_to_the_count():
    """Noise-free detections (R = 1e-12 I) on a nearly singular stationary covariance: the
    update loses definiteness (computed here), the step repairs it and counts it."""
    cfg = dataclasses.replace(PHYS, q_stat_mm2_s=0.0, sigma_d_frac=0.0, sigma_d_mm=0.0, sigma_h_rad=0.0,
                              r_floor_mm2=1e-12)
    P2 = 1e6 * _p([1.0, 0.999999], [0.999999, 1.0])
    z = np.array([1500.0 * math.cos(0.2), 1500.0 * math.sin(0.2)])
    xs, Ps = ref_update(z + 0.05, P2, z, np.eye(2) * 1e-12)
    assert np.any(np.linalg.eigvalsh(0.5 * (Ps + Ps.T)) <= 0)     # the cancellation the repair exists for
    st0 = _state(ModeState(np.array([-4000.0, 0.0, 0.0, 0.0]), np.eye(4) * 100.0), ModeState(z + 0.05, P2))
    st, e = ball_step(st0, btick(1, 1500.0, 0.2, t_ns=FRAME), cfg)
    assert st.repairs == 5 + 1 and np.all(np.linalg.eigvalsh(st.stationary.P) > 0)




def test_filter_config_refuses_an_unknown_preset_label():
    with pytest.raises(ValueError, match="unknown filter preset label 'x'"):
        FilterConfig(preset="x")


@pytest.mark.parametrize("P, pd", [(_p([1, 2], [2, 5]), True), (_p([1, 1], [1, 1]), False)])
def test_positive_definite_test_uses_the_determinant(P, pd):
    assert bool(b._is_pd(P)) is pd


def test_a_held_outlier_is_carried_through_odometry():
    m = ModeState(np.array([2000.0, 0.0]), np.eye(2) * 100.0, 1, np.array([1500.0, 300.0]), np.eye(2) * 50.0)
    m2, _ = b._time_update(m, 0.0, (500.0, 0.0, 0.0), None, 0.0, PHYS)
    assert m2.cand.tolist() == pytest.approx([1000.0, 300.0]) and m2.outliers == 1
    assert m2.cand_P[0, 0] == pytest.approx(50.0 + (0.1 * 500.0) ** 2)


def test_ukf_update_computes_in_float64_whatever_P_is():
    f = UnscentedKalmanFilter(2, 1, lambda s, dt: s, hx_x_point)
    g = UnscentedKalmanFilter(2, 1, lambda s, dt: s, hx_x_point)
    f.P = np.array([[3.3, 0.7], [0.7, 2.1]], dtype=np.float32)
    g.P = f.P.astype(float)
    f.update([1.7], R=0.3)
    g.update([1.7], R=0.3)
    np.testing.assert_array_equal(f.x, g.x)
    np.testing.assert_array_equal(f.P, g.P)


def test_after_lost_and_found_a_held_outliers_w_no_longer_counts():
    """A held outlier (w large), then the ball unseen for lost_reinit_frames: the next
    detection forgets the velocity and the held outlier with it; its w cannot switch the mode."""
    cfg = dataclasses.replace(PHYS, mode_min_dwell_s=0.0)
    _, st, _ = _held_outlier(cfg)
    assert st.moving_alt is not None and st.pending_w > cfg.mode_threshold
    st = _unseen(st, 86, 30, cfg)
    st, e = ball_step(st, btick(116, 2000.0, 0.1), cfg)
    assert e.mode == "stationary" and st.moving_alt is None and e.seen


def _fp_predict_decel(x, P, dt, cfg):
    """The moving mode's time update (docs/filters.md item 4: linear deceleration, stop, never
    reverse; white-noise acceleration) through filterpy's UKF with van der Merwe points."""
    from filterpy.kalman import MerweScaledSigmaPoints
    from filterpy.kalman import UnscentedKalmanFilter as FP

    def fx_point(s, dt):
        p, v = np.array(s[:2], float), np.array(s[2:], float)
        speed = math.hypot(v[0], v[1])
        if speed > 0.0:
            t = min(dt, speed / cfg.decel_mm_s2)
            p = p + v / speed * (speed * t - 0.5 * cfg.decel_mm_s2 * t * t)
            v = v / speed * max(0.0, speed - cfg.decel_mm_s2 * dt)
        return np.concatenate((p, v))

    f = FP(4, 2, dt, lambda s: np.asarray(s)[:2], fx_point,
           MerweScaledSigmaPoints(4, cfg.ukf_alpha, cfg.ukf_beta, cfg.ukf_kappa))
    f.x, f.P = np.array(x, float), np.array(P, float)
    q = cfg.q_acc_mm2_s3
    f.Q = np.kron(q * np.array([[dt ** 3 / 3, dt ** 2 / 2], [dt ** 2 / 2, dt]]), np.eye(2))   # (x, y, vx, vy)
    f.predict()
    return f.x.copy(), f.P.copy()


def _rolling_then_unseen(cfg):
    """A ball rolling out at 2 m/s from 0.8 m (decel 400 mm/s^2), seen 30 frames, unseen 31."""
    st = None
    for i in range(30):
        t = i / 30
        st, e = ball_step(st, btick(i, 800.0 + 2000.0 * t - 200.0 * t * t, 0.1), cfg)
    assert e.mode == "moving"
    modes = []
    for i in range(30, 61):
        st, e = ball_step(st, btick(i), cfg)
        modes.append(e.mode)
    return st, modes


@pytest.mark.parametrize("hold", [True, False])
def test_a_rolling_ball_lost_and_found_where_it_vanished(hold):
    """Lost and found of a rolling ball (unseen for 31 > lost_reinit_frames frames, the moving
    mode extrapolating it 1.3 m on) found where it vanished. With ``unseen_hold`` (physical,
    item 9) the mode stays moving while unseen and the moving mode keeps its velocity: the
    detection is a Kalman update of its prediction (inside its grown gate). Without it (the
    report's w rule; w is still above the exit threshold after 1 s here) the found detection
    meets a moving mode whose velocity was reset to the prior (item 6: v = 0, uncorrelated),
    so the velocity stays exactly 0. Either way the estimate is then stationary and seen."""
    cfg = dataclasses.replace(PHYS, unseen_hold=hold)
    last = 800.0 + 2000.0 * 29 / 30 - 200.0 * (29 / 30) ** 2
    st, modes = _rolling_then_unseen(cfg)
    assert set(modes) == {"moving"}
    assert st.moving.x[0] > last * math.cos(0.1) + 1000.0                # extrapolated far past it
    xp, Pp = _fp_predict_decel(st.moving.x, st.moving.P, FRAME * 1e-9, cfg)
    if not hold:                                                          # the velocity forgotten
        xp = np.array([xp[0], xp[1], 0.0, 0.0])
        Pp = np.block([[Pp[:2, :2], np.zeros((2, 2))], [np.zeros((2, 2)), cfg.init_vel_var_mm2_s2 * np.eye(2)]])
    st, e = ball_step(st, btick(61, last, 0.1), cfg)
    z, R = ref_obs(last, 0.1, 0.0, cfg)
    xm, Pm = ref_update(xp, Pp, z, R)
    np.testing.assert_allclose(st.moving.x, xm, rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(st.moving.P, Pm, rtol=1e-8, atol=1e-3)
    if hold:
        assert xm[2] < -100.0                                            # found behind: the velocity is pulled back
    else:
        assert st.moving.x[2:].tolist() == [0.0, 0.0]
    assert e.mode == "stationary" and e.seen and e.frames_since_seen == 0


@pytest.mark.parametrize("d0, moving", [(500.0, True), (2500.0, False)])
def test_two_point_reinitialisation_is_the_kalman_form_of_the_two_point_velocity(d0, moving):
    """docs/filters.md item 6, ``reinit_velocity``: a still ball kicked out of both gates. The
    moving mode re-initialised by two agreeing outliers starts from the first (carried
    through the robot's walk, its own R and the odometry noise: the agreement allowance taken
    back out) with the prior velocity, is carried to the second at constant velocity over the
    time between them and updated with it; the mode is then what the w rule says, at once.
    Near the robot the pair is precise enough to be "moving" (w > 4), far away it is not."""
    odo0 = r.Odometry(forward_mm=0.0, left_mm=0.0, turn_rad=0.0)
    st = None
    for i in range(30):
        st, e = ball_step(st, btick(i, d0 + (2.0 if i % 2 else -2.0), 0.0, odo=odo0), PHYS)
    assert e.mode == "stationary"
    z1, R1 = ref_obs(math.hypot(d0, 350.0), math.atan2(350.0, d0), 0.0, PHYS)
    st, e = ball_step(st, btick(30, math.hypot(d0, 350.0), math.atan2(350.0, d0), odo=odo0), PHYS)
    assert st.moving.outliers == 1 and st.stationary.outliers == 1 and not e.seen and st.moving_alt is None
    st, e = ball_step(st, btick(31, odo=odo0), PHYS)                        # unseen in between
    f, l, t = 20.0, 10.0, 0.03
    odo1 = r.Odometry(forward_mm=f, left_mm=l, turn_rad=t)
    rot = np.array([[math.cos(t), math.sin(t)], [-math.sin(t), math.cos(t)]])
    c = rot @ (z1 - [f, l])
    J = np.array([c[1], -c[0]]) * PHYS.odo_turn_frac * abs(t)
    Rc = rot @ R1 @ rot.T + np.outer(J, J) + (PHYS.odo_trans_frac * math.hypot(f, l)) ** 2 * np.eye(2)
    p2 = c + [0.0, 200.0]                                                   # 200 mm on in two frames
    d2, h2 = math.hypot(*p2), math.atan2(p2[1], p2[0])
    st, e = ball_step(st, btick(32, d2, h2, odo=odo1), PHYS)
    z2, R2 = ref_obs(d2, h2, 0.0, PHYS)
    P0 = np.zeros((4, 4))
    P0[:2, :2] = Rc
    P0[2, 2] = P0[3, 3] = PHYS.init_vel_var_mm2_s2
    F = np.eye(4)
    F[0, 2] = F[1, 3] = 2 * FRAME * 1e-9
    xm, Pm = ref_update(F @ [c[0], c[1], 0.0, 0.0], F @ P0 @ F.T, z2, R2)
    close(st.moving, xm, Pm)
    w = float(xm[2:] @ np.linalg.solve(Pm[2:, 2:], xm[2:]))
    assert (w > PHYS.mode_threshold) is moving
    assert e.mode == ("moving" if moving else "stationary") and e.seen and e.frames_since_seen == 0
    assert st.stationary.x.tolist() == pytest.approx(z2.tolist(), abs=1e-9)   # re-initialised at the detection
    # the report's rule (reinit_velocity off): the same pair re-initialises at the detection, v = 0
    cfg = dataclasses.replace(PHYS, reinit_velocity=False)
    st = None
    for i in range(30):
        st, e = ball_step(st, btick(i, d0 + (2.0 if i % 2 else -2.0), 0.0, odo=odo0), cfg)
    for i, dh in ((30, (math.hypot(d0, 350.0), math.atan2(350.0, d0))), (31, (None, None)), (32, (d2, h2))):
        st, e = ball_step(st, btick(i, *dh, odo=odo1 if i == 32 else odo0), cfg)
    assert st.moving.x.tolist() == pytest.approx([z2[0], z2[1], 0.0, 0.0], abs=1e-9) and e.mode == "stationary"


@pytest.mark.parametrize("decel", [400.0, 0.5, 0.0])
def test_an_unseen_rolling_ball_rolls_out_where_its_last_speed_stops_it(decel):
    """docs/filters.md item 9 (unseen_hold): when the moving mode last used a detection its
    speed s and stopping point p + v s / (2 decel) are kept (p without a deceleration),
    the point carried through odometry while unseen; once s - decel t_unseen < stopped_mm_s
    the mode becomes stationary there."""
    cfg = dataclasses.replace(PHYS, decel_mm_s2=decel)
    odo = [0.0, 0.0, 0.0]
    st = None
    for i in range(20):                                        # rolling away at ~1 m/s
        st, e = ball_step(st, btick(i, 1200.0 + 33.0 * i, 0.2, odo=r.Odometry(forward_mm=0.0, left_mm=0.0, turn_rad=0.0)),
                          cfg)
    assert e.mode == "moving" and e.seen
    x = st.moving.x
    s = math.hypot(x[2], x[3])
    reach = s / (2 * decel) if decel > 0 else 0.0
    stop = np.array([x[0] + x[2] * reach, x[1] + x[3] * reach])
    assert (st.roll.speed_mm_s, st.roll.unseen_s) == (pytest.approx(s, rel=1e-12), 0.0)
    np.testing.assert_allclose(st.roll.stop_at, stop, rtol=1e-12)
    if decel < 1.0:                # a stopping speed it reaches in ~10 frames (without deceleration: at once)
        cfg = dataclasses.replace(cfg, stopped_mm_s=s - decel * 0.3 if decel > 0 else s + 1.0)
    unseen = 0.0
    for i in range(20, 200):                                  # unseen; the robot walks and turns
        f, l, t = 12.0, -3.0, 0.01
        odo = [odo[0] + f, odo[1] + l, odo[2] + t]
        st, e = ball_step(st, btick(i, odo=r.Odometry(forward_mm=odo[0], left_mm=odo[1], turn_rad=odo[2])), cfg)
        unseen += FRAME * 1e-9
        rot = np.array([[math.cos(t), math.sin(t)], [-math.sin(t), math.cos(t)]])
        stop = rot @ (stop - [f, l])
        np.testing.assert_allclose(st.roll.stop_at, stop, rtol=1e-9)
        assert st.roll.unseen_s == pytest.approx(unseen, rel=1e-9)
        if s - decel * unseen < cfg.stopped_mm_s:
            break
        assert e.mode == "moving"
    assert e.mode == "stationary" and not e.seen
    assert [e.x_mm, e.y_mm] == pytest.approx(stop.tolist(), rel=1e-9)
    assert e.cov == st.moving.P[:2, :2].tolist()


def _kickoff_ticks(pose, n_set=3):
    def gtick(i, d, h, state):
        v = r.VisionBall(frame=i, seen=d is not None, distance_mm=d, heading_rad=h)
        return Tick(robot=1, frame=i, time_ns=i * FRAME, vision=v, pose=pose, game=r.GameState(state=state))
    return [gtick(i, 1500.0 + 50.0 * i, 0.1, "playing") for i in range(20)] + [gtick(20 + k, None, None, "set")
                                                                             for k in range(n_set)]


def _placed_R(pose, cfg):
    """The centre mark in the robot frame, p = R(-theta) (0 - (x, y)); its covariance from
    the pose's through the Jacobian taken here by central differences, plus placement_sd^2."""
    def mark(px, py, th):
        return np.array([math.cos(th) * -px + math.sin(th) * -py, -math.sin(th) * -px + math.cos(th) * -py])
    p0 = np.array([pose.x_mm, pose.y_mm, pose.theta_rad])
    J = np.zeros((2, 3))
    for k, h in enumerate((1e-3, 1e-3, 1e-7)):
        d = np.zeros(3)
        d[k] = h
        J[:, k] = (mark(*(p0 + d)) - mark(*(p0 - d))) / (2 * h)
    return mark(*p0), J @ np.array(pose.cov) @ J.T + cfg.placement_sd_mm ** 2 * np.eye(2)


@pytest.mark.parametrize("preset", ["physical", "imm"])
def test_kick_off_placement_is_on_entering_set_with_the_pose_covariance(preset):
    """Kick-off placement (docs/filters.md): on entering "set" (normal phase) both modes start
    on the centre mark, its covariance the pose's carried into the robot frame (correlated,
    heading uncertain) plus placement_sd_mm^2; the next "set" ticks are time updates (the
    position variance grows by q_stat dt), not placements again."""
    cfg = filter_preset(preset)
    pose = r.RobotPose(x_mm=-2400.0, y_mm=700.0, theta_rad=0.6, cov=[[900.0, 300.0, 2.0], [300.0, 400.0, -1.5],
                                                                       [2.0, -1.5, 0.01]])
    ticks = _kickoff_ticks(pose)
    st = None
    outs = []
    for t in ticks:
        st, e = ball_step(st, t, cfg)
        outs.append((st, e))
    z, R = _placed_R(pose, cfg)
    st, e = outs[20]
    sx = st.stationary.x if preset == "physical" else st.x[1][:2]
    sP = st.stationary.P if preset == "physical" else st.P[1][:2, :2]
    np.testing.assert_allclose(sx, z, rtol=1e-9)
    np.testing.assert_allclose(sP, R, rtol=1e-6)
    assert e.mode == "stationary" and not e.seen
    st2 = outs[21][0]
    sP2 = st2.stationary.P if preset == "physical" else st2.P[1][:2, :2]
    np.testing.assert_allclose(sP2 - sP, cfg.q_stat_mm2_s * FRAME * 1e-9 * np.eye(2), atol=1e-6)


@pytest.mark.parametrize("bad", ["nan_cov", "nan_x", "shape"])
def test_no_placement_without_a_sound_pose(bad):
    """A pose whose covariance is not finite, whose position is not, or whose covariance is
    not 3x3, places nothing: the ball stays where the filter had it."""
    cov = [[900.0, 0.0, 0.0], [0.0, 400.0, 0.0], [0.0, 0.0, 0.01]]
    kw = dict(x_mm=-2400.0, y_mm=700.0, theta_rad=0.6, cov=cov)
    if bad == "nan_cov":
        kw["cov"] = [[math.nan, 0.0, 0.0], [0.0, 400.0, 0.0], [0.0, 0.0, 0.01]]
    elif bad == "nan_x":
        kw["x_mm"] = math.nan
    else:                                  # the record itself refuses it now (a log's is an invalid message)
        kw["cov"] = [[900.0, 0.0], [0.0, 400.0]]
        with pytest.raises(ValueError, match="cov must be 3x3"):
            r.RobotPose(**kw)
        return
    pose = r.RobotPose(**kw)
    st = e = None
    for t in _kickoff_ticks(pose, n_set=1):
        prev, prev_e = st, e
        st, e = ball_step(st, t, PHYS)
    np.testing.assert_allclose(st.stationary.x, prev.stationary.x, atol=1e-9)      # not moved to a mark
    assert e.mode == prev_e.mode == "moving" and math.isfinite(e.x_mm) and np.isfinite(st.moving.P).all()


def test_a_fast_ball_lost_and_found_where_it_vanished_reinitialises_the_moving_mode():
    """Lost and found (item 6) for the moving mode: a ball rolling at 4 m/s, unseen for 31
    frames, extrapolated 3.6 m on, found where it vanished: outside the moving mode's gate
    (computed here), so that mode re-initialises at the detection with v = 0, although the
    stationary mode took the detection; the estimate is then stationary and seen."""
    st = None
    for i in range(30):
        t = i / 30
        st, e = ball_step(st, btick(i, 800.0 + 4000.0 * t - 200.0 * t * t, 0.1), PHYS)
    last = 800.0 + 4000.0 * 29 / 30 - 200.0 * (29 / 30) ** 2
    st = _unseen(st, 30, 31)
    z, R = ref_obs(last, 0.1, 0.0, PHYS)
    xp, Pp = _fp_predict_decel(st.moving.x, st.moving.P, FRAME * 1e-9, PHYS)
    assert float((z - xp[:2]) @ np.linalg.solve(Pp[:2, :2] + R, z - xp[:2])) > PHYS.gate_chi2
    st, e = ball_step(st, btick(61, last, 0.1), PHYS)
    assert st.moving.x.tolist() == pytest.approx([z[0], z[1], 0.0, 0.0], abs=1e-9) and st.moving.outliers == 0
    np.testing.assert_allclose(st.moving.P[:2, :2], R, rtol=1e-12)
    assert st.stationary.outliers == 0 and math.hypot(*(st.stationary.x - z)) > 1.0      # updated, not re-initialised
    assert e.mode == "stationary" and e.seen and e.frames_since_seen == 0


def test_the_roll_out_moves_the_stationary_mode_but_keeps_its_run_of_outliers():
    """When an unseen ball rolls out (item 9) the stationary mode is put at the stopping
    point; its held outlier (item 6: ModeState.cand, carried and grown) stays, so the next
    detection that agrees with it completes the run and re-initialises the mode at once."""
    sta = ModeState(np.array([900.0, 0.0]), np.diag([100.0, 100.0]), 1, np.array([1500.0, 600.0]),
                    np.diag([2e4, 2e4]), 0.1, 1e4)
    mov = ModeState(np.array([1000.0, 0.0, 100.0, 0.0]), np.diag([100.0, 100.0, 1e4, 1e4]))
    st0 = b.BallState(time_ns=0, moving=mov, stationary=sta, mode="moving", mode_since_ns=0, frames_since_seen=5,
                      roll=b.RollOut(60.0, 0.0, np.array([1010.0, 0.0])))
    st1, e1 = ball_step(st0, btick(1), PHYS)                      # 60 - 400 dt < 50 mm/s: rolled out
    assert e1.mode == "stationary" and st1.stationary.x.tolist() == [1010.0, 0.0]
    assert (st1.stationary.outliers, st1.stationary.cand.tolist()) == (1, [1500.0, 600.0])
    assert st1.stationary.cand_age_s == pytest.approx(0.1 + FRAME * 1e-9, rel=1e-12)
    d, h = math.hypot(1500.0, 620.0), math.atan2(620.0, 1500.0)
    st2, e2 = ball_step(st1, btick(2, d, h), PHYS)
    z, _ = ref_obs(d, h, 0.0, PHYS)
    assert e2.seen and e2.mode == "stationary" and st2.stationary.x.tolist() == pytest.approx(z.tolist(), abs=1e-9)


# ------------------------------------------------------------------ survivors of the run at fa56c97 (docs/testing.md)
def test_the_imm_preset_is_the_physical_one_with_the_imm_model_and_labelled_imm():
    """filter_preset("imm"): the physical preset's constants with model "imm", labelled "imm"
    (the label names the preset in outputs). Kills config.filter_preset 51."""
    imm_cfg, phys = filter_preset("imm"), filter_preset("physical")
    assert imm_cfg.preset == "imm" and imm_cfg.model == "imm"
    assert dataclasses.replace(imm_cfg, preset="physical", model=phys.model) == phys


def test_two_agreeing_outliers_at_the_same_instant_reinitialise_at_the_second_with_no_velocity():
    """Item 6: two agreeing outliers re-initialise the moving mode; the two-point velocity
    needs time between them. With the same time stamp (a duplicated frame: no time update, the
    held outlier is 0 s old) the mode re-initialises at the second detection, v = 0 with the
    prior variance, rather than fusing the two. Kills ball._outlier 23."""
    st = _still(d=1500.0, h=0.0)
    t = 30 * FRAME
    st, e = ball_step(st, btick(30, math.hypot(1500.0, 350.0), math.atan2(350.0, 1500.0), t_ns=t), PHYS)
    assert st.moving.outliers == 1 and not e.seen
    d2, h2 = math.hypot(1500.0, 420.0), math.atan2(420.0, 1500.0)       # 70 mm on: agrees (within gate_chi2)
    st, e = ball_step(st, btick(31, d2, h2, t_ns=t), PHYS)
    z2, R2 = ref_obs(d2, h2, 0.0, PHYS)
    _reinitialised_at_rest(st, e, z2, R2, PHYS, 1e-9)


def test_a_two_point_reinitialisation_that_is_not_positive_definite_falls_back_to_the_detection():
    """Noise-free detections (sigmas 0, r_floor 1e-12 mm^2): the held outlier's own noise,
    1e-12 mm^2, is below the rounding of the agreement allowance it carries ((3000 mm/s x dt)^2
    per frame, ~1e4 mm^2, whose ulp is 1.8e-12), so taking the allowance back out leaves
    rounding, not its R; the two-point posterior (eigenvalues ~1e-12 mm^2, computed from
    ~4e3 mm^2 terms) is not positive definite as computed. The mode then re-initialises at the
    detection as without reinit_velocity: v = 0, variance init_vel_var_mm2_s2, stationary
    (the two-point velocity would be ~3000 mm/s). Kills ball._init_two_point 48 and 55-61."""
    cfg = dataclasses.replace(PHYS, sigma_d_frac=0.0, sigma_d_mm=0.0, sigma_h_rad=0.0, r_floor_mm2=1e-12)
    st = _still(d=1500.0, h=0.0, cfg=cfg)
    st, e = ball_step(st, btick(30, math.hypot(1500.0, 350.0), math.atan2(350.0, 1500.0)), cfg)
    st, e = ball_step(st, btick(31), cfg)
    assert st.moving.outliers == 1 and not e.seen
    g = (cfg.outlier_agree_speed_mm_s * FRAME * 1e-9) ** 2
    Rc = (st.moving.cand_P + g * np.eye(2)) - (st.moving.cand_grow_mm2 + g) * np.eye(2)   # at the next frame
    assert abs(Rc[0, 0] - 1e-12) > 0.5e-12                              # rounding, not the outlier's R
    d2, h2 = math.hypot(1500.0, 550.0), math.atan2(550.0, 1500.0)        # 200 mm on in two frames
    z2, R2 = ref_obs(d2, h2, 0.0, cfg)
    st, e = ball_step(st, btick(32, d2, h2), cfg)
    _reinitialised_at_rest(st, e, z2, R2, cfg, 1e-15)


def _reinitialised_at_rest(st, e, z, R, cfg, atol_P):
    """The moving mode re-initialised at the detection (z, R) with v = 0 and the prior
    velocity variance, and the estimate stationary."""
    assert e.seen and e.mode == "stationary"
    np.testing.assert_allclose(st.moving.x, [z[0], z[1], 0.0, 0.0], rtol=1e-12, atol=1e-9)
    P = np.zeros((4, 4))
    P[:2, :2] = R
    P[2, 2] = P[3, 3] = cfg.init_vel_var_mm2_s2
    np.testing.assert_allclose(st.moving.P, P, rtol=1e-9, atol=atol_P)
