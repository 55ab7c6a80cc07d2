"""filters/imm.py tick by tick against an IMM written out here from docs/filters.md ("The
IMM"), for what tests/test_imm.py left unchecked (found by mutmut, docs/testing.md): the
Markov chain with its three rates, mixing, each model's prediction through odometry, head
motion and an unstable stance, the likelihood update, and the output record.

The reference below is independent of the code under test: the chain is the closed form of
the two-state continuous-time chain, the moving model's time update is filterpy's
``UnscentedKalmanFilter`` with a per-point rolling model written here (docs/filters.md item
4), odometry is the report's transform (§3.2.3), and the update the textbook Kalman update.
"""

from __future__ import annotations

import dataclasses
import math

import msgspec
import numpy as np
import pytest
from ball_kit import no_ball_yet
from filterpy.kalman import MerweScaledSigmaPoints
from filterpy.kalman import UnscentedKalmanFilter as FilterpyUKF

from filters import imm
from filters.ball import ball_step
from filters.config import filter_preset
from replay.core import records as r
from replay.core.tick import Tick

IMM = filter_preset("imm")
FRAME = 33_333_333
DT = FRAME * 1e-9


def tick(i, d=None, h=None, *, t_ns=None, odo=None, head=None, stance=None, pose=None, game=None):
    v = r.VisionBall(frame=i, seen=d is not None, distance_mm=d, heading_rad=h)
    return Tick(robot=1, frame=i, time_ns=i * FRAME if t_ns is None else t_ns, vision=v,
                odometry=None if odo is None else r.Odometry(forward_mm=odo[0], left_mm=odo[1], turn_rad=odo[2]),
                head=None if head is None else r.HeadAngles(yaw_rad=head[0], pitch_rad=head[1]),
                motion=None if stance is None else r.MotionState(stance=stance), pose=pose,
                game=None if game is None else r.GameState(state=game))


# ---------------------------------------------------------------- the reference, from docs/filters.md


def chain(dt, a, b):
    """Pi(dt) = E + exp(-(a + b) dt) (I - E), E's rows the equilibrium (b, a) / (a + b)
    (a: the stop rate, b: the kick rate; row i = from model i, column j = to model j)."""
    E = np.array([[b, a], [b, a]]) / (a + b)
    return E + math.exp(-(a + b) * dt) * (np.eye(2) - E)


def polar_cov(d, h, sd, sh):
    J = np.array([[math.cos(h), -d * math.sin(h)], [math.sin(h), d * math.cos(h)]])
    return J @ np.diag([sd * sd, sh * sh]) @ J.T


def obs(d, h, cfg, head_speed=0.0, unstable=False):
    """docs/filters.md items 5 and 7: z, and R = J diag(sd^2, sh^2) J^T + r_floor I."""
    sd = (cfg.sigma_d_frac + (cfg.unstable_sd_frac if unstable else 0.0)) * d + cfg.sigma_d_mm
    sh = cfg.sigma_h_rad + cfg.head_blur_s * head_speed
    return np.array([d * math.cos(h), d * math.sin(h)]), polar_cov(d, h, sd, sh) + cfg.r_floor_mm2 * np.eye(2)


def odometry(x, P, f, l, t, cfg):
    """§3.2.3: p' = R(-t)(p - (f, l)), v' = R(-t) v, P' = T P T^T; noise: translation sigma
    frac |(f, l)| on the position, turn sigma frac |t| through (p'_y, -p'_x, v'_y, -v'_x)."""
    rot = np.array([[math.cos(t), math.sin(t)], [-math.sin(t), math.cos(t)]])
    T = np.kron(np.eye(2), rot)
    xn = T @ (np.asarray(x, float) - [f, l, 0.0, 0.0])
    J = np.array([xn[1], -xn[0], xn[3], -xn[2]]) * cfg.odo_turn_frac * abs(t)
    Q = np.outer(J, J)
    Q[:2, :2] += (cfg.odo_trans_frac * math.hypot(f, l)) ** 2 * np.eye(2)
    return xn, T @ P @ T.T, Q


def head_q(px, py, dyaw, dpitch, cfg):
    """§3.2.4: distance sigma pitch_gain |dpitch| d, heading sigma yaw_gain |dyaw|, at the ball."""
    d, h = math.hypot(px, py), math.atan2(py, px)
    Q = np.zeros((4, 4))
    Q[:2, :2] = polar_cov(d, h, cfg.head_pitch_gain * abs(dpitch) * d, cfg.head_yaw_gain * abs(dyaw))
    return Q


def q_wna(q, dt):
    return np.kron(q * np.array([[dt ** 3 / 3, dt ** 2 / 2], [dt ** 2 / 2, dt]]), np.eye(2))   # (x, y, vx, vy)


def ukf_predict(x, P, Q, dt, cfg):
    """The moving model's time update: filterpy's UKF with the rolling model of item 4 (stop,
    never reverse) and friction, one point at a time."""
    def fx(s, dt):
        p, v = np.array(s[:2], float), np.array(s[2:], float)
        speed = math.hypot(v[0], v[1])
        if cfg.decel_mm_s2 > 0.0 and speed > 0.0:
            t = min(dt, speed / cfg.decel_mm_s2)
            p = p + v / speed * (speed * t - 0.5 * cfg.decel_mm_s2 * t * t)
            v = v / speed * max(0.0, speed - cfg.decel_mm_s2 * dt)
        elif cfg.decel_mm_s2 == 0.0:
            p = p + v * dt
        return np.concatenate((p, v * cfg.friction_per_s ** dt))
    f = FilterpyUKF(4, 2, dt, lambda s: np.asarray(s)[:2], fx,
                    MerweScaledSigmaPoints(4, cfg.ukf_alpha, cfg.ukf_beta, cfg.ukf_kappa))
    f.x, f.P, f.Q = np.array(x, float), np.array(P, float), Q
    f.predict()
    return f.x.copy(), f.P.copy()


def gauss(y, S):
    return math.exp(-0.5 * float(y @ np.linalg.solve(S, y))) / (2.0 * math.pi * math.sqrt(np.linalg.det(S)))


@dataclasses.dataclass
class Ref:
    """The IMM's state as docs/filters.md describes it: two 4-D models and mu = (P(moving), P(stationary))."""

    x: list
    P: list
    mu: np.ndarray
    time_ns: int
    odo: tuple | None
    head: tuple | None
    seen_speed: float
    unseen_s: float

    def step(self, t: Tick, cfg):
        dt = min(max((t.time_ns - self.time_ns) * 1e-9, 0.0), cfg.max_dt_s)
        o = (t.odometry.forward_mm, t.odometry.left_mm, t.odometry.turn_rad) if t.odometry else self.odo
        hd = (t.head.yaw_rad, t.head.pitch_rad) if t.head else self.head
        dodo = tuple(a - b for a, b in zip(o, self.odo)) if o and self.odo else None
        dodo = dodo if dodo and any(dodo) else None
        dhead = (hd[0] - self.head[0], hd[1] - self.head[1]) if hd and self.head else None
        head_speed = math.hypot(*dhead) / dt if dhead and dt > 0 else 0.0
        dhead = dhead if dhead and any(dhead) else None
        stance = t.motion.stance if t.motion else None
        unstable = stance in cfg.unstable_stances.split(",")
        extra = cfg.unstable_var_mm2_s * dt if unstable else 0.0
        if dt > 0 or dodo or dhead:
            # 1. the chain: rolled out (speed when seen less decel x time unseen under stopped_mm_s)
            #    stops fast; the robot's own kick of a ball within reach kicks fast
            rolling = max(0.0, self.seen_speed - cfg.decel_mm_s2 * (self.unseen_s + dt))
            a = cfg.imm_stopped_rate_per_s if rolling < cfg.stopped_mm_s else cfg.imm_stop_rate_per_s
            #    (its stationary model within reach; these ticks carry no teammates, whose feet
            #    have their own rate: tests/test_imm_near.py)
            near = math.hypot(*self.x[1][:2]) < cfg.imm_own_kick_reach_mm
            b = cfg.imm_own_kick_rate_per_s if stance == "kick" and near else cfg.imm_kick_rate_per_s
            Pi = chain(dt, a, b)
            # 2. mixing
            c = Pi.T @ self.mu
            x0, P0 = [], []
            for j in range(2):
                w = Pi[:, j] * self.mu / c[j]
                m = w[0] * self.x[0] + w[1] * self.x[1]
                x0.append(m)
                P0.append(sum(w[i] * (self.P[i] + np.outer(self.x[i] - m, self.x[i] - m)) for i in range(2)))
            # 3. prediction, odometry first, head noise at the ball after it
            xs, Ps = [], []
            for j in range(2):
                x, P, Q = x0[j], P0[j], np.zeros((4, 4))
                if dodo:
                    x, P, Q = odometry(x, P, *dodo, cfg)
                if dhead:
                    Q = Q + head_q(x[0], x[1], *dhead, cfg)
                Q[0, 0] += extra
                Q[1, 1] += extra
                if j == 0:
                    x, P = ukf_predict(x, P, Q + q_wna(cfg.q_acc_mm2_s3, dt), dt, cfg)
                else:           # position holds (random walk), velocity 0 with the kick covariance
                    Pn = np.zeros((4, 4))
                    Pn[:2, :2] = P[:2, :2] + Q[:2, :2] + cfg.q_stat_mm2_s * dt * np.eye(2)
                    Pn[2, 2] = Pn[3, 3] = cfg.imm_kick_sd_mm_s ** 2
                    x, P = np.array([x[0], x[1], 0.0, 0.0]), Pn
                xs.append(x)
                Ps.append(P)
            self.x, self.P, self.mu = xs, Ps, c
        self.time_ns, self.odo, self.head = t.time_ns, o, hd
        used = False
        if t.vision.seen:
            z, R = obs(t.vision.distance_mm, t.vision.heading_rad, cfg, head_speed, unstable)
            S = [self.P[j][:2, :2] + R for j in range(2)]
            y = [z - self.x[j][:2] for j in range(2)]
            m2 = [float(y[j] @ np.linalg.solve(S[j], y[j])) for j in range(2)]
            lik = [gauss(y[j], S[j]) for j in range(2)]
            # 4. inside the gate: within gate_chi2 of a model, and the ball's density (the
            #    mixture) above the false positives' flat one (per m^2 -> per mm^2)
            if min(m2) <= cfg.gate_chi2 and self.mu @ lik >= cfg.imm_clutter_per_m2 * 1e-6:
                for j in range(2):
                    K = self.P[j][:, :2] @ np.linalg.inv(S[j])
                    self.x[j] = self.x[j] + K @ y[j]
                    self.P[j] = self.P[j] - K @ S[j] @ K.T
                post = self.mu * lik
                self.mu = post / post.sum()
                used = True
        if used:
            self.unseen_s, self.seen_speed = 0.0, math.hypot(*self.x[0][2:])
        else:
            self.unseen_s += dt
        return used


def ref_from(s: imm.ImmState) -> Ref:
    return Ref([np.array(a) for a in s.x], [np.array(a) for a in s.P], np.array(s.mu), s.time_ns,
               None if s.odometry is None else (s.odometry.forward_mm, s.odometry.left_mm, s.odometry.turn_rad),
               None if s.head is None else (s.head.yaw_rad, s.head.pitch_rad), s.seen_speed_mm_s, s.unseen_s)


def expected_estimate(ref: Ref, t: Tick, used: bool, cfg) -> dict:
    """docs/filters.md IMM item 5: mode = the more probable model, mode_probability = mu_moving;
    the position is sum_j mu_j x_j with the mixture covariance; the velocity the reported mode's."""
    a, b = ref.mu
    xm, xs = ref.x[0][:2], ref.x[1][:2]
    mix = a * xm + b * xs
    C = a * (ref.P[0][:2, :2] + np.outer(xm - mix, xm - mix)) + b * (ref.P[1][:2, :2] + np.outer(xs - mix, xs - mix))
    moving = a > 0.5
    v = ref.x[0][2:]
    px, py, th = (t.pose.x_mm, t.pose.y_mm, t.pose.theta_rad) if t.pose else (0.0, 0.0, 0.0)
    fx = px + math.cos(th) * mix[0] - math.sin(th) * mix[1]
    fy = py + math.sin(th) * mix[0] + math.cos(th) * mix[1]
    return dict(mode="moving" if moving else "stationary", mode_probability=a, x=mix, cov=C,
                v=v if moving else np.zeros(2), weight=float(v @ np.linalg.solve(ref.P[0][2:, 2:], v)),
                field=(fx, fy), seen=used, frame=t.frame)


def check(s: imm.ImmState, e: r.BallEstimate, ref: Ref, want: dict, rtol=1e-8):
    for j in range(2):
        np.testing.assert_allclose(s.x[j], ref.x[j], rtol=rtol, atol=1e-6)
        np.testing.assert_allclose(s.P[j], ref.P[j], rtol=rtol, atol=1e-6 * float(np.max(np.abs(ref.P[j]))))
    np.testing.assert_allclose(s.mu, ref.mu, rtol=1e-9, atol=1e-12)
    assert e.valid and e.mode == want["mode"] and e.seen is want["seen"] and e.frame == want["frame"]
    assert e.mode_probability == pytest.approx(want["mode_probability"], rel=1e-9, abs=1e-12)
    assert [e.x_mm, e.y_mm] == pytest.approx(want["x"].tolist(), rel=1e-9, abs=1e-6)
    np.testing.assert_allclose(e.cov, want["cov"], rtol=1e-8, atol=1e-6)
    assert [e.vx_mm_s, e.vy_mm_s] == pytest.approx(want["v"].tolist(), rel=1e-8, abs=1e-6)
    assert e.weight == pytest.approx(want["weight"], rel=1e-8, abs=1e-9)
    assert [e.field_x_mm, e.field_y_mm] == pytest.approx(list(want["field"]), rel=1e-9, abs=1e-6)
    assert e.moving.x == pytest.approx(ref.x[0].tolist(), rel=1e-8, abs=1e-6)
    assert e.stationary.x == pytest.approx(ref.x[1][:2].tolist(), rel=1e-8, abs=1e-6)
    np.testing.assert_allclose(e.stationary.cov, ref.P[1][:2, :2], rtol=1e-8, atol=1e-6)


def run_against_reference(ticks, cfg):
    s, e = ball_step(None, ticks[0], cfg)
    z, R = obs(ticks[0].vision.distance_mm, ticks[0].vision.heading_rad, cfg)
    # the first detection: both models at z with R; the moving one at rest with the velocity
    # prior, the stationary one with the kick covariance; P(moving) = 0.1 (a new ball is most
    # likely a still one)
    Pm = np.zeros((4, 4))
    Pm[:2, :2] = R
    Ps = Pm.copy()
    Pm[2, 2] = Pm[3, 3] = cfg.init_vel_var_mm2_s2
    Ps[2, 2] = Ps[3, 3] = cfg.imm_kick_sd_mm_s ** 2
    ref = Ref([np.array([z[0], z[1], 0.0, 0.0]), np.array([z[0], z[1], 0.0, 0.0])], [Pm, Ps], np.array([0.1, 0.9]),
              ticks[0].time_ns, None, None, 0.0, 0.0)
    ref.odo = (ticks[0].odometry.forward_mm, ticks[0].odometry.left_mm, ticks[0].odometry.turn_rad) \
        if ticks[0].odometry else None
    ref.head = (ticks[0].head.yaw_rad, ticks[0].head.pitch_rad) if ticks[0].head else None
    check(s, e, ref, expected_estimate(ref, ticks[0], True, cfg))
    assert e.frames_since_seen == 0
    seen = []
    fss = 0
    for t in ticks[1:]:
        s, e = ball_step(s, t, cfg)
        used = ref.step(t, cfg)
        fss = 0 if used else fss + 1
        check(s, e, ref, expected_estimate(ref, t, used, cfg))
        assert e.frames_since_seen == fss and s.unseen_s == pytest.approx(ref.unseen_s, abs=1e-12)
        assert s.seen_speed_mm_s == pytest.approx(ref.seen_speed, rel=1e-9, abs=1e-9)
        seen.append(used)
    return s, seen


def rolling_walk_ticks(n=40, gaps=(9, 10, 11, 25), fallen=(17,), pose=True):
    """A ball rolling away at ~1.4 m/s (decelerating at 400 mm/s^2) while the robot walks
    forward-left, turns and scans with its head; a few frames unseen, one seen while fallen."""
    rng = np.random.default_rng(5)
    ball, bv = np.array([900.0, 300.0]), np.array([1200.0, -700.0])
    rx = ry = rth = 0.0
    odo = [0.0, 0.0, 0.0]
    out = []
    for i in range(n):
        hd = (0.3 * math.sin(0.7 * i), -0.2 + 0.1 * math.cos(0.5 * i))
        rel = ball - (rx, ry)
        bx = math.cos(rth) * rel[0] + math.sin(rth) * rel[1]
        by = -math.sin(rth) * rel[0] + math.cos(rth) * rel[1]
        d = math.hypot(bx, by) * (1 + 0.02 * rng.standard_normal())
        h = math.atan2(by, bx) + 0.01 * rng.standard_normal()
        p = r.RobotPose(x_mm=rx - 2000.0, y_mm=ry + 500.0, theta_rad=rth + 0.4, cov=[[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1e-4]])
        out.append(tick(i, *((None, None) if i in gaps else (d, h)), odo=tuple(odo), head=hd,
                        stance="fallen" if i in fallen else "walk", pose=p if pose else None))
        speed = float(np.hypot(*bv))
        ball, bv = ball + bv * DT, bv * max(0.0, 1.0 - 400.0 * DT / speed)
        f, l, tr = 150.0 * DT, 50.0 * DT, 0.4 * DT
        rx += f * math.cos(rth) - l * math.sin(rth)
        ry += f * math.sin(rth) + l * math.cos(rth)
        rth += tr
        odo = [odo[0] + f, odo[1] + l, odo[2] + tr]
    return out


def test_a_rolling_ball_seen_by_a_walking_scanning_robot_is_the_documented_imm():
    s, seen = run_against_reference(rolling_walk_ticks(), IMM)
    assert seen.count(False) == 4                   # the four gaps, nothing gated out
    assert s.mode == "moving"


def test_with_friction_and_no_deceleration_too():
    """The seed's friction (0.9 per 30 Hz frame, per second) instead of the deceleration."""
    cfg = dataclasses.replace(IMM, decel_mm_s2=0.0, friction_per_s=0.9 ** 30)
    run_against_reference(rolling_walk_ticks(n=25, pose=False), cfg)


def test_a_still_ball_at_the_feet_of_a_kicking_robot_is_the_documented_imm():
    """A still ball 300 mm ahead (within imm_own_kick_reach_mm) while the robot's stance is
    "kick": the kick rate is imm_own_kick_rate_per_s, and the ball, seen still, has rolled out
    (the stopped rate). Then the same stance with the ball 560 or 600 mm away: the usual kick rate."""
    ticks = [tick(i, 300.0 + (3.0 if i % 2 else -3.0), 0.1, stance="kick" if 3 <= i < 8 else "stand") for i in range(12)]
    ticks += [tick(12, t_ns=12 * FRAME + 7 * 10 ** 9), tick(13, 300.0, 0.1, t_ns=13 * FRAME + 7 * 10 ** 9)]
    # out of reach: 560 mm at 1 rad, (302, 471), though its x alone is within it; 600 mm at
    # 0.08 rad, (598, 48), though its y alone (even x sqrt 2) is
    far = [[tick(i, d + (3.0 if i % 2 else -3.0), h, stance="kick") for i in range(8)] for d, h in ((560.0, 1.0), (600.0, 0.08))]
    for cfg in (IMM, dataclasses.replace(IMM, stopped_mm_s=0.5)):     # rolled out: under 0.5 mm/s too
        s, seen = run_against_reference(ticks, cfg)
        assert seen[-2] is False and seen[-1] is True                   # a 7 s gap: dt capped at max_dt_s
        for f in far:
            run_against_reference(f, cfg)


# ---------------------------------------------------------------- lost and found (docs/filters.md, "The IMM")


def _still(n=20, d=1500.0, h=0.0, cfg=IMM, **kw):
    s = None
    for i in range(n):
        s, e = ball_step(s, tick(i, d + (4.0 if i % 2 else -4.0), h, **kw), cfg)
    return s


def test_two_agreeing_outliers_reinitialise_with_their_velocity():
    """A still ball kicked out of the gates: the first detection is an outlier (held, not
    seen, counted as gated); an unseen frame; the second agrees with the first carried
    through the robot's walk (its covariance grown by (outlier_agree_speed dt)^2 per frame)
    and re-initialises both models: the moving one with the two-point velocity
    v = (z2 - c) / dt and its covariance (R2 + C) / dt^2, the stationary one at rest with the
    kick covariance, P(moving) = 1 - exp(-w / 2) clipped to [0.1, 0.9], w = v^T Pv^-1 v."""
    cfg = IMM
    odo0 = (0.0, 0.0, 0.0)
    s = _still(odo=odo0)
    ref = ref_from(s)
    t1 = tick(20, 1600.0, 0.45, odo=odo0)
    s1, e1 = ball_step(s, t1, cfg)
    assert ref.step(t1, cfg) is False                     # the reference agrees: outside every gate
    check(s1, e1, ref, expected_estimate(ref, t1, False, cfg))
    z1, R1 = obs(1600.0, 0.45, cfg)
    assert (s1.outliers, s1.gated, s1.cand_dt) == (1, s.gated + 1, 0.0) and e1.frames_since_seen == 1
    np.testing.assert_array_equal(s1.cand, z1)
    np.testing.assert_allclose(s1.cand_P, R1, rtol=1e-12)
    s2, e2 = ball_step(s1, tick(21, odo=odo0), cfg)      # unseen: the run is not broken
    assert s2.outliers == 1 and s2.cand_dt == pytest.approx(DT, rel=1e-12)
    g = (cfg.outlier_agree_speed_mm_s * DT) ** 2
    f, l, tr = 30.0, -10.0, 0.05                         # the robot walks before the second one
    s3, e3 = ball_step(s2, tick(22, 1640.0, 0.52, odo=(f, l, tr)), cfg)
    # the held outlier through two frames: no odometry, then the walk (§3.2.3)
    rot = np.array([[math.cos(tr), math.sin(tr)], [-math.sin(tr), math.cos(tr)]])
    c = rot @ (z1 - [f, l])
    J = np.array([c[1], -c[0]]) * cfg.odo_turn_frac * abs(tr)
    C = rot @ (R1 + g * np.eye(2)) @ rot.T + np.outer(J, J) + (cfg.odo_trans_frac * math.hypot(f, l)) ** 2 * np.eye(2) \
        + g * np.eye(2)
    z2, R2 = obs(1640.0, 0.52, cfg)
    dt = 2 * DT
    v, Pv = (z2 - c) / dt, (R2 + C) / dt ** 2
    w = float(v @ np.linalg.solve(Pv, v))
    pm = min(max(1.0 - math.exp(-w / 2), 0.1), 0.9)
    np.testing.assert_allclose(s3.x[0], [*z2, *v], rtol=1e-9)
    np.testing.assert_allclose(s3.x[1], [*z2, 0.0, 0.0], rtol=1e-12)
    Pm = np.zeros((4, 4))
    Pm[:2, :2], Pm[2:, 2:] = R2, Pv
    Ps = np.zeros((4, 4))
    Ps[:2, :2], Ps[2, 2], Ps[3, 3] = R2, cfg.imm_kick_sd_mm_s ** 2, cfg.imm_kick_sd_mm_s ** 2
    np.testing.assert_allclose(s3.P[0], Pm, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(s3.P[1], Ps, rtol=1e-12)
    assert s3.mu == pytest.approx((pm, 1.0 - pm), rel=1e-9)
    assert e3.seen and e3.frames_since_seen == 0 and (s3.outliers, s3.cand, s3.cand_P, s3.cand_dt) == (0, None, None, 0.0)
    assert s3.gated == s1.gated and not s3.tentative and s3.unseen_s == 0.0
    assert s3.seen_speed_mm_s == pytest.approx(math.hypot(*v), rel=1e-9)


@pytest.mark.parametrize("v_mm_s, pm", [(20.0, 0.1), (15000.0, 0.9)])
def test_the_reinitialised_probability_is_clipped(v_mm_s, pm):
    """A slow pair (w ~ 0) starts at P(moving) 0.1, a fast one at 0.9: 500 mm in a frame,
    w = 500^2 / (R + C) ~ 9 (1 - exp(-w/2) = 0.99), still within the agreement gate."""
    s = _still()
    z1 = np.array([1500.0, 700.0])
    z2 = z1 + [0.0, v_mm_s * DT]
    for i, z in ((20, z1), (21, z2)):
        s, e = ball_step(s, tick(i, math.hypot(*z), math.atan2(z[1], z[0])), IMM)
    assert e.seen and s.mu == pytest.approx((pm, 1.0 - pm), rel=1e-12)


def test_outliers_that_disagree_start_a_new_run_and_more_frames_may_be_needed():
    """A second outlier far from the first starts a run of its own (outliers = 1, held at the
    new one); with gate_reinit_frames = 3 two agreeing ones are not enough, three are."""
    s = _still()
    far = [(1500.0, 0.6), (1500.0, -0.6)]
    for i, (d, h) in enumerate(far):
        s, e = ball_step(s, tick(20 + i, d, h), IMM)
        assert not e.seen and s.outliers == 1
        np.testing.assert_array_equal(s.cand, obs(d, h, IMM)[0])
    assert s.gated == 2
    cfg = dataclasses.replace(IMM, gate_reinit_frames=3)
    s = _still(cfg=cfg)
    for k in range(3):
        s, e = ball_step(s, tick(20 + k, 1500.0, 0.6 + 0.01 * k), cfg)
        assert e.seen is (k == 2) and s.outliers == (k + 1 if k < 2 else 0)


def test_a_changed_game_state_relocates_at_once_tentatively():
    """docs/filters.md: a change of game state (the referee places the ball, not the whistle to
    play on) re-initialises at the first detection outside the gates, with P(moving) 0.5 and
    tentatively: if the next does not fit either it re-initialises again; one that fits ends
    it. Without a change (or a change to "playing") the same detection is an outlier."""
    s = _still(game="playing")
    s_ready, _ = ball_step(s, tick(20, game="ready"), IMM)
    assert s_ready.replaced
    s2, e2 = ball_step(s_ready, tick(21, 3000.0, -1.0, game="ready"), IMM)
    z, R = obs(3000.0, -1.0, IMM)
    assert e2.seen and s2.tentative and not s2.replaced and s2.mu == (0.5, 0.5)
    np.testing.assert_array_equal(s2.x[0], [*z, 0.0, 0.0])
    np.testing.assert_allclose(s2.P[1][:2, :2], R, rtol=1e-12)
    assert s2.P[0][2, 2] == IMM.init_vel_var_mm2_s2 and s2.P[1][2, 2] == IMM.imm_kick_sd_mm_s ** 2
    s3, e3 = ball_step(s2, tick(22, 1000.0, 1.0, game="ready"), IMM)          # does not fit: again
    assert e3.seen and s3.tentative and s3.x[1][:2].tolist() == pytest.approx(obs(1000.0, 1.0, IMM)[0].tolist())
    s4, e4 = ball_step(s3, tick(23, 1003.0, 1.0, game="ready"), IMM)          # fits: found
    assert e4.seen and not s4.tentative
    s5, e5 = ball_step(s4, tick(24, 3000.0, -1.0, game="ready"), IMM)
    assert not e5.seen and s5.outliers == 1                                   # now an outlier
    # into "playing" is no placement
    s6, _ = ball_step(_still(game="ready"), tick(20, game="playing"), IMM)
    assert not s6.replaced
    assert not ball_step(s6, tick(21, 3000.0, -1.0, game="playing"), IMM)[1].seen
    # a detection that fits ends the replacement: a later far one is an outlier again
    s7, e7 = ball_step(s_ready, tick(21, 1500.0, 0.0, game="ready"), IMM)
    assert e7.seen and not s7.replaced and not s7.tentative
    assert not ball_step(s7, tick(22, 3000.0, -1.0, game="ready"), IMM)[1].seen


# ---------------------------------------------------------------- the output record and the state


def test_before_the_first_detection_the_estimate_is_invalid_and_zero():
    pose = r.RobotPose(x_mm=-1000.0, y_mm=250.0, theta_rad=0.4, cov=[[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]])
    s, e = ball_step(None, tick(4, pose=pose), IMM)
    assert e == no_ball_yet(4, -1000.0, 250.0, mode_probability=0.0)
    assert s.x is None and s.mu == (0.0, 1.0) and s.mode == "stationary"
    s, e = ball_step(s, tick(5, pose=pose), IMM)
    assert e.frames_since_seen == 2 and not e.valid


@pytest.mark.parametrize("moving", [False, True])
def test_without_the_combined_position_the_output_is_the_more_probable_model(moving):
    """imm_combined_position = false: the reported mode's own state (the moving model's 4-D
    mean and covariance, or the stationary model's position and 2x2 covariance)."""
    cfg = dataclasses.replace(IMM, imm_combined_position=False)
    ticks = rolling_walk_ticks(n=30 if moving else 2, pose=True)
    s = None
    for t in ticks:
        s, e = ball_step(s, t, cfg)
    assert e.mode == ("moving" if moving else "stationary")
    xm, xs = s.x
    if moving:
        assert [e.x_mm, e.y_mm, e.vx_mm_s, e.vy_mm_s] == xm.tolist() and e.cov == s.P[0].tolist()
    else:
        assert [e.x_mm, e.y_mm, e.vx_mm_s, e.vy_mm_s] == [xs[0], xs[1], 0.0, 0.0]
        assert e.cov == s.P[1][:2, :2].tolist()
    p = ticks[-1].pose
    fx = p.x_mm + math.cos(p.theta_rad) * e.x_mm - math.sin(p.theta_rad) * e.y_mm
    fy = p.y_mm + math.sin(p.theta_rad) * e.x_mm + math.cos(p.theta_rad) * e.y_mm
    assert (e.field_x_mm, e.field_y_mm) == pytest.approx((fx, fy), rel=1e-12)


def test_the_state_holds_read_only_arrays():
    """docs/filters.md: states hold read-only numpy arrays, so a checkpoint is a reference."""
    s = _still()
    s, _ = ball_step(s, tick(20, 1600.0, 0.45), IMM)                  # an outlier is held too
    arrays = [*s.x, *s.P, s.cand, s.cand_P]
    assert all(a is not None and not a.flags.writeable for a in arrays)
    with pytest.raises(ValueError):
        s.x[0][0] = 1.0


def test_a_model_of_probability_zero_mixes_only_with_itself():
    """A checkpoint whose moving model is 4.5 m off the ball with a small covariance: one
    detection of the ball (at the same time: no time update) makes its probability exactly 0
    (its likelihood underflows against the stationary model's). A
    tick with only odometry (dt = 0: the chain is the identity) then has c_moving = 0: the
    moving model starts from itself alone, carried by the odometry, and nothing is repaired."""
    x = (np.array([6000.0, 0.0, 0.0, 0.0]), np.array([1500.0, 0.0, 0.0, 0.0]))
    P = (np.diag([100.0, 100.0, 1e4, 1e4]), np.diag([100.0, 100.0, 1500.0 ** 2, 1500.0 ** 2]))
    odo0 = r.Odometry(forward_mm=0.0, left_mm=0.0, turn_rad=0.0)
    s0 = imm.ImmState(time_ns=0, odometry=odo0, x=np.array(x), P=np.array(P), mu=(0.5, 0.5), seen_speed_mm_s=0.0)
    s1, e1 = ball_step(s0, tick(1, 1500.0, 0.0, t_ns=0, odo=(0.0, 0.0, 0.0)), IMM)
    assert e1.seen and s1.mu == (0.0, 1.0)
    s2, e2 = ball_step(s1, tick(2, t_ns=s1.time_ns, odo=(100.0, 0.0, 0.0)), IMM)
    assert s2.repairs == s1.repairs and s2.mu == (0.0, 1.0)
    xm, Pm, Qo = odometry(s1.x[0], s1.P[0], 100.0, 0.0, 0.0, IMM)
    np.testing.assert_allclose(s2.x[0], xm, rtol=1e-12)
    np.testing.assert_allclose(s2.P[0], Pm + Qo, rtol=1e-12)


def test_a_dt_zero_tick_with_nothing_changed_leaves_the_state_bit_identical():
    """docs/filters.md: dt = 0 with nothing else changed skips the time update entirely."""
    s = _still(odo=(0.0, 0.0, 0.0), head=(0.1, -0.2))
    again, _ = ball_step(s, tick(99, t_ns=s.time_ns, odo=(0.0, 0.0, 0.0), head=(0.1, -0.2)), IMM)
    for a, b in zip((*again.x, *again.P), (*s.x, *s.P)):
        assert np.array_equal(a, b)
    assert again.mu == s.mu


def _checkpoint(x, P, mu=(0.5, 0.5), **kw):
    return imm.ImmState(time_ns=0, x=np.array(x, float), P=np.array(P, float), mu=mu, **kw)


def test_repairs_of_the_prediction_and_the_update_add_up():
    """ImmState.repairs counts covariance repairs: an indefinite moving covariance repaired
    in its time update (+1); a prediction that overflows keeps the last sound state (+1);
    noise-free detections on nearly singular covariances lose definiteness in P - K S K^T
    and are repaired, once per model that lost it (computed here); and a detection that
    precise (|S| < 1 mm^4) is still used."""
    x4 = np.array([1500.0, 0.0, 0.0, 0.0])
    bad = np.diag([1e4, 1e4, 1e4, -1.0])
    s, e = ball_step(_checkpoint((x4, x4), (bad, np.diag([1e4, 1e4, 1e6, 1e6])), mu=(1.0, 0.0), repairs=5), tick(1), IMM)
    assert s.repairs == 6 and all(np.all(np.linalg.eigvalsh(P) > 0) for P in s.P)
    huge = np.eye(4) * 1.7e308
    s0 = _checkpoint((x4, x4), (huge, huge), mu=(0.3, 0.7), repairs=5)
    with np.errstate(over="ignore", invalid="ignore"):
        s, e = ball_step(s0, tick(1), IMM)
    assert s.repairs == 6 and s.mu == (0.3, 0.7) and all(np.array_equal(a, b) for a, b in zip(s.P, s0.P))
    cfg = dataclasses.replace(IMM, sigma_d_frac=0.0, sigma_d_mm=0.0, sigma_h_rad=0.0, r_floor_mm2=1e-12)
    z = np.array([1500.0 * math.cos(0.2), 1500.0 * math.sin(0.2)])
    P2 = np.zeros((4, 4))
    P2[:2, :2] = 1e6 * np.array([[1.0, 0.999999], [0.999999, 1.0]])
    P2[2, 2] = P2[3, 3] = 1e4
    S = P2[:2, :2] + 1e-12 * np.eye(2)
    K = P2[:, :2] @ np.linalg.inv(S)
    Pn = P2 - K @ S @ K.T
    assert np.any(np.linalg.eigvalsh(0.5 * (Pn + Pn.T)) <= 0)       # the cancellation the repair exists for
    xz = np.array([z[0] + 0.05, z[1] + 0.05, 0.0, 0.0])
    s, e = ball_step(_checkpoint((xz, xz), (P2, P2), repairs=5), tick(1, 1500.0, 0.2, t_ns=0), cfg)
    assert e.seen and s.repairs == 5 + 2 and all(np.all(np.linalg.eigvalsh(P) > 0) for P in s.P)
    tiny = np.diag([0.1, 0.1, 1.0, 1.0])                         # |S| = 0.01 mm^4
    s, e = ball_step(_checkpoint((np.array([*z, 0.0, 0.0]),) * 2, (tiny, tiny)), tick(1, 1500.0, 0.2, t_ns=0), cfg)
    assert e.seen and s.repairs == 0


@pytest.mark.parametrize("k, inside", [(2.0, True), (0.5, False)])
def test_the_clutter_gate_compares_the_mixture_density_with_the_clutter_density(k, inside):
    """docs/filters.md: a detection is inside when within gate_chi2 of a model and the ball's
    density there, sum_j mu_j N(y_j; 0, S_j), exceeds the false positives' flat density
    imm_clutter_per_m2 (per m^2, so x 1e-6 per mm^2). Two equal models, mu = (0.5, 0.5): the
    detection placed (by bisection here) where the density is k x the clutter's."""
    x4 = np.array([2000.0, 0.0, 0.0, 0.0])
    P = np.diag([250000.0, 250000.0, 1e6, 1e6])
    clutter = IMM.imm_clutter_per_m2 * 1e-6

    def density(d):
        z, R = obs(d, 0.0, IMM)
        return gauss(z - x4[:2], P[:2, :2] + R), float((z - x4[:2]) @ np.linalg.solve(P[:2, :2] + R, z - x4[:2]))
    lo, hi = 2000.0, 6000.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if density(mid)[0] > k * clutter else (lo, mid)
    dens, m2 = density(lo)
    assert dens == pytest.approx(k * clutter, rel=1e-9) and m2 <= IMM.gate_chi2
    s, e = ball_step(_checkpoint((x4, x4), (P, P)), tick(1, lo, 0.0, t_ns=0), IMM)
    assert e.seen is inside and s.outliers == (0 if inside else 1)


@pytest.mark.parametrize("side", [-1.0, 1.0])
def test_outliers_agree_within_gate_chi2_of_the_held_one(side):
    """The second outlier agrees when (z - c)^T (C + R)^-1 (z - c) <= gate_chi2, with the
    detection's whole R (here anisotropic: the detection at 0.7 rad): the gate set just
    above / below that distance re-initialises / holds it. Two agreeing outliers at the same
    instant (cand_dt = 0) give no velocity: held, not re-initialised."""
    c, C = np.array([900.0, 1300.0]), np.array([[3000.0, 800.0], [800.0, 1500.0]])
    far = np.array([-3000.0, 0.0, 0.0, 0.0])
    z, R = obs(1750.0, 0.7, IMM)
    y = z - c
    m2 = float(y @ np.linalg.solve(C + R, y))
    cfg = dataclasses.replace(IMM, gate_chi2=m2 * (1 + side * 1e-9))
    P = np.diag([100.0, 100.0, 1e4, 1e4])
    st = _checkpoint((far, far), (P, P), outliers=1, cand=c, cand_P=C, cand_dt=0.1)
    s, e = ball_step(st, tick(1, 1750.0, 0.7, t_ns=0), cfg)
    assert e.seen is (side > 0)
    if side > 0:
        np.testing.assert_allclose(s.x[0][2:], y / 0.1, rtol=1e-12)
    else:
        assert s.outliers == 1 and s.cand.tolist() == pytest.approx(z.tolist())
    s, e = ball_step(msgspec.structs.replace(st, cand_dt=0.0), tick(1, 1750.0, 0.7, t_ns=0), cfg)
    assert not e.seen and all(np.isfinite(a).all() for a in (*s.x, *s.P))
    assert s.outliers == (2 if side > 0 else 1)


def test_kick_off_placement_happens_once_and_the_placed_ball_is_at_rest():
    """docs/filters.md kick-off placement in the IMM: on entering "set" both models start on
    the centre mark, at rest; the ball rolled before, but the chain now stops it at the
    rolled-out rate (imm_stopped_rate_per_s); the next "set" tick is a time update, not a
    second placement."""
    cov = [[400.0, 0.0, 0.0], [0.0, 400.0, 0.0], [0.0, 0.0, 0.0004]]
    pose = r.RobotPose(x_mm=-2900.0, y_mm=300.0, theta_rad=0.3, cov=cov)
    s = None
    for i in range(20):                                            # a ball rolling at 1.5 m/s
        s, e = ball_step(s, tick(i, 1500.0 + 50.0 * i, 0.1, pose=pose, game="playing"), IMM)
    assert s.seen_speed_mm_s > 1000.0
    s1, e1 = ball_step(s, tick(20, pose=pose, game="set"), IMM)
    assert s1.mu == (0.1, 0.9) and s1.seen_speed_mm_s == 0.0 and not e1.seen
    s2, e2 = ball_step(s1, tick(21, pose=pose, game="set"), IMM)
    Pi = chain(DT, IMM.imm_stopped_rate_per_s, IMM.imm_kick_rate_per_s)
    assert s2.mu == pytest.approx(tuple(np.array(s1.mu) @ Pi), rel=1e-12)
    # a time update of the placed stationary model: its position variance grew by q_stat dt
    assert s2.P[1][0, 0] > s1.P[1][0, 0] and s2.x[1][:2].tolist() == pytest.approx(s1.x[1][:2].tolist())


# ---------------------------------------------------------------- survivors of the run at fa56c97 (docs/testing.md)


@pytest.mark.parametrize("certain", [0, 1])
def test_with_one_model_certain_an_odometry_only_tick_keeps_both_models_their_own(certain):
    """docs/filters.md IMM item 2 where a predicted probability c_j is 0: a checkpoint whose
    other model is 4.5 m off the ball with a small covariance; one detection of the ball (no
    time update) makes that model's probability exactly 0. A tick with only odometry (dt = 0:
    the chain is the identity) then has c = mu = (1, 0) or (0, 1): neither model mixes with the
    other (w_ij = Pi_ij mu_i / c_j where c_j > 0, the model's own column where c_j = 0), each
    is carried by the odometry alone, the probabilities stay, and nothing is repaired.
    Kills imm._mix 9, 20, 24, 29, 30."""
    near, far = np.array([1500.0, 0.0, 300.0, 0.0]), np.array([6000.0, 0.0, 0.0, 0.0])
    xs = (near, far) if certain == 0 else (far, near)
    P = (np.diag([100.0, 100.0, 1e4, 1e4]), np.diag([100.0, 100.0, 1500.0 ** 2, 1500.0 ** 2]))
    odo0 = r.Odometry(forward_mm=0.0, left_mm=0.0, turn_rad=0.0)
    s0 = imm.ImmState(time_ns=0, odometry=odo0, x=np.array(xs), P=np.array(P), mu=(0.5, 0.5))
    s1, e1 = ball_step(s0, tick(1, 1500.0, 0.0, t_ns=0, odo=(0.0, 0.0, 0.0)), IMM)
    want_mu = (1.0, 0.0) if certain == 0 else (0.0, 1.0)
    assert e1.seen and s1.mu == want_mu
    s2, e2 = ball_step(s1, tick(2, t_ns=0, odo=(100.0, 0.0, 0.0)), IMM)
    assert s2.repairs == s1.repairs and s2.mu == want_mu
    for j in range(2):
        xj, Pj, Qo = odometry(s1.x[j], s1.P[j], 100.0, 0.0, 0.0, IMM)
        if j == 1:                                      # the stationary model: v = 0, its kick covariance
            xj[2:] = 0.0
            Pj[2:, :], Pj[:, 2:], Qo[2:, :], Qo[:, 2:] = 0.0, 0.0, 0.0, 0.0
            Pj[2, 2] = Pj[3, 3] = IMM.imm_kick_sd_mm_s ** 2
        np.testing.assert_allclose(s2.x[j], xj, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(s2.P[j], Pj + Qo, rtol=1e-12, atol=1e-9)


def test_with_stopped_mm_s_0_not_even_a_ball_at_rest_has_rolled_out():
    """docs/filters.md IMM item 1: the rolled-out stop rate applies once the rolled-out speed
    (clamped at 0) is *under* stopped_mm_s. With stopped_mm_s = 0 nothing is under it, so a
    still ball (rolled-out speed exactly 0) keeps imm_stop_rate_per_s; with the default 50
    mm/s it takes imm_stopped_rate_per_s. Kills imm._transitions 5."""
    for stopped, rate in ((0.0, IMM.imm_stop_rate_per_s), (50.0, IMM.imm_stopped_rate_per_s)):
        cfg = dataclasses.replace(IMM, stopped_mm_s=stopped)
        s = None
        for i in range(20):
            s, _ = ball_step(s, tick(i, 1500.0, 0.0), cfg)
        assert s.seen_speed_mm_s < cfg.decel_mm_s2 * DT            # rolled out within a frame: speed 0
        s1, e1 = ball_step(s, tick(20), cfg)
        assert not e1.seen
        want = np.array(s.mu) @ chain(DT, rate, IMM.imm_kick_rate_per_s)
        assert s1.mu == pytest.approx(tuple(want), rel=1e-12)


def test_a_probability_exactly_at_imm_moving_above_reports_stationary():
    """docs/filters.md IMM item 5: "moving" when P(moving) is *above* imm_moving_above (0.5).
    A tentative re-initialisation after a change of game state sets mu = (0.5, 0.5): a tie,
    reported stationary with mode probability 0.5 (and no velocity). Kills imm.imm_step 397."""
    s = _still(game="playing")
    s, _ = ball_step(s, tick(20, game="ready"), IMM)
    s2, e2 = ball_step(s, tick(21, 3000.0, -1.0, game="ready"), IMM)
    assert e2.seen and s2.tentative and s2.mu == (0.5, 0.5)
    assert s2.mode == "stationary" and e2.mode == "stationary" and e2.mode_probability == 0.5
    assert (e2.vx_mm_s, e2.vy_mm_s) == (0.0, 0.0)


def test_a_head_reading_glitch_that_overflows_one_models_noise_keeps_the_last_sound_state():
    """A finite but absurd head pitch step (1.3e151 rad, not rejected: only non-finite readings
    are) at dt = 0: its §3.2.4 noise, sd 0.5 |dpitch| d, overflows at the moving model (3 m
    away) but not at the stationary one (1 m: (0.5 dpitch 1000)^2 = 4e307 mm^2). A prediction
    with any non-finite model keeps the last sound state: both models and mu as they were,
    one repair counted. Kills imm.imm_step 121."""
    dpitch = 2.0 * math.sqrt(4e307) / 1000.0
    x4m, x4s = np.array([3000.0, 0.0, 0.0, 0.0]), np.array([1000.0, 0.0, 0.0, 0.0])
    Pm, Ps = np.diag([100.0, 100.0, 1e4, 1e4]), np.diag([100.0, 100.0, 1500.0 ** 2, 1500.0 ** 2])
    sd_m, sd_s = 0.5 * dpitch * 3000.0, 0.5 * dpitch * 1000.0
    assert math.isinf(sd_m * sd_m) and math.isfinite(2.0 * sd_s * sd_s)
    s0 = _checkpoint((x4m, x4s), (Pm, Ps), repairs=3, head=r.HeadAngles(yaw_rad=0.0, pitch_rad=0.0))
    with np.errstate(over="ignore", invalid="ignore"):
        s1, e1 = ball_step(s0, tick(1, t_ns=0, head=(0.0, dpitch)), IMM)
    assert s1.repairs == 4 and s1.mu == (0.5, 0.5)
    for a, b in zip((*s1.x, *s1.P), (*s0.x, *s0.P)):
        assert np.array_equal(a, b)


def test_a_detection_whose_innovation_covariance_is_singular_updates_no_model_with_it():
    """r_floor_mm2 at 1e-13 (in its range), no heading noise, no random walk: R is rank one to
    working precision at 4 m (distance variance ~4.4e4 mm^2 against a 1e-13 floor), and with
    the stationary model's P shrunk by earlier detections its S = P + R is singular too. A
    singular S gives that model no likelihood (it cannot be the ball's), and a Kalman update
    through it would divide by a zero determinant: the model keeps its prediction, and the
    state stays finite (it was NaN: found by mutmut, filters.imm._likelihood 35)."""
    cfg = dataclasses.replace(IMM, sigma_h_rad=0.0, r_floor_mm2=1e-13, q_stat_mm2_s=0.0, head_compensation=False)
    st = None
    for i in range(60):
        st, est = ball_step(st, tick(i, 4000.0, 0.3), cfg)
        assert all(np.isfinite(a).all() for a in (*st.x, *st.P)), i
        assert math.isfinite(est.x_mm) and math.isfinite(est.y_mm) and 0.0 <= est.mode_probability <= 1.0
    assert est.seen and abs(math.hypot(est.x_mm, est.y_mm) - 4000.0) < 1.0


def test_a_detection_updates_a_model_whose_innovation_covariance_is_small_but_regular():
    """The singular-S guard is det(S) > 0, not a threshold: with r_floor_mm2 = 1e-3 and no
    heading noise, det(S) of a ball 100 mm away is ~0.45 mm^4 (225 mm^2 along the distance,
    ~2e-3 mm^2 across it), and every detection must still update both models. 30 detections
    of variance 225 mm^2 along x average to about 225 / 30 in the stationary model (it has
    no random walk here); skipping the updates would leave it at 225 (kills imm_step 214)."""
    cfg = dataclasses.replace(IMM, sigma_h_rad=0.0, r_floor_mm2=1e-3, q_stat_mm2_s=0.0, head_compensation=False)
    st = None
    for i in range(30):
        st, _ = ball_step(st, tick(i, 100.0, 0.0), cfg)
    sd = cfg.sigma_d_frac * 100.0 + cfg.sigma_d_mm
    assert st.P[1][0, 0] == pytest.approx(sd * sd / 30, rel=0.05)


def test_a_model_with_a_singular_innovation_covariance_has_no_say_in_the_gate():
    """Same singular configuration, detections jittering by 20 mm: the singular model's
    log-likelihood is -inf (probability 0), so the regular model alone decides the gate and
    every detection is used (kills _likelihood 35: a +inf log-likelihood made the mixture
    density non-finite, and 5 of these 60 detections were gated as outliers)."""
    cfg = dataclasses.replace(IMM, sigma_h_rad=0.0, r_floor_mm2=1e-13, q_stat_mm2_s=0.0, head_compensation=False)
    st = None
    for i in range(60):
        st, est = ball_step(st, tick(i, 4000.0 + (i % 3) * 20.0, 0.3), cfg)
        assert est.seen, i
    assert st.gated == 0 and st.outliers == 0
