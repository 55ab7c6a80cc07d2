"""The models both ball filters share (report chapter 3): the moving mode's process model
(constant velocity with linear deceleration and/or friction), the polar observation and its
propagated noise (§3.2.1, §3.2.4's blur), odometry compensation (§3.2.3), head-motion
inflation (§3.2.4), the linear measurement update, and one tick's inputs as the filters use
them (dt, the changes in odometry and head angles, whether the robot is unstable).

Used by ``filters.ball`` (the report's dual mode with the w rule) and ``filters.imm`` (the
interacting multiple model filter); docs/filters.md has the equations.
"""

from __future__ import annotations

import math
from typing import Optional

import msgspec
import numpy as np

from filters.config import FilterConfig
from replay.core import records as r
from replay.core.geometry import polar_to_xy, to_robot
from replay.core.tick import Tick

# ---------------------------------------------------------------- process models (batched over sigma points)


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


def observation(vision: r.VisionBall, head_speed: float, cfg: FilterConfig, extra_sd_frac: float = 0.0):
    """(z, R) from a detection, or None if it is unusable. §3.2.1 with §3.2.4's blur;
    ``extra_sd_frac`` x distance is added to the distance sigma (an unstable robot's)."""
    d, h = vision.distance_mm, vision.heading_rad
    if d is None or h is None or not (math.isfinite(d) and math.isfinite(h)):
        return None
    if not 0.0 < d <= cfg.max_obs_distance_mm:
        return None
    sd = (cfg.sigma_d_frac + extra_sd_frac) * d + cfg.sigma_d_mm
    sh = cfg.sigma_h_rad + (cfg.head_blur_s * head_speed if cfg.head_compensation else 0.0)
    xx, xy, yy = polar_cov3(d, h, sd, sh)
    floor = cfg.r_floor_mm2
    return np.array(polar_to_xy(d, h)), np.array([[xx + floor, xy], [xy, yy + floor]])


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


class TickInputs(msgspec.Struct, frozen=True):
    """One tick's inputs as both filters use them."""

    dt: float                                  # seconds since the previous tick, clamped to [0, max_dt_s]
    odometry: Optional[r.Odometry]             # the odometry now held (sample and hold; non-finite ignored)
    head: Optional[r.HeadAngles]               # the head angles now held
    dodo: Optional[tuple[float, float, float]]  # change in odometry since the last tick (None: none)
    dhead: Optional[tuple[float, float]]       # change in head yaw, pitch (None: none, or compensation off)
    head_speed: float                          # |(dyaw, dpitch)| / dt, rad/s
    unstable: bool                             # fallen, getting up or diving (unstable_stances)
    obs: Optional[tuple[np.ndarray, np.ndarray]]   # (z, R) of a usable detection
    rejected: bool                             # a detection that was unusable (non-finite, too far)


def chosen(mode: str, moving: r.ModeEstimate, stationary: r.ModeEstimate) -> tuple:
    """The output's (x, y, vx, vy, cov) from the reported mode: the stationary one has no velocity."""
    if mode == "moving":
        x, y, vx, vy = moving.x
        return x, y, vx, vy, moving.cov
    (x, y), vx, vy = stationary.x, 0.0, 0.0
    return x, y, vx, vy, stationary.cov


def tick_inputs(tick: Tick, prev_time_ns: int, prev_odometry: Optional[r.Odometry],
                prev_head: Optional[r.HeadAngles], cfg: FilterConfig) -> TickInputs:
    dt = min(max((tick.time_ns - prev_time_ns) * 1e-9, 0.0), cfg.max_dt_s)
    # sample and hold; a non-finite reading is ignored (it would poison every later difference)
    head, odo_now = prev_head, prev_odometry
    if tick.head is not None and math.isfinite(tick.head.yaw_rad + tick.head.pitch_rad):
        head = tick.head
    o = tick.odometry
    if o is not None and math.isfinite(o.forward_mm + o.left_mm + o.turn_rad):
        odo_now = o
    dhead, head_speed = None, 0.0
    if head is not None and prev_head is not None:
        dyaw, dpitch = head.yaw_rad - prev_head.yaw_rad, head.pitch_rad - prev_head.pitch_rad
        if dt > 0.0:
            head_speed = math.hypot(dyaw, dpitch) / dt
        if cfg.head_compensation and (dyaw or dpitch):
            dhead = (dyaw, dpitch)
    dodo = None
    if cfg.odometry_compensation and odo_now is not None and prev_odometry is not None:
        p = prev_odometry
        delta = (odo_now.forward_mm - p.forward_mm, odo_now.left_mm - p.left_mm, odo_now.turn_rad - p.turn_rad)
        if any(delta):
            dodo = delta
    # fallen, getting up or diving: the camera is low and tilted, so the distance is biased, and
    # odometry slips. The detection is used with a distance sigma widened by unstable_sd_frac,
    # or not at all when that is 0 (docs/filters.md, "Unstable stances")
    unstable = tick.motion is not None and tick.motion.stance in cfg.stances_unstable()
    use = tick.vision.seen and (not unstable or cfg.unstable_sd_frac > 0.0)
    obs = observation(tick.vision, head_speed, cfg, cfg.unstable_sd_frac if unstable else 0.0) if use else None
    rejected = use and obs is None
    return TickInputs(dt, odo_now, head, dodo, dhead, head_speed, unstable, obs, rejected)


def process_noise(n: int, dt: float, cfg: FilterConfig, extra: float = 0.0) -> np.ndarray:
    """Q of the moving mode (n = 4: white-noise acceleration, q_acc_mm2_s3) or the stationary
    mode (n = 2: a position random walk, q_stat_mm2_s), plus ``extra`` mm^2 on the position."""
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
    return Q


def add_head_noise(Q: np.ndarray, px: float, py: float, dhead, cfg: FilterConfig) -> None:
    """Add §3.2.4's head-motion covariance at (px, py) to Q's position block, in place."""
    if dhead is None:
        return
    xx, xy, yy = head_inflation(px, py, dhead[0], dhead[1], cfg)
    Q[0, 0] += xx
    Q[0, 1] += xy
    Q[1, 0] += xy
    Q[1, 1] += yy


def mahalanobis2(y0: float, y1: float, a: float, b: float, d: float) -> float:
    """y^T S^-1 y for S = [[a, b], [b, d]] (inf when S is not positive definite)."""
    det = a * d - b * b
    return (d * y0 * y0 - 2.0 * b * y0 * y1 + a * y1 * y1) / det if det > 0.0 else math.inf


def mode_weight(x: np.ndarray, P: np.ndarray) -> float:
    """§3.2.2: w = v^T Sigma_v^-1 v from the moving mode's velocity and its 2x2 covariance."""
    return mode_weight_of(float(x[2]), float(x[3]), float(P[2, 2]), float(P[2, 3]), float(P[3, 3]))


def mode_weight_of(vx: float, vy: float, a: float, b: float, d: float) -> float:
    """``mode_weight`` of the velocity (vx, vy) with covariance [[a, b], [b, d]]."""
    det = a * d - b * b
    if not det > 0.0:
        return 0.0
    w = (d * vx * vx - 2.0 * b * vx * vy + a * vy * vy) / det
    return w if math.isfinite(w) and w > 0.0 else 0.0


def placed_ball(tick: Tick, prev_game: Optional[str], cfg: FilterConfig) -> Optional[tuple[np.ndarray, np.ndarray]]:
    """Kick-off (ours, ``kickoff_placement``): when the game enters "set" in a normal phase,
    the referee has put the ball on the centre mark (SPL rules: every kick-off, after each
    goal too). Returns (z, R) in the robot frame through ``tick.pose``, R the pose covariance
    carried through ``to_robot`` plus ``placement_sd_mm``^2; None otherwise (no pose, no
    change of state, another phase)."""
    g, pose = tick.game, tick.pose
    if not cfg.kickoff_placement or g is None or g.state != "set" or g.phase != "normal" or prev_game == "set":
        return None
    if pose is None:
        return None
    C = np.asarray(pose.cov, dtype=float)
    th = pose.theta_rad
    if C.shape != (3, 3) or not (np.isfinite(C).all() and math.isfinite(pose.x_mm + pose.y_mm + th)):
        return None
    x, y = to_robot(0.0, 0.0, pose.x_mm, pose.y_mm, th)
    c, s = math.cos(th), math.sin(th)
    # d(robot-frame point)/d(pose x, y) = -R(-theta); d/d(theta) = (y, -x)
    G = np.array([[-c, -s, y], [s, -c, -x]])
    R = G @ C @ G.T + np.eye(2) * cfg.placement_sd_mm ** 2
    return np.array([x, y]), 0.5 * (R + R.T)

