"""The dual-mode ball model of report chapter 3, as one pure step per camera frame.

Two UKFs run on the same observations (§3.2.2), both in the robot frame (§3.2.1):

* **moving**: state (x, y, vx, vy); time update ``x += v dt`` with friction (``friction_per_s``
  per second, so a dropped frame changes nothing) and/or a linear rolling deceleration
  (``decel_mm_s2``, clamped so the ball stops rather than reverses); white-noise acceleration.
* **stationary**: state (x, y), velocity fixed at 0; position random walk.

Per tick: dt from ``tick.time_ns``; odometry compensation (§3.2.3) from the change in
cumulative odometry; head-motion inflation (§3.2.4); then, if the ball was seen, the polar
observation is converted to Cartesian with its polar noise propagated to R, gated (§ lost and
found) and applied to each mode. ``w = v^T Sigma_v^-1 v`` picks the mode with a threshold,
hysteresis and a minimum dwell. See docs/filters.md for the models and their calibration.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from filters import ukf
from filters.config import FilterConfig
from replay.core import records as r
from replay.core.geometry import polar_to_xy, to_field
from replay.core.tick import Tick


@dataclass(frozen=True)
class ModeState:
    """One mode's mean and covariance (read-only arrays) and its run of gate outliers.

    ``cand``/``cand_P``: the last outlier (robot frame, carried through odometry, its covariance
    growing by ``outlier_agree_speed_mm_s``), which the next outlier must agree with to extend
    the run; ``None`` when there is no run.
    """

    x: np.ndarray
    P: np.ndarray
    outliers: int = 0
    cand: Optional[np.ndarray] = None
    cand_P: Optional[np.ndarray] = None


# what _measure did with a detection
ACCEPTED, OUTLIER, REINIT = "accepted", "outlier", "reinit"


@dataclass(frozen=True)
class BallState:
    time_ns: int
    odometry: Optional[r.Odometry] = None      # last odometry seen (sample and hold)
    head: Optional[r.HeadAngles] = None        # last head angles seen
    moving: Optional[ModeState] = None         # None until the first observation
    stationary: Optional[ModeState] = None
    mode: str = "stationary"
    mode_since_ns: int = 0
    frames_since_seen: int = 0                 # frames since the reported mode last used a detection
    rejected: int = 0                          # observations ignored (non-finite, implausible)
    repairs: int = 0                           # covariance repairs (see filters.ukf)
    gated: int = 0                             # detections the reported mode gated out (not "seen")
    last_gated: bool = False                   # this tick's detection was gated out
    moving_alt: Optional[ModeState] = None     # moving mode without the pending (unconfirmed) outlier
    pending_w: float = 0.0                     # w when that outlier arrived (switch deferred, not lost)


def _frozen(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


# ---------------------------------------------------------------- models (batched over sigma points)


def fx_moving(s: np.ndarray, dt: float, friction_per_s: float = 1.0, decel_mm_s2: float = 0.0) -> np.ndarray:
    """Constant velocity with linear deceleration (stopping, never reversing) and friction."""
    p, v = s[:, :2], s[:, 2:]
    if decel_mm_s2 > 0.0:
        speed = np.sqrt(v[:, 0] * v[:, 0] + v[:, 1] * v[:, 1])
        inv = 1.0 / np.maximum(speed, 1e-12)
        t = np.minimum(dt, speed / decel_mm_s2)
        p = p + v * (t - 0.5 * decel_mm_s2 * t * t * inv)[:, None]
        v = v * np.maximum(0.0, 1.0 - decel_mm_s2 * dt * inv)[:, None]
    else:
        p = p + v * dt
    if friction_per_s != 1.0:
        v = v * friction_per_s ** dt
    return np.concatenate((p, v), axis=1)


def hx_position(s: np.ndarray) -> np.ndarray:
    return s[:, :2]


# ---------------------------------------------------------------- noise models


def polar_cov3(d: float, h: float, sigma_d: float, sigma_h: float) -> tuple[float, float, float]:
    """(xx, xy, yy) of the Cartesian covariance of a polar point (d, h) with sigmas
    (sigma_d, sigma_h): J diag(sigma_d^2, sigma_h^2) J^T with J = d(x, y)/d(d, h)."""
    c, s = math.cos(h), math.sin(h)
    a, b = sigma_d * sigma_d, (d * sigma_h) ** 2
    return a * c * c + b * s * s, (a - b) * c * s, a * s * s + b * c * c


def polar_cov(d: float, h: float, sigma_d: float, sigma_h: float) -> np.ndarray:
    xx, xy, yy = polar_cov3(d, h, sigma_d, sigma_h)
    return np.array([[xx, xy], [xy, yy]])


def observation(vision: r.VisionBall, head_speed: float, cfg: FilterConfig):
    """(z, R) from a detection, or None if it is unusable. §3.2.1 with §3.2.4's blur."""
    d, h = vision.distance_mm, vision.heading_rad
    if d is None or h is None or not (math.isfinite(d) and math.isfinite(h)):
        return None
    if not 0.0 < d <= cfg.max_obs_distance_mm:
        return None
    sd = cfg.sigma_d_frac * d + cfg.sigma_d_mm
    sh = cfg.sigma_h_rad + (cfg.head_blur_s * head_speed if cfg.head_compensation else 0.0)
    R = polar_cov(d, h, sd, sh)
    R[0, 0] += cfg.r_floor_mm2
    R[1, 1] += cfg.r_floor_mm2
    return np.array(polar_to_xy(d, h)), R


def head_inflation(px: float, py: float, dyaw: float, dpitch: float,
                   cfg: FilterConfig) -> tuple[float, float, float]:
    """§3.2.4: head motion since the last frame, as a polar position covariance at (px, py)."""
    d = math.hypot(px, py)
    if d <= 0.0:
        return 0.0, 0.0, 0.0
    return polar_cov3(d, math.atan2(py, px), cfg.head_pitch_gain * abs(dpitch) * d,
                      cfg.head_yaw_gain * abs(dyaw))


def odometry_transform(x: np.ndarray, P: np.ndarray, fwd: float, left: float, turn: float,
                       cfg: FilterConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """§3.2.3: translate by (-forward, -left), rotate by -turn into the new robot frame.

    Returns (x, P) transformed exactly and the odometry noise Q_odo: translation sigma
    ``odo_trans_frac * |(fwd, left)|`` (isotropic) and turn sigma ``odo_turn_frac * |turn|``
    through the Jacobian of the rotation, ``d(R(-t) p)/dt = (p_y, -p_x)`` (and for v).
    """
    c, s = math.cos(turn), math.sin(turn)
    xl = x.tolist()
    px, py = xl[0] - fwd, xl[1] - left
    nx, ny = c * px + s * py, -s * px + c * py
    st2 = (cfg.odo_trans_frac * math.hypot(fwd, left)) ** 2
    sth = cfg.odo_turn_frac * abs(turn)
    if len(xl) == 2:
        T = np.array([[c, s], [-s, c]])
        xn = np.array([nx, ny])
        J = np.array([ny, -nx]) * sth
        Qo = J[:, None] * J + np.array([[st2, 0.0], [0.0, st2]])
    else:
        vx, vy = c * xl[2] + s * xl[3], -s * xl[2] + c * xl[3]
        T = np.array([[c, s, 0.0, 0.0], [-s, c, 0.0, 0.0], [0.0, 0.0, c, s], [0.0, 0.0, -s, c]])
        xn = np.array([nx, ny, vx, vy])
        J = np.array([ny, -nx, vy, -vx]) * sth
        Qo = J[:, None] * J
        Qo[0, 0] += st2
        Qo[1, 1] += st2
    Pn = T @ P @ T.T
    return xn, 0.5 * (Pn + Pn.T), Qo


def linear_update(x: np.ndarray, P: np.ndarray, z: np.ndarray, S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Measurement update for ``h(x) = x[:2]`` given ``S = P[:2, :2] + R``.

    For a linear h the unscented transform is exact, so this equals ``ukf.update`` with
    ``hx_position`` (tests/test_ball.py checks it to 1e-9); it skips the sigma points.
    """
    a, b, d = S[0, 0], S[0, 1], S[1, 1]
    det = a * d - b * b
    SI = np.array([[d, -b], [-b, a]]) / det
    PH = P[:, :2]
    K = PH @ SI
    xn = x + K @ (z - x[:2])
    Pn = P - K @ PH.T
    return xn, 0.5 * (Pn + Pn.T)


def mode_weight(x: np.ndarray, P: np.ndarray) -> float:
    """§3.2.2: w = v^T Sigma_v^-1 v from the moving mode's velocity and its 2x2 covariance."""
    vx, vy = float(x[2]), float(x[3])
    a, b, d = float(P[2, 2]), float(P[2, 3]), float(P[3, 3])
    det = a * d - b * b
    if not det > 0.0:
        return 0.0
    w = (d * vx * vx - 2.0 * b * vx * vy + a * vy * vy) / det
    return w if math.isfinite(w) and w > 0.0 else 0.0


# ---------------------------------------------------------------- the step


def _init_mode(n: int, z: np.ndarray, R: np.ndarray, cfg: FilterConfig) -> ModeState:
    if n == 2:
        return ModeState(_frozen(z.copy()), _frozen(R.copy()))
    x = np.array([z[0], z[1], 0.0, 0.0])
    P = np.zeros((4, 4))
    P[:2, :2] = R
    P[2, 2] = P[3, 3] = cfg.init_vel_var_mm2_s2
    return ModeState(_frozen(x), _frozen(P))


def _finite(x: np.ndarray, P: np.ndarray) -> bool:
    return math.isfinite(float(x.sum()) + float(P.sum()))


def _time_update(m: ModeState, dt: float, odo, head, extra: float,
                 cfg: FilterConfig) -> tuple[ModeState, int]:
    """Odometry (exact), then the process model with Q = process + odometry + head noise
    (+ ``extra`` mm^2 on the position diagonal while the robot is unstable)."""
    x, P = m.x, m.P
    n = x.shape[0]
    if n == 4:
        q = cfg.q_acc_mm2_s3
        a, b, c = q * dt ** 3 / 3.0, q * dt * dt / 2.0, q * dt
        Q = np.array([[a, 0.0, b, 0.0], [0.0, a, 0.0, b], [b, 0.0, c, 0.0], [0.0, b, 0.0, c]])
    else:
        a = cfg.q_stat_mm2_s * dt
        Q = np.array([[a, 0.0], [0.0, a]])
    if extra:
        Q[0, 0] += extra
        Q[1, 1] += extra
    if odo is not None:
        x, P, Qo = odometry_transform(x, P, *odo, cfg)
        Q += Qo
    if head is not None:
        xx, xy, yy = head_inflation(float(x[0]), float(x[1]), head[0], head[1], cfg)
        Q[0, 0] += xx
        Q[0, 1] += xy
        Q[1, 0] += xy
        Q[1, 1] += yy
    if n == 4:                                  # nonlinear (deceleration stops the ball): UKF
        wm, wc, c = ukf.merwe_weights(4, cfg.ukf_alpha, cfg.ukf_beta, cfg.ukf_kappa)
        x, P, rep = ukf.predict(x, P, Q, fx_moving, dt, wm, wc, c,
                                friction_per_s=cfg.friction_per_s, decel_mm_s2=cfg.decel_mm_s2)
    else:                                       # identity: the unscented transform is exact
        P, rep = P + Q, 0
    if not _finite(x, P):
        return m, rep + 1                       # keep the last sound state
    cand, cand_P = m.cand, m.cand_P
    if cand is not None:
        cand, cand_P = _carry_candidate(cand, cand_P, dt, odo, cfg)
    return ModeState(_frozen(x), _frozen(P), m.outliers, cand, cand_P), rep


def _carry_candidate(c: np.ndarray, cP: np.ndarray, dt: float, odo, cfg: FilterConfig):
    """The held outlier through odometry; it may have moved ``outlier_agree_speed_mm_s * dt``."""
    Q = np.zeros((2, 2))
    if odo is not None:
        c, cP, Q = odometry_transform(c, cP, *odo, cfg)
    g = (cfg.outlier_agree_speed_mm_s * dt) ** 2
    Q[0, 0] += g
    Q[1, 1] += g
    cP = cP + Q
    if not _finite(c, cP):
        return None, None
    return _frozen(c), _frozen(cP)


def _mahalanobis2(y0: float, y1: float, a: float, b: float, d: float) -> float:
    det = a * d - b * b
    return (d * y0 * y0 - 2.0 * b * y0 * y1 + a * y1 * y1) / det if det > 0.0 else math.inf


def _agrees(m: ModeState, z: np.ndarray, R: np.ndarray, cfg: FilterConfig) -> bool:
    """Does the detection agree with the mode's held outlier (within ``gate_chi2``)?"""
    if m.cand is None or m.outliers <= 0:
        return False
    c, cP = m.cand, m.cand_P
    return _mahalanobis2(float(z[0] - c[0]), float(z[1] - c[1]), float(cP[0, 0] + R[0, 0]),
                         float(cP[0, 1] + R[0, 1]), float(cP[1, 1] + R[1, 1])) <= cfg.gate_chi2


def _outlier(m: ModeState, z: np.ndarray, R: np.ndarray, cfg: FilterConfig) -> tuple[ModeState, str]:
    """A detection outside the gate (or held): extend the run if it agrees with the held
    outlier, else start a new run; ``gate_reinit_frames`` agreeing outliers re-initialise the
    mode at the detection."""
    run = m.outliers + 1 if _agrees(m, z, R, cfg) else 1
    if run >= cfg.gate_reinit_frames:
        return _init_mode(m.x.shape[0], z, R, cfg), REINIT
    return ModeState(m.x, m.P, run, _frozen(z.copy()), _frozen(R.copy())), OUTLIER


def _measure(m: ModeState, z: np.ndarray, R: np.ndarray, cfg: FilterConfig,
             lost: bool = False) -> tuple[ModeState, int, str]:
    """Gate and update one mode; returns (mode, repairs, ACCEPTED | OUTLIER | REINIT)."""
    x, P = m.x, m.P
    if 0.5 * float(P[0, 0] + P[1, 1]) > cfg.lost_reinit_var_mm2:   # the prior is worth nothing
        return _init_mode(x.shape[0], z, R, cfg), 0, REINIT
    m2 = _mahalanobis2(float(z[0] - x[0]), float(z[1] - x[1]), float(P[0, 0] + R[0, 0]),
                       float(P[0, 1] + R[0, 1]), float(P[1, 1] + R[1, 1]))
    if not m2 <= cfg.gate_chi2:                 # outside the gate: a false positive, or a kick
        if lost:                                # lost and found: not gated out, re-initialise
            return _init_mode(x.shape[0], z, R, cfg), 0, REINIT
        mm, what = _outlier(m, z, R, cfg)
        return mm, 0, what
    S = P[:2, :2] + R
    xn, Pn = linear_update(x, P, z, S)
    rep = 0
    if not _is_pd(Pn):
        Pn, rep = ukf.repair_psd(Pn), 1
    if not _finite(xn, Pn):
        return m, rep + 1, OUTLIER
    return ModeState(_frozen(xn), _frozen(Pn), 0), rep, ACCEPTED


def _forget_velocity(m: ModeState, cfg: FilterConfig) -> ModeState:
    """Lost and found: after a long unseen stretch the velocity is unknown. Back to the
    prior (v = 0, variance ``init_vel_var_mm2_s2``, uncorrelated), position kept, so that a
    detection cannot create a velocity through the grown position-velocity covariance."""
    x = m.x.copy()
    x[2:] = 0.0
    P = np.zeros((4, 4))
    P[:2, :2] = m.P[:2, :2]
    P[2, 2] = P[3, 3] = cfg.init_vel_var_mm2_s2
    return ModeState(_frozen(x), _frozen(P), m.outliers, m.cand, m.cand_P)


def _is_pd(P: np.ndarray) -> bool:
    if P.shape[0] == 2:
        return P[0, 0] > 0.0 and P[0, 0] * P[1, 1] - P[0, 1] * P[1, 0] > 0.0
    return ukf.is_pd(P)


def _mode(state_mode: str, since_ns: int, now_ns: int, w: float, cfg: FilterConfig) -> tuple[str, int]:
    if (now_ns - since_ns) * 1e-9 < cfg.mode_min_dwell_s:
        return state_mode, since_ns
    if state_mode == "stationary" and w > cfg.mode_threshold:
        return "moving", now_ns
    if state_mode == "moving" and w < cfg.mode_threshold * cfg.mode_exit_ratio:
        return "stationary", now_ns
    return state_mode, since_ns


def ball_step(state: Optional[BallState], tick: Tick, cfg: FilterConfig) -> tuple[BallState, r.BallEstimate]:
    now = tick.time_ns
    prev = state if state is not None else BallState(time_ns=now, mode_since_ns=now)
    dt = min(max((now - prev.time_ns) * 1e-9, 0.0), cfg.max_dt_s)

    # sample and hold; a non-finite reading is ignored (it would poison every later difference)
    head, odo_now = prev.head, prev.odometry
    if tick.head is not None and math.isfinite(tick.head.yaw_rad + tick.head.pitch_rad):
        head = tick.head
    o = tick.odometry
    if o is not None and math.isfinite(o.forward_mm + o.left_mm + o.turn_rad):
        odo_now = o
    dhead, head_speed = None, 0.0
    if head is not None and prev.head is not None:
        dyaw, dpitch = head.yaw_rad - prev.head.yaw_rad, head.pitch_rad - prev.head.pitch_rad
        if dt > 0.0:
            head_speed = math.hypot(dyaw, dpitch) / dt
        if cfg.head_compensation and (dyaw or dpitch):
            dhead = (dyaw, dpitch)
    dodo = None
    if cfg.odometry_compensation and odo_now is not None and prev.odometry is not None:
        p = prev.odometry
        delta = (odo_now.forward_mm - p.forward_mm, odo_now.left_mm - p.left_mm, odo_now.turn_rad - p.turn_rad)
        if any(delta):
            dodo = delta

    # fallen, getting up or diving: the camera looks anywhere and odometry slips (docs/filters.md)
    unstable = tick.motion is not None and tick.motion.stance in cfg.unstable_stances.split(",")
    extra = cfg.unstable_var_mm2_s * dt if unstable else 0.0
    obs = observation(tick.vision, head_speed, cfg) if tick.vision.seen and not unstable else None
    rejected = prev.rejected + (1 if tick.vision.seen and not unstable and obs is None else 0)
    mov, sta, repairs = prev.moving, prev.stationary, prev.repairs
    mode, since = prev.mode, prev.mode_since_ns
    out_m = out_s = None                        # what each mode did with this tick's detection
    alt = prev.moving_alt
    confirmed = False

    if mov is None or sta is None:
        if obs is not None:
            mov, sta = _init_mode(4, *obs, cfg), _init_mode(2, *obs, cfg)
            mode, since = "stationary", now
            out_m = out_s = REINIT
    else:
        if dt > 0.0 or dodo is not None or dhead is not None:
            mov, r1 = _time_update(mov, dt, dodo, dhead, extra, cfg)
            sta, r2 = _time_update(sta, dt, dodo, dhead, extra, cfg)
            repairs += r1 + r2
            if alt is not None:
                alt, r1 = _time_update(alt, dt, dodo, dhead, extra, cfg)
                repairs += r1
        if obs is not None:
            # lost and found: after a long unseen stretch the velocity is forgotten and a
            # detection outside a mode's gate re-initialises it at once
            lost = prev.frames_since_seen >= cfg.lost_reinit_frames
            if lost:
                mov, alt = _forget_velocity(mov, cfg), None
            if alt is not None:                 # a pending outlier: confirmed by an agreeing one?
                confirmed = _agrees(sta, *obs, cfg)
                if not confirmed:
                    mov = alt                   # no: it was an isolated outlier, forget it
                alt = None
            sta, r2, out_s = _measure(sta, *obs, cfg, lost)
            # while stationary, a fresh outlier of the stationary mode (a kick, or a false
            # positive) is applied to the moving mode, which keeps the state without it until
            # the next detection decides
            pending = cfg.hold_unconfirmed and mode == "stationary" and out_s == OUTLIER and sta.outliers == 1
            before = mov
            mov, r1, out_m = _measure(mov, *obs, cfg, lost)
            if pending and out_m == ACCEPTED:
                alt = before
            repairs += r1 + r2
            # a mode re-initialised (the ball was kicked, replaced or found): a mode that gated
            # the same detection out is stale, so it re-initialises too
            if REINIT in (out_m, out_s):
                if out_m == OUTLIER:
                    mov, out_m = _init_mode(4, *obs, cfg), REINIT
                if out_s == OUTLIER:
                    sta, out_s = _init_mode(2, *obs, cfg), REINIT
            if out_m == REINIT:                 # v = 0 with a large variance: a stationary estimate
                mode, since, alt = "stationary", now, None

    valid = mov is not None
    w = mode_weight(mov.x, mov.P) if valid else 0.0
    held = alt is not None and mode == "stationary"
    if valid and not held:                      # no switch on an unconfirmed outlier, but on its
        mode, since = _mode(mode, since, now, max(w, prev.pending_w) if confirmed else w, cfg)  # confirmation
    # "seen": the reported mode used this tick's detection (updated or re-initialised at it)
    used = out_m if mode == "moving" else out_s
    seen = used in (ACCEPTED, REINIT)
    gated = obs is not None and not seen
    fss = 0 if seen else prev.frames_since_seen + 1

    new_state = BallState(now, odo_now, head, mov, sta, mode, since, fss, rejected, repairs,
                          prev.gated + (1 if gated else 0), gated, alt,
                          (prev.pending_w if obs is None else w) if held else 0.0)
    return new_state, estimate(tick, new_state, w)


def estimate(tick: Tick, st: BallState, w: float) -> r.BallEstimate:
    """The output record for a state (robot frame, and field frame via ``tick.pose``)."""
    pose = tick.pose
    px, py, pth = (pose.x_mm, pose.y_mm, pose.theta_rad) if pose is not None else (0.0, 0.0, 0.0)
    if st.moving is None or st.stationary is None:
        mx, mP = [0.0] * 4, [[0.0] * 4 for _ in range(4)]
        moving = r.ModeEstimate(x=mx, cov=mP)
        stationary = r.ModeEstimate(x=mx[:2], cov=[row[:2] for row in mP[:2]])
        return r.BallEstimate(frame=tick.frame, mode="stationary", weight=0.0, x_mm=0.0, y_mm=0.0,
                              vx_mm_s=0.0, vy_mm_s=0.0, cov=stationary.cov, moving=moving,
                              stationary=stationary, seen=False,
                              frames_since_seen=st.frames_since_seen, field_x_mm=float(px),
                              field_y_mm=float(py), valid=False)
    moving = r.ModeEstimate(x=st.moving.x.tolist(), cov=st.moving.P.tolist())
    stationary = r.ModeEstimate(x=st.stationary.x.tolist(), cov=st.stationary.P.tolist())
    if st.mode == "moving":
        x, y, vx, vy = moving.x
        cov = moving.cov
    else:
        (x, y), vx, vy = stationary.x, 0.0, 0.0
        cov = stationary.cov
    fx, fy = to_field(x, y, px, py, pth)
    return r.BallEstimate(frame=tick.frame, mode=st.mode, weight=float(w), x_mm=x, y_mm=y,
                          vx_mm_s=vx, vy_mm_s=vy, cov=cov, moving=moving, stationary=stationary,
                          seen=st.frames_since_seen == 0, frames_since_seen=st.frames_since_seen,
                          field_x_mm=float(fx), field_y_mm=float(fy),
                          valid=True)
