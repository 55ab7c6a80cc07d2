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

import functools
import math
from typing import Optional

import msgspec
import numpy as np

from filters import ukf
from filters.config import FilterConfig
from filters.models import (  # noqa: F401 - re-exported: the models' public home was this module
    add_head_noise,
    chosen,
    fx_moving,
    head_inflation,
    hx_position,
    linear_update,
    mahalanobis2,
    mode_weight,
    observation,
    odometry_transform,
    placed_ball,
    polar_cov,
    polar_cov3,
    process_noise,
    tick_inputs,
)
from replay.core import records as r
from replay.core.geometry import to_field
from replay.core.tick import Tick


class ModeState(msgspec.Struct, frozen=True):
    """One mode's mean and covariance (read-only arrays) and its run of gate outliers.

    ``cand``/``cand_P``: the last outlier (robot frame, carried through odometry, its covariance
    growing by ``outlier_agree_speed_mm_s``), which the next outlier must agree with to extend
    the run; ``None`` when there is no run. ``cand_age_s`` and ``cand_grow_mm2``: its age and
    the variance that growth added (``reinit_velocity`` takes them back out).
    """

    x: np.ndarray
    P: np.ndarray
    outliers: int = 0
    cand: Optional[np.ndarray] = None
    cand_P: Optional[np.ndarray] = None
    cand_age_s: float = 0.0                    # seconds since the held outlier
    cand_grow_mm2: float = 0.0                 # variance cand_P gained for the agreement test


# what _measure did with a detection
ACCEPTED, OUTLIER, REINIT = "accepted", "outlier", "reinit"


class BallState(msgspec.Struct, frozen=True):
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
    roll: Optional["RollOut"] = None           # unseen_hold: where the moving ball stops if it only rolls
    game: Optional[str] = None                 # the game state last seen (kickoff_placement)


class RollOut(msgspec.Struct, frozen=True):
    """The moving mode's ball as last seen, rolled out under the deceleration alone (unseen_hold).

    ``stop_at``: where it comes to rest (robot frame, carried through odometry); it has
    stopped once ``speed_mm_s - decel_mm_s2 * unseen_s`` is under ``stopped_mm_s``. The mode
    follows this rather than the moving mode's mean velocity, which decays far slower while
    unseen: its grown covariance meets the clamp (a ball stops rather than reverses).
    """

    speed_mm_s: float
    unseen_s: float
    stop_at: np.ndarray

    def stopped(self, cfg: FilterConfig) -> bool:
        return self.speed_mm_s - cfg.decel_mm_s2 * self.unseen_s < cfg.stopped_mm_s


def _roll_out(roll: Optional[RollOut], mov: ModeState, used: bool, dt: float, odo,
              cfg: FilterConfig) -> Optional[RollOut]:
    """The roll-out after this tick: restarted at the moving mode when it used a detection,
    else aged by dt and carried through odometry."""
    if used:
        x = mov.x
        s = math.hypot(float(x[2]), float(x[3]))
        reach = s / (2.0 * cfg.decel_mm_s2) if cfg.decel_mm_s2 > 0.0 else 0.0   # v t - a t^2 / 2 at t = s / a
        return RollOut(s, 0.0, _frozen(np.array([x[0] + x[2] * reach, x[1] + x[3] * reach])))
    if roll is None:
        return None
    p = roll.stop_at
    if odo is not None:
        p = _frozen(odometry_transform(p, np.zeros((2, 2)), *odo, cfg)[0])
    return RollOut(roll.speed_mm_s, roll.unseen_s + dt, p)


def _frozen(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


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
    Q = process_noise(n, dt, cfg, extra)
    if odo is not None:
        x, P, Qo = odometry_transform(x, P, *odo, cfg)
        Q += Qo
    add_head_noise(Q, float(x[0]), float(x[1]), head, cfg)
    if n == 4:                                  # nonlinear (deceleration stops the ball): UKF
        wm, wc, c = ukf.merwe_weights(4, cfg.ukf_alpha, cfg.ukf_beta, cfg.ukf_kappa)
        x, P, rep = ukf.predict(x, P, Q, fx_moving, dt, wm, wc, c,
                                friction_per_s=cfg.friction_per_s, decel_mm_s2=cfg.decel_mm_s2)
    else:                                       # identity: the unscented transform is exact
        P, rep = P + Q, 0
    if not _finite(x, P):
        return m, rep + 1                       # keep the last sound state
    cand, cand_P, age, grow = m.cand, m.cand_P, m.cand_age_s, m.cand_grow_mm2
    if cand is not None:
        cand, cand_P, g = _carry_candidate(cand, cand_P, dt, odo, cfg)
        age, grow = age + dt, grow + g
    return ModeState(_frozen(x), _frozen(P), m.outliers, cand, cand_P, age, grow), rep


def _carry_candidate(c: np.ndarray, cP: np.ndarray, dt: float, odo, cfg: FilterConfig):
    """The held outlier through odometry; it may have moved ``outlier_agree_speed_mm_s * dt``
    (returned: the variance that adds)."""
    Q = np.zeros((2, 2))
    if odo is not None:
        c, cP, Q = odometry_transform(c, cP, *odo, cfg)
    g = (cfg.outlier_agree_speed_mm_s * dt) ** 2
    Q[0, 0] += g
    Q[1, 1] += g
    cP = cP + Q
    if not _finite(c, cP):
        return None, None, 0.0
    return _frozen(c), _frozen(cP), g


_mahalanobis2 = mahalanobis2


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
    agrees = _agrees(m, z, R, cfg)
    run = m.outliers + 1 if agrees else 1
    if run >= cfg.gate_reinit_frames:
        if cfg.reinit_velocity and agrees and m.x.shape[0] == 4 and m.cand_age_s > 0.0:
            return _init_two_point(m, z, R, cfg), REINIT
        return _init_mode(m.x.shape[0], z, R, cfg), REINIT
    return ModeState(m.x, m.P, run, _frozen(z.copy()), _frozen(R.copy())), OUTLIER


def _init_two_point(m: ModeState, z: np.ndarray, R: np.ndarray, cfg: FilterConfig) -> ModeState:
    """The moving mode re-initialised from the last two agreeing outliers, the Kalman way: the
    held outlier with the prior velocity, carried ``cand_age_s`` at constant velocity, then
    updated with this detection. The velocity it gets is the two-point one, shrunk by its
    significance (a kicked ball that left the gate is moving, not stationary; a noisy pair
    far away stays near v = 0)."""
    dt = m.cand_age_s
    Rc = np.asarray(m.cand_P) - np.eye(2) * m.cand_grow_mm2      # the held outlier's own noise
    x = np.array([m.cand[0], m.cand[1], 0.0, 0.0])
    P = np.zeros((4, 4))
    P[:2, :2] = Rc
    P[2, 2] = P[3, 3] = cfg.init_vel_var_mm2_s2
    F = np.eye(4)
    F[0, 2] = F[1, 3] = dt
    x, P = F @ x, F @ P @ F.T
    xn, Pn = linear_update(x, P, z, P[:2, :2] + R)
    if not (_finite(xn, Pn) and ukf.is_pd(Pn)):
        return _init_mode(4, z, R, cfg)
    return ModeState(_frozen(xn), _frozen(0.5 * (Pn + Pn.T)))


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
    return ModeState(_frozen(x), _frozen(P), m.outliers, m.cand, m.cand_P, m.cand_age_s, m.cand_grow_mm2)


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


@functools.cache
def _imm_step():
    """filters.imm.imm_step, imported at the first IMM tick: not at the top, so the dual-mode
    presets load no compiled kernels, and not by an import statement in ``ball_step``, which
    was ~0.5 us of every tick (timeit on the host of docs/performance.md's "Ninth pass"; the
    cached call ~0.02 us)."""
    from filters.imm import imm_step
    return imm_step


def ball_step(state: Optional[BallState], tick: Tick, cfg: FilterConfig) -> tuple[BallState, r.BallEstimate]:
    if cfg.model == "imm":      # the same inputs, another filter (docs/filters.md)
        return _imm_step()(state, tick, cfg)
    now = tick.time_ns
    prev = state if state is not None else BallState(time_ns=now, mode_since_ns=now)
    inp = tick_inputs(tick, prev.time_ns, prev.odometry, prev.head, cfg)
    dt, head, odo_now, dhead, dodo, obs = inp.dt, inp.head, inp.odometry, inp.dhead, inp.dodo, inp.obs
    extra = cfg.unstable_var_mm2_s * dt if inp.unstable else 0.0
    rejected = prev.rejected + (1 if inp.rejected else 0)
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
        placed = placed_ball(tick, prev.game, cfg)
        if placed is not None:                  # kick-off: the referee put the ball on the centre mark
            mov, sta, alt = _init_mode(4, *placed, cfg), _init_mode(2, *placed, cfg), None
            mode, since = "stationary", now
        if obs is not None:
            # lost and found: after a long unseen stretch the velocity is forgotten and a
            # detection outside a mode's gate re-initialises it at once
            lost = prev.frames_since_seen >= cfg.lost_reinit_frames
            if lost and not (cfg.unseen_hold and mode == "moving"):   # a rolling ball keeps its velocity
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
            if out_m == REINIT:                 # v = 0 with a large variance: a stationary estimate;
                alt = None                      # with a two-point velocity, whatever w says at once
                moving_now = cfg.reinit_velocity and mode_weight(mov.x, mov.P) > cfg.mode_threshold
                mode, since = ("moving" if moving_now else "stationary"), now

    valid = mov is not None
    w = mode_weight(mov.x, mov.P) if valid else 0.0
    held = alt is not None and mode == "stationary"
    evidence = ACCEPTED in (out_m, out_s) or REINIT in (out_m, out_s)
    roll = _roll_out(prev.roll, mov, out_m in (ACCEPTED, REINIT), dt, dodo, cfg) if valid and cfg.unseen_hold else None
    if valid and cfg.unseen_hold and not evidence:
        # unseen (or gated out) is not evidence of stopping: the w rule waits for a detection;
        # the one transition is the ball rolling out under the deceleration (RollOut)
        if mode == "moving" and roll is not None and roll.stopped(cfg):
            mode, since = "stationary", now
            sta = ModeState(roll.stop_at, _frozen(mov.P[:2, :2].copy()), sta.outliers, sta.cand,
                            sta.cand_P, sta.cand_age_s, sta.cand_grow_mm2)
    elif valid and not held:                    # no switch on an unconfirmed outlier, but on its
        mode, since = _mode(mode, since, now, max(w, prev.pending_w) if confirmed else w, cfg)  # confirmation
    # "seen": the reported mode used this tick's detection (updated or re-initialised at it)
    used = out_m if mode == "moving" else out_s
    seen = used in (ACCEPTED, REINIT)
    gated = obs is not None and not seen
    fss = 0 if seen else prev.frames_since_seen + 1

    new_state = BallState(now, odo_now, head, mov, sta, mode, since, fss, rejected, repairs,
                          prev.gated + (1 if gated else 0), gated, alt,
                          (prev.pending_w if obs is None else w) if held else 0.0, roll,
                          tick.game.state if tick.game is not None else prev.game)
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
    x, y, vx, vy, cov = chosen(st.mode, moving, stationary)
    fx, fy = to_field(x, y, px, py, pth)
    return r.BallEstimate(frame=tick.frame, mode=st.mode, weight=float(w), x_mm=x, y_mm=y,
                          vx_mm_s=vx, vy_mm_s=vy, cov=cov, moving=moving, stationary=stationary,
                          seen=st.frames_since_seen == 0, frames_since_seen=st.frames_since_seen,
                          field_x_mm=float(fx), field_y_mm=float(fy),
                          valid=True)
