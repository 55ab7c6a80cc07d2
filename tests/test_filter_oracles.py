"""filters.ball against oracles computed outside the code under test (report §3.1-3.2.4).

Each expected value is built here from the report's formulas and docs/filters.md: closed-form
Kalman filters in numpy, filterpy's ``KalmanFilter`` for the linear cases and filterpy's
``UnscentedKalmanFilter`` (with our own per-point motion model) for the decelerating one. The
filter is driven only through ``ball_step`` with real ``Tick`` records; its posterior is read
from ``BallState.moving`` / ``BallState.stationary``.
"""

from __future__ import annotations

import dataclasses
import math

import filterpy.kalman as fpk  # a test dependency: its absence is a failure, not a skip
import numpy as np
import pytest
from filterpy.common import Q_continuous_white_noise

from filters.ball import ball_step
from filters.config import filter_preset
from replay.core import records as r
from replay.core.tick import Tick

PHYS = filter_preset("physical")
# the moving mode is linear (constant velocity) without deceleration and friction
LIN = dataclasses.replace(PHYS, decel_mm_s2=0.0, friction_per_s=1.0)
FRAME = 33_333_333
DT = FRAME * 1e-9
WALK = r.MotionState(stance="walk")


def mk(i, d=None, h=None, *, t_ns=None, odo=None, head=None, pose=None, motion=WALK):
    v = r.VisionBall(frame=i, seen=d is not None, distance_mm=d, heading_rad=h)
    return Tick(robot=1, frame=i, time_ns=i * FRAME if t_ns is None else t_ns, vision=v,
                odometry=None if odo is None else r.Odometry(forward_mm=odo[0], left_mm=odo[1], turn_rad=odo[2]),
                head=None if head is None else r.HeadAngles(yaw_rad=head[0], pitch_rad=head[1]),
                pose=pose, motion=motion)


def run(ticks, cfg):
    s, out = None, []
    for t in ticks:
        s, e = ball_step(s, t, cfg)
        out.append((s, e))
    return out


def close(actual, expected, rtol=1e-9):
    """Relative agreement scaled by the matrix's magnitude (off-diagonals may be ~0)."""
    expected = np.asarray(expected, float)
    np.testing.assert_allclose(actual, expected, rtol=rtol, atol=rtol * float(np.max(np.abs(expected))))


# ---------------------------------------------------------------- independent models


def polar_cov(d, h, sd, sh):
    """J diag(sd^2, sh^2) J^T, J = d(d cos h, d sin h)/d(d, h) (§3.2.1)."""
    J = np.array([[math.cos(h), -d * math.sin(h)],
                  [math.sin(h), d * math.cos(h)]])
    return J @ np.diag([sd * sd, sh * sh]) @ J.T


def obs_R(d, h, cfg, head_speed=0.0):
    """docs/filters.md item 5: sigma_d = frac d + mm, sigma_h = rad (+ blur x head speed), + r_floor I."""
    sd = cfg.sigma_d_frac * d + cfg.sigma_d_mm
    sh = cfg.sigma_h_rad + (cfg.head_blur_s * head_speed if cfg.head_compensation else 0.0)
    return polar_cov(d, h, sd, sh) + cfg.r_floor_mm2 * np.eye(2)


def report_rotation(turn):
    """§3.2.3's matrix: the state (a row vector) is multiplied on the right by it."""
    c, s = math.cos(turn), math.sin(turn)
    return np.array([[c, -s], [s, c]])


def odo_mean(x, fwd, left, turn):
    """§3.2.3: s.x -= forward, s.y -= left, s = s x M (the velocity is only rotated)."""
    M = report_rotation(turn)
    p = np.array([x[0] - fwd, x[1] - left]) @ M
    return p if len(x) == 2 else np.concatenate((p, np.asarray(x[2:], float) @ M))


def odo_T(n, turn):
    """Column form of s -> s M: s' = M^T s, block-diagonal over position and velocity."""
    Mt = report_rotation(turn).T
    T = np.zeros((n, n))
    for k in range(0, n, 2):
        T[k:k + 2, k:k + 2] = Mt
    return T


def odo_noise(xn, fwd, left, turn, cfg):
    """Translation sigma frac*|(fwd, left)| on the position (isotropic); turn sigma frac*|turn|
    through d(R(-t) p)/dt = (p'_y, -p'_x), the same for v (docstring of odometry_transform)."""
    n = len(xn)
    sig_t = cfg.odo_trans_frac * math.hypot(fwd, left)
    sig_th = cfg.odo_turn_frac * abs(turn)
    J = np.array([xn[1], -xn[0]] + ([xn[3], -xn[2]] if n == 4 else [])) * sig_th
    Q = np.outer(J, J)
    Q[:2, :2] += sig_t * sig_t * np.eye(2)
    return Q


def head_noise(px, py, dyaw, dpitch, cfg, n):
    """§3.2.4: distance sigma pitch_gain |dpitch| d, heading sigma yaw_gain |dyaw| at the ball."""
    d, h = math.hypot(px, py), math.atan2(py, px)
    Q = np.zeros((n, n))
    Q[:2, :2] = polar_cov(d, h, d * cfg.head_pitch_gain * abs(dpitch), cfg.head_yaw_gain * abs(dyaw))
    return Q


def F_cv(dt):
    F = np.eye(4)
    F[0, 2] = F[1, 3] = dt
    return F


def Q_wna(q, dt):
    """White-noise acceleration density q, state (x, y, vx, vy): per axis q [[dt^3/3, dt^2/2], [dt^2/2, dt]]."""
    Q = np.zeros((4, 4))
    for i in (0, 1):
        Q[i, i] = q * dt ** 3 / 3.0
        Q[i, i + 2] = Q[i + 2, i] = q * dt * dt / 2.0
        Q[i + 2, i + 2] = q * dt
    return Q


def kf_update(x, P, z, R):
    """The textbook Kalman update with H = [I2 0]."""
    n = len(x)
    H = np.zeros((2, n))
    H[:, :2] = np.eye(2)
    S = H @ P @ H.T + R
    K = P @ H.T @ np.linalg.inv(S)
    return x + K @ (z - H @ x), (np.eye(n) - K @ H) @ P


def weight(x, P):
    """§3.2.2: w = velocity^T variance^-1 velocity over the (2, 2) block."""
    v = np.asarray(x[2:4], float)
    return float(v @ np.linalg.solve(np.asarray(P)[2:4, 2:4], v))


def fx_decel_point(s, dt, a):
    """docs/filters.md item 4, one state at a time: roll with linear deceleration a, stop, never reverse."""
    p, v = np.array(s[:2], float), np.array(s[2:], float)
    speed = math.hypot(v[0], v[1])
    if speed > 0.0:
        t = min(dt, speed / a)
        u = v / speed
        p = p + u * (speed * t - 0.5 * a * t * t)
        v = u * max(0.0, speed - a * dt)
    return np.concatenate((p, v))


def init_modes(z, R, cfg):
    """Both modes at the first detection: stationary (z, R); moving (z, 0, 0) with the velocity prior."""
    P = np.zeros((4, 4))
    P[:2, :2] = R
    P[2, 2] = P[3, 3] = cfg.init_vel_var_mm2_s2
    return (z.copy(), R.copy()), (np.array([z[0], z[1], 0.0, 0.0]), P)


def polar(d, h):
    return np.array([d * math.cos(h), d * math.sin(h)])


# ---------------------------------------------------------------- §3.2.3 odometry


@pytest.mark.parametrize("delta", [(150.0, -60.0, 0.3), (-40.0, 90.0, -0.45), (0.0, 0.0, 0.6), (120.0, 0.0, 0.0)])
def test_walk_and_turn_between_frames_moves_the_ball_and_adds_odometry_noise(delta):
    """A robot walking around an unseen ball: the ball moves by the report's transform and the
    uncertainty grows by exactly the odometry noise (else the next detection is over-trusted)."""
    cfg = LIN
    o0 = (500.0, -200.0, 0.7)                                   # cumulative odometry so far
    o1 = tuple(a + b for a, b in zip(o0, delta))
    (d0, h0), (d1, h1) = (2000.0, 0.4), (2030.0, 0.43)
    outs = run([mk(0, d0, h0, odo=o0), mk(1, d1, h1, odo=o0), mk(2, odo=o1)], cfg)
    prior, post = outs[1][0], outs[2][0]
    assert prior.gated == 0 and post.moving.outliers == 0 and not post.last_gated
    fwd, left, turn = delta

    # stationary: identity process, P' = T P T^T + q_stat dt I + Q_odo
    x0, P0 = np.asarray(prior.stationary.x), np.asarray(prior.stationary.P)
    xs = odo_mean(x0, fwd, left, turn)
    T = odo_T(2, turn)
    Ps = T @ P0 @ T.T + cfg.q_stat_mm2_s * DT * np.eye(2) + odo_noise(xs, fwd, left, turn, cfg)
    close(post.stationary.x, xs, 1e-12)
    close(post.stationary.P, Ps)

    # moving (constant velocity): x' = F x_odo, P' = F T P T^T F^T + Q_wna + Q_odo
    x0, P0 = np.asarray(prior.moving.x), np.asarray(prior.moving.P)
    assert abs(x0[2]) + abs(x0[3]) > 100.0                      # the turn term acts on v too
    xo = odo_mean(x0, fwd, left, turn)
    T, F = odo_T(4, turn), F_cv(DT)
    Pm = F @ (T @ P0 @ T.T) @ F.T + Q_wna(cfg.q_acc_mm2_s3, DT) + odo_noise(xo, fwd, left, turn, cfg)
    close(post.moving.x, F @ xo, 1e-12)
    close(post.moving.P, Pm)


def test_odometry_compensation_off_leaves_the_ball_in_place():
    cfg = dataclasses.replace(LIN, odometry_compensation=False)
    outs = run([mk(0, 2000.0, 0.4, odo=(0.0, 0.0, 0.0)), mk(1, odo=(150.0, -60.0, 0.3))], cfg)
    (s0, _), (s1, _) = outs
    close(s1.stationary.x, s0.stationary.x, 1e-12)
    close(s1.stationary.P, np.asarray(s0.stationary.P) + cfg.q_stat_mm2_s * DT * np.eye(2))


# ---------------------------------------------------------------- §3.2.4 head pitch and yaw


@pytest.mark.parametrize("dhead", [(0.3, -0.15), (-0.5, 0.0), (0.0, 0.2)])
def test_head_motion_inflates_by_the_polar_covariance_at_the_ball(dhead):
    """A head scan between frames: the position uncertainty grows by the head's polar
    covariance at the ball (so the next detection moves the position, not the velocity)."""
    (d0, h0), (d1, h1) = (1800.0, -0.6), (1790.0, -0.62)
    hd0 = (0.2, 0.1)
    hd1 = (hd0[0] + dhead[0], hd0[1] + dhead[1])
    for comp in (True, False):
        cfg = dataclasses.replace(LIN, head_compensation=comp)
        outs = run([mk(0, d0, h0, head=hd0), mk(1, d1, h1, head=hd0), mk(2, head=hd1)], cfg)
        prior, post = outs[1][0], outs[2][0]
        # stationary: P' = P + q dt I (+ head term)
        x0, P0 = np.asarray(prior.stationary.x), np.asarray(prior.stationary.P)
        Qh = head_noise(x0[0], x0[1], *dhead, cfg, 2) if comp else np.zeros((2, 2))
        close(post.stationary.x, x0, 1e-12)
        close(post.stationary.P, P0 + cfg.q_stat_mm2_s * DT * np.eye(2) + Qh)
        # moving: the head term enters Q's position block at the prior position
        x0, P0 = np.asarray(prior.moving.x), np.asarray(prior.moving.P)
        Qh = head_noise(x0[0], x0[1], *dhead, cfg, 4) if comp else np.zeros((4, 4))
        F = F_cv(DT)
        close(post.moving.x, F @ x0, 1e-12)
        close(post.moving.P, F @ P0 @ F.T + Q_wna(cfg.q_acc_mm2_s3, DT) + Qh)
        if comp:                                                # the inflation is not negligible
            assert np.trace(Qh) > 0.05 * np.trace(P0[:2, :2])


def test_head_inflation_is_taken_at_the_position_after_odometry():
    """Walking, turning and scanning in the same frame: odometry first, then the head term at the
    ball's new robot-frame position."""
    cfg = LIN
    o0, delta = (0.0, 0.0, 0.0), (200.0, 100.0, 0.8)
    hd0, dhead = (0.0, 0.0), (0.4, -0.2)
    outs = run([mk(0, 1500.0, 1.2, odo=o0, head=hd0), mk(1, odo=delta, head=dhead)], cfg)
    s0, s1 = outs[0][0], outs[1][0]
    x0, P0 = np.asarray(s0.stationary.x), np.asarray(s0.stationary.P)
    xs = odo_mean(x0, *delta)
    T = odo_T(2, delta[2])
    expect = (T @ P0 @ T.T + cfg.q_stat_mm2_s * DT * np.eye(2) + odo_noise(xs, *delta, cfg)
              + head_noise(xs[0], xs[1], *dhead, cfg, 2))
    close(s1.stationary.x, xs, 1e-12)
    close(s1.stationary.P, expect)


# ---------------------------------------------------------------- §3.2.1 observation R


@pytest.mark.parametrize("d,h", [(2000.0, 0.7), (3500.0, -1.3), (800.0, 2.6), (1200.0, math.pi / 2 - 0.05)])
@pytest.mark.parametrize("head_moves", [False, True])
@pytest.mark.parametrize("comp", [True, False])
def test_first_detection_carries_the_propagated_polar_R(d, h, head_moves, comp):
    """Both modes start at the detection with R = J diag(sd^2, sh^2) J^T + r_floor I: the
    ellipse is long along the line of sight (distance) and narrow across it (heading)."""
    cfg = dataclasses.replace(LIN, head_compensation=comp, r_floor_mm2=250.0)
    hd0, hd1 = (0.1, 0.3), ((0.1 + 0.12, 0.3 - 0.05) if head_moves else (0.1, 0.3))
    speed = math.hypot(hd1[0] - hd0[0], hd1[1] - hd0[1]) / DT
    outs = run([mk(0, head=hd0), mk(1, d, h, head=hd1)], cfg)
    s, e = outs[1]
    R = obs_R(d, h, cfg, speed)
    close(s.stationary.x, polar(d, h), 1e-12)
    close(s.stationary.P, R, 1e-12)
    close(s.moving.P[:2, :2], R, 1e-12)
    assert s.moving.P[2, 2] == s.moving.P[3, 3] == cfg.init_vel_var_mm2_s2
    assert np.all(np.asarray(s.moving.P)[:2, 2:] == 0.0)
    assert e.seen and e.mode == "stationary"
    close(np.asarray(e.cov), R, 1e-12)
    # the ellipse's long axis lies along the line of sight, with the distance variance on it
    u = np.array([math.cos(h), math.sin(h)])
    sd = cfg.sigma_d_frac * d + cfg.sigma_d_mm
    assert float(u @ R @ u) == pytest.approx(sd * sd + cfg.r_floor_mm2, rel=1e-12)


def test_default_r_floor_is_on_the_diagonal():
    """The physical preset's floor (1 mm^2) too: a ball straight ahead has R = diag(sd^2 + 1, (d sh)^2 + 1)."""
    cfg = PHYS
    d = 2500.0
    s, _ = run([mk(0, d, 0.0)], cfg)[0]
    sd, sh = cfg.sigma_d_frac * d + cfg.sigma_d_mm, cfg.sigma_h_rad
    np.testing.assert_allclose(s.stationary.P, np.diag([sd * sd + 1.0, (d * sh) ** 2 + 1.0]), rtol=1e-13, atol=0)


# ---------------------------------------------------------------- §3.1 the modes as Kalman filters


def _noisy_detections(rng, truth_xy, cfg):
    d, h = math.hypot(*truth_xy), math.atan2(truth_xy[1], truth_xy[0])
    return d + rng.normal(0.0, cfg.sigma_d_frac * d + cfg.sigma_d_mm), h + rng.normal(0.0, cfg.sigma_h_rad)


def test_stationary_mode_update_is_the_linear_kalman_filter():
    """A still ball seen every frame: the stationary mode is the KF with F = H = I2, Q = q_stat dt I,
    R the propagated polar covariance; numpy closed form and filterpy agree with it to 1e-9."""
    cfg = PHYS
    rng = np.random.default_rng(11)
    dets = [_noisy_detections(rng, (1900.0, 1100.0), cfg) for _ in range(12)]
    outs = run([mk(i, *z) for i, z in enumerate(dets)], cfg)

    z0, R0 = polar(*dets[0]), obs_R(*dets[0], cfg)
    x, P = z0.copy(), R0.copy()
    kf = fpk.KalmanFilter(dim_x=2, dim_z=2)
    kf.x, kf.P = z0.copy(), R0.copy()
    kf.F, kf.H, kf.Q = np.eye(2), np.eye(2), cfg.q_stat_mm2_s * DT * np.eye(2)
    close(outs[0][0].stationary.P, P)
    for i in range(1, len(dets)):
        z, R = polar(*dets[i]), obs_R(*dets[i], cfg)
        P = P + cfg.q_stat_mm2_s * DT * np.eye(2)
        S = P + R
        K = P @ np.linalg.inv(S)
        x, P = x + K @ (z - x), (np.eye(2) - K) @ P
        kf.predict()
        kf.update(z, R=R)
        close(kf.x, x)
        close(kf.P, P)
        s = outs[i][0]
        assert s.stationary.outliers == 0 and not s.last_gated
        close(s.stationary.x, x)
        close(s.stationary.P, P)
    # the fused estimate is tighter than one detection along both axes
    assert np.all(np.diag(P) < np.diag(obs_R(*dets[-1], cfg)))


def test_moving_mode_without_deceleration_is_the_constant_velocity_kalman_filter():
    """A ball rolling at constant velocity, a missed frame and an uneven frame interval: with
    decel 0 and friction 1 the moving mode predicts F P F^T + Q_wna(q_acc) and updates as the KF
    with H = [I2 0]; filterpy's KalmanFilter (Q_continuous_white_noise) agrees; w follows §3.2.2."""
    cfg = LIN
    rng = np.random.default_rng(5)
    p0, v = np.array([1500.0, 400.0]), np.array([350.0, -180.0])
    times = [0, FRAME, 2 * FRAME, 3 * FRAME, 5 * FRAME, 6 * FRAME, 6 * FRAME + 100_000_000, 7 * FRAME + 100_000_000,
             8 * FRAME + 100_000_000, 9 * FRAME + 100_000_000, 10 * FRAME + 100_000_000]
    missed = {4, 7}
    ticks, dets = [], []
    for i, t in enumerate(times):
        dz = None if i in missed else _noisy_detections(rng, p0 + v * t * 1e-9, cfg)
        dets.append(dz)
        ticks.append(mk(i, *(dz or (None, None)), t_ns=t))
    outs = run(ticks, cfg)

    _, (x, P) = init_modes(polar(*dets[0]), obs_R(*dets[0], cfg), cfg)
    kf = fpk.KalmanFilter(dim_x=4, dim_z=2)
    kf.x, kf.P = x.copy(), P.copy()
    kf.H = np.hstack((np.eye(2), np.zeros((2, 2))))
    for i in range(1, len(times)):
        dt = (times[i] - times[i - 1]) * 1e-9
        F, Q = F_cv(dt), Q_wna(cfg.q_acc_mm2_s3, dt)
        np.testing.assert_allclose(Q, Q_continuous_white_noise(dim=2, dt=dt, spectral_density=cfg.q_acc_mm2_s3,
                                                                block_size=2, order_by_dim=False), rtol=1e-12)
        x, P = F @ x, F @ P @ F.T + Q
        kf.predict(F=F, Q=Q)
        if dets[i] is not None:
            z, R = polar(*dets[i]), obs_R(*dets[i], cfg)
            x, P = kf_update(x, P, z, R)
            kf.update(z, R=R)
        close(kf.x, x)
        close(kf.P, P)
        s, e = outs[i]
        assert s.gated == 0 and s.moving.outliers == 0 and s.moving_alt is None
        close(s.moving.x, x)
        close(s.moving.P, P)
        assert e.weight == pytest.approx(weight(x, P), rel=1e-9)
        assert e.seen == (dets[i] is not None)
    # a well-observed roll: the estimated velocity is near the truth and w far above the threshold
    assert np.hypot(*(x[2:] - v)) < 150.0 and weight(x, P) > cfg.mode_threshold
    assert outs[-1][1].mode == "moving"


# ---------------------------------------------------------------- the decelerating UKF vs filterpy


def test_physical_moving_mode_matches_filterpy_ukf_through_odometry_and_head():
    """The physical preset's decelerating moving mode on a walking, head-scanning robot equals
    filterpy's UKF (van der Merwe points, our own per-point rolling model), with odometry
    applied by the report's transform and its noise and the head term added to Q."""
    cfg = PHYS
    rng = np.random.default_rng(21)
    n = 14
    ball = np.array([1800.0, -300.0])            # field frame, rolling and slowing down
    bv = np.array([-600.0, 450.0])
    rx = ry = rth = 0.0
    odo = [0.0, 0.0, 0.0]
    ticks, dets, odos, heads = [], [], [], []
    for i in range(n):
        hd = (0.25 * math.sin(1.3 * i), -0.1 + 0.05 * math.cos(0.9 * i))
        rel = ball - (rx, ry)
        bx = math.cos(rth) * rel[0] + math.sin(rth) * rel[1]
        by = -math.sin(rth) * rel[0] + math.cos(rth) * rel[1]
        dz = None if i in (5, 9) else _noisy_detections(rng, (bx, by), cfg)
        ticks.append(mk(i, *(dz or (None, None)), odo=tuple(odo), head=hd,
                        pose=r.RobotPose(x_mm=rx, y_mm=ry, theta_rad=rth, cov=[[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1e-4]])))
        dets.append(dz)
        odos.append(tuple(odo))
        heads.append(hd)
        # the truth rolls on with linear deceleration; the robot walks forward-left and turns
        ball, bv = ball + bv * DT, bv * max(0.0, 1.0 - cfg.decel_mm_s2 * DT / np.hypot(*bv))
        step_f, step_l, step_t = 180.0 * DT, 60.0 * DT, 0.5 * DT
        rx += step_f * math.cos(rth) - step_l * math.sin(rth)
        ry += step_f * math.sin(rth) + step_l * math.cos(rth)
        rth += step_t
        odo = [odo[0] + step_f, odo[1] + step_l, odo[2] + step_t]
    outs = run(ticks, cfg)

    pts = fpk.MerweScaledSigmaPoints(4, alpha=cfg.ukf_alpha, beta=cfg.ukf_beta, kappa=cfg.ukf_kappa)
    ukf = fpk.UnscentedKalmanFilter(dim_x=4, dim_z=2, dt=DT, points=pts, hx=lambda s: np.asarray(s)[:2],
                                    fx=lambda s, dt: fx_decel_point(s, dt, cfg.decel_mm_s2))
    _, (ukf.x, ukf.P) = init_modes(polar(*dets[0]), obs_R(*dets[0], cfg), cfg)
    for i in range(1, n):
        fwd, left, turn = (a - b for a, b in zip(odos[i], odos[i - 1]))
        dyaw, dpitch = heads[i][0] - heads[i - 1][0], heads[i][1] - heads[i - 1][1]
        x = odo_mean(ukf.x, fwd, left, turn)
        T = odo_T(4, turn)
        ukf.x, ukf.P = x, T @ ukf.P @ T.T
        ukf.Q = Q_wna(cfg.q_acc_mm2_s3, DT) + odo_noise(x, fwd, left, turn, cfg) + head_noise(x[0], x[1], dyaw, dpitch, cfg, 4)
        ukf.predict()
        if dets[i] is not None:
            ukf.update(polar(*dets[i]), R=obs_R(*dets[i], cfg, math.hypot(dyaw, dpitch) / DT))
        s, e = outs[i]
        assert s.gated == 0 and s.moving.outliers == 0
        close(s.moving.x, ukf.x)
        close(s.moving.P, ukf.P)
        assert e.weight == pytest.approx(weight(ukf.x, ukf.P), rel=1e-9)
    # and the estimate follows the true ball (robot frame)
    assert math.hypot(outs[-1][0].moving.x[0] - bx, outs[-1][0].moving.x[1] - by) < 250.0


# ---------------------------------------------------------------- §3.2.2 w


def test_reported_weight_is_the_velocity_mahalanobis_norm_of_the_moving_mode():
    """w on the physical preset over a kicked ball, at every frame, from the moving mode's state:
    w = v^T Sigma_v^-1 v with the correlated 2x2 velocity block (heading != 0 correlates x and y)."""
    cfg = PHYS
    rng = np.random.default_rng(3)
    ticks = []
    pos, vel = np.array([2000.0, 900.0]), np.zeros(2)
    for i in range(40):
        if i == 15:
            vel = np.array([-900.0, -700.0])                  # kicked towards the robot's right
        ticks.append(mk(i, *_noisy_detections(rng, pos, cfg)))
        speed = np.hypot(*vel)
        if speed > 0:
            pos = pos + vel * DT
            vel = vel * max(0.0, 1.0 - cfg.decel_mm_s2 * DT / speed)
    outs = run(ticks, cfg)
    corr = 0
    for s, e in outs:
        x, P = np.asarray(s.moving.x), np.asarray(s.moving.P)
        corr += abs(P[2, 3]) > 0.05 * math.sqrt(P[2, 2] * P[3, 3])
        assert e.weight == pytest.approx(weight(x, P), rel=1e-9, abs=1e-12)
    assert corr > 20                                           # the off-diagonal term matters
    assert max(e.weight for _, e in outs) > cfg.mode_threshold
    assert any(e.mode == "moving" for _, e in outs[15:])
