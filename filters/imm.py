"""An Interacting Multiple Model filter over the report's two ball models (ours; the ``imm``
preset). docs/filters.md, "The IMM", has the equations and the measurements behind it.

The two models are the report's (§3.2.2), written in one 4-D state (x, y, vx, vy), robot
frame, so that they can be mixed:

* **moving**: constant velocity with the linear rolling deceleration (``fx_moving``, a UKF
  time update) and white-noise acceleration, as in ``filters.ball``;
* **stationary**: the position holds (a random walk ``q_stat_mm2_s``) and the velocity is 0.
  Its velocity *covariance* is not 0 but ``imm_kick_sd_mm_s``^2: the velocity the ball would
  have if it had just been kicked. It never moves the stationary model's position, but mixing
  hands it to the moving model, which can therefore pick up a kick at once.

Per tick: the mode probabilities mu = (P(moving), P(stationary)) go through a Markov chain
whose rates are per second (``imm_kick_rate_per_s``, ``imm_stop_rate_per_s``; so a dropped
frame changes nothing); the models are mixed (each starts from the mixture of both,
weighted by the mixing probabilities); odometry (§3.2.3, exact, plus its noise) and head
motion (§3.2.4) act on both; each model predicts; a detection updates both (a linear
update: h(x) = (x, y)) and reweights mu by each model's likelihood N(y; 0, S). With no
detection mu follows the Markov chain alone: being unseen is not evidence of stopping, and
the reported mode changes only through that transition model. The reported mode is the more
probable one; its probability is ``BallEstimate.mode_probability``.

Lost and found, as in ``filters.ball`` but with the IMM's own rules: a detection outside
every model's gate is an outlier. The gate (``_inside``) weighs the ball's likelihood against
the false positives' density, so that a long-unseen ball's grown covariance cannot swallow a
false positive; ``gate_reinit_frames`` consecutive agreeing outliers then re-initialise (a ball moved
while unseen, passing close or behind the robot: found again within those frames), with the
velocity of the last two (a kicked ball that left the gate is moving, not stationary). A change
of game state (the ball is placed) re-initialises at the first detection outside the gates.
While unseen, the moving -> stationary rate follows the rolling-out time (``rolling_speed``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Optional

import numpy as np

from filters import ukf
from filters.config import FilterConfig
from filters.models import (
    add_head_noise,
    chosen,
    fx_moving,
    linear_update,
    mahalanobis2,
    mode_weight,
    odometry_transform,
    placed_ball,
    process_noise,
    tick_inputs,
)
from replay.core import records as r
from replay.core.geometry import to_field
from replay.core.tick import Tick

MOVING, STATIONARY = 0, 1
_LOG_2PI = math.log(2.0 * math.pi)


def _ro(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


@dataclass(frozen=True)
class ImmState:
    time_ns: int
    odometry: Optional[r.Odometry] = None
    head: Optional[r.HeadAngles] = None
    x: Optional[tuple[np.ndarray, np.ndarray]] = None     # (moving, stationary), 4-vectors; None until a detection
    P: Optional[tuple[np.ndarray, np.ndarray]] = None     # 4x4 each
    mu: tuple[float, float] = (0.0, 1.0)                  # P(moving), P(stationary)
    mode: str = "stationary"
    frames_since_seen: int = 0
    outliers: int = 0                                     # the current run of agreeing outliers
    cand: Optional[np.ndarray] = None                     # the last outlier (robot frame, carried through odometry)
    cand_P: Optional[np.ndarray] = None
    cand_dt: float = 0.0                                  # seconds since the last outlier
    tentative: bool = False                               # re-initialised at one detection, not yet confirmed
    game: Optional[str] = None                            # the game state last seen (a change re-places the ball)
    replaced: bool = False                                # the ball may have been placed since the last used detection
    unseen_s: float = 0.0                                 # seconds since a detection was used
    seen_speed_mm_s: float = 0.0                          # the moving model's speed after that detection
    rejected: int = 0
    repairs: int = 0
    gated: int = 0


def rolling_speed(st: ImmState, cfg: FilterConfig) -> float:
    """The speed the moving model's ball has now if it has only rolled since it was last seen:
    the speed then, less the rolling deceleration over the time unseen. The moving model's own
    mean velocity is not used for this: with its covariance grown while unseen, the clamped
    deceleration (a ball stops rather than reverses) makes its mean decay far slower."""
    return _rolled(st.seen_speed_mm_s, st.unseen_s, cfg)


def _rolled(seen_speed_mm_s: float, unseen_s: float, cfg: FilterConfig) -> float:
    return max(0.0, seen_speed_mm_s - cfg.decel_mm_s2 * unseen_s)


def _transitions(dt: float, cfg: FilterConfig, speed: float, own_kick: bool = False) -> np.ndarray:
    """Pi[i, j] = P(model j now | model i before) over dt seconds. The moving -> stationary
    rate depends on the moving model's speed: a ball that has rolled out (under
    ``stopped_mm_s``) stops at ``imm_stopped_rate_per_s``, a rolling one only when something
    stops it (``imm_stop_rate_per_s``). This is the transition model the mode follows while
    the ball is unseen.

    The chain is the exact solution of the two-state continuous-time chain with those rates
    (a: stop, b: kick): Pi(dt) = E + exp(-(a + b) dt) (I - E), E's rows the equilibrium
    (b, a) / (a + b); so Pi(dt1) Pi(dt2) = Pi(dt1 + dt2) and a dropped frame changes nothing."""
    a = cfg.imm_stopped_rate_per_s if speed < cfg.stopped_mm_s else cfg.imm_stop_rate_per_s
    b = cfg.imm_own_kick_rate_per_s if own_kick else cfg.imm_kick_rate_per_s
    pm, ps = b / (a + b), a / (a + b)
    e = math.exp(-(a + b) * dt)
    return np.array([[pm + ps * e, ps * (1.0 - e)], [pm * (1.0 - e), ps + pm * e]])


def _init(z: np.ndarray, R: np.ndarray, cfg: FilterConfig, v: Optional[np.ndarray] = None,
          Pv: Optional[np.ndarray] = None) -> tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """Both models at a detection: the moving one with velocity ``v`` (default 0, prior
    variance), the stationary one at rest with its kick covariance."""
    k2 = cfg.imm_kick_sd_mm_s ** 2
    xm = np.array([z[0], z[1], 0.0, 0.0]) if v is None else np.array([z[0], z[1], v[0], v[1]])
    Pm = np.zeros((4, 4))
    Pm[:2, :2] = R
    if Pv is None:
        Pm[2, 2] = Pm[3, 3] = cfg.init_vel_var_mm2_s2
    else:
        Pm[2:, 2:] = Pv
    xs = np.array([z[0], z[1], 0.0, 0.0])
    Ps = np.zeros((4, 4))
    Ps[:2, :2] = R
    Ps[2, 2] = Ps[3, 3] = k2
    return (xm, xs), (Pm, Ps)


def _mix(x, P, mu, Pi) -> tuple[list[np.ndarray], list[np.ndarray], np.ndarray]:
    """The mixed starting point of each model, and the predicted probabilities c.

    Both models at once: W[i, j] = Pi_ij mu_i / c_j (the identity column where c_j = 0),
    m_j = sum_i W_ij x_i, P0_j = sum_i W_ij (P_i + (x_i - m_j)(x_i - m_j)^T)."""
    mu = np.asarray(mu)
    c = Pi.T @ mu                                        # c_j = sum_i Pi_ij mu_i
    if c[0] > 0.0 and c[1] > 0.0:
        W = Pi * mu[:, None] / c
    else:
        W = Pi * mu[:, None]
        for j in range(2):
            if c[j] > 0.0:
                W[:, j] /= c[j]
            else:
                W[:, j] = (1.0, 0.0) if j == 0 else (0.0, 1.0)
    X, Ps = np.stack(x), np.stack(P)                     # (i, 4), (i, 4, 4)
    M = W.T @ X                                          # (j, 4)
    D = X[None, :, :] - M[:, None, :]                    # (j, i, 4)
    WT = W.T
    S = (WT @ Ps.reshape(2, 16)).reshape(2, 4, 4) + (D.transpose(0, 2, 1) * WT[:, None, :]) @ D
    S = 0.5 * (S + S.transpose(0, 2, 1))
    return [M[0], M[1]], [S[0], S[1]], c


def _predict(x0, P0, inp, cfg: FilterConfig) -> tuple[list[np.ndarray], list[np.ndarray], int]:
    dt = inp.dt
    extra = cfg.unstable_var_mm2_s * dt if inp.unstable else 0.0
    xs, Ps, repairs = [], [], 0
    for j in range(2):
        x, P = x0[j], P0[j]
        Q = process_noise(4, dt, cfg, extra) if j == MOVING else np.zeros((4, 4))
        if j == STATIONARY:
            q = cfg.q_stat_mm2_s * dt + extra
            Q[0, 0] = Q[1, 1] = q
        if inp.dodo is not None:
            x, P, Qo = odometry_transform(x, P, *inp.dodo, cfg)
            Q = Q + Qo
        add_head_noise(Q, float(x[0]), float(x[1]), inp.dhead, cfg)
        if j == MOVING:
            wm, wc, c = ukf.merwe_weights(4, cfg.ukf_alpha, cfg.ukf_beta, cfg.ukf_kappa)
            x, P, rep = ukf.predict(x, P, Q, fx_moving, dt, wm, wc, c, friction_per_s=cfg.friction_per_s,
                                    decel_mm_s2=cfg.decel_mm_s2)
            repairs += rep
        else:                                            # position holds, velocity 0, its kick covariance kept
            k2 = cfg.imm_kick_sd_mm_s ** 2
            Pn = np.zeros((4, 4))
            Pn[:2, :2] = P[:2, :2] + Q[:2, :2]
            Pn[2, 2] = Pn[3, 3] = k2
            x, P = np.array([x[0], x[1], 0.0, 0.0]), Pn
        xs.append(x)
        Ps.append(P)
    return xs, Ps, repairs


def _likelihood(y: np.ndarray, S: np.ndarray) -> tuple[float, float]:
    """(squared Mahalanobis distance, log N(y; 0, S)) for a 2-D innovation."""
    a, b, d = float(S[0, 0]), float(S[0, 1]), float(S[1, 1])
    m2 = mahalanobis2(float(y[0]), float(y[1]), a, b, d)
    det = a * d - b * b
    if not (det > 0.0 and math.isfinite(m2)):
        return math.inf, -math.inf
    return m2, -0.5 * (m2 + math.log(det)) - _LOG_2PI


def _inside(fits: list[tuple[float, float]], mu, cfg: FilterConfig) -> bool:
    """The gate: within ``gate_chi2`` of a model, and more likely the ball than a false
    positive. The false positives' density ``imm_clutter_per_m2`` is flat; the ball's is the
    mixture sum_j mu_j N(y_j; 0, S_j), so the wider S (a ball unseen for long) the closer a
    detection must be (at sd 50 mm the chi-square gate decides, at sd 900 mm a detection beyond
    ~3.5 sd is a false positive), and an improbable model with a huge S (the moving model of a
    still ball unseen for seconds) cannot catch one (docs/filters.md)."""
    if not any(m2 <= cfg.gate_chi2 for m2, _ in fits):
        return False
    logs = [math.log(max(m, 1e-300)) + ln for m, (_, ln) in zip(mu, fits)]
    top = max(logs)
    if not math.isfinite(top):
        return False
    log_ball = top + math.log(sum(math.exp(v - top) for v in logs))
    return log_ball >= math.log(cfg.imm_clutter_per_m2) + math.log(1e-6)     # per mm^2


def _carry(c: np.ndarray, cP: np.ndarray, inp, cfg: FilterConfig) -> tuple[np.ndarray, np.ndarray]:
    Q = np.zeros((2, 2))
    if inp.dodo is not None:
        c, cP, Q = odometry_transform(c, cP, *inp.dodo, cfg)
    g = (cfg.outlier_agree_speed_mm_s * inp.dt) ** 2
    return c, cP + Q + np.eye(2) * g


def imm_step(state: Optional[ImmState], tick: Tick, cfg: FilterConfig) -> tuple[ImmState, r.BallEstimate]:
    now = tick.time_ns
    prev = state if state is not None else ImmState(time_ns=now)
    inp = tick_inputs(tick, prev.time_ns, prev.odometry, prev.head, cfg)
    rejected = prev.rejected + (1 if inp.rejected else 0)
    repairs, gated = prev.repairs, prev.gated
    x, P, mu = prev.x, prev.P, prev.mu
    cand, cand_P, cand_dt, outliers = prev.cand, prev.cand_P, prev.cand_dt + inp.dt, prev.outliers
    used, tentative = False, prev.tentative
    game = tick.game.state if tick.game is not None else prev.game
    # a change into a state where the referee places the ball (not the whistle to play on)
    replaced = prev.replaced or (prev.game is not None and game != prev.game and game != "playing")
    obs = inp.obs

    if x is None:
        if obs is not None:
            x, P = _init(*obs, cfg)
            mu, used = (0.1, 0.9), True
    else:
        if inp.dt > 0.0 or inp.dodo is not None or inp.dhead is not None:
            speed = _rolled(prev.seen_speed_mm_s, prev.unseen_s + inp.dt, cfg)
            own_kick = (tick.motion is not None and tick.motion.stance == "kick"
                        and math.hypot(float(x[STATIONARY][0]), float(x[STATIONARY][1])) < cfg.imm_own_kick_reach_mm)
            x0, P0, c = _mix(x, P, mu, _transitions(inp.dt, cfg, speed, own_kick))
            xp, Pp, rep = _predict(x0, P0, inp, cfg)
            repairs += rep
            if math.isfinite(float(xp[0].sum()) + float(xp[1].sum()) + float(Pp[0].sum()) + float(Pp[1].sum())):
                x, P, mu = tuple(xp), tuple(Pp), (float(c[0]), float(c[1]))
            else:
                repairs += 1                              # keep the last sound state
            if cand is not None:
                cand, cand_P = _carry(cand, cand_P, inp, cfg)
        placed = placed_ball(tick, prev.game, cfg)
        if placed is not None:                            # kick-off: the ball is on the centre mark
            x, P = _init(*placed, cfg)
            mu, outliers, cand, cand_P, tentative = (0.1, 0.9), 0, None, None, False
            prev = replace(prev, unseen_s=0.0, seen_speed_mm_s=0.0)      # at rest on the mark
            replaced = False                                             # and placed: nothing to find
        if obs is not None:
            z, R = obs
            S = [P[j][:2, :2] + R for j in range(2)]          # each model's innovation covariance
            fits = [_likelihood(z - x[j][:2], S[j]) for j in range(2)]
            if _inside(fits, mu, cfg):
                post_x, post_P = [], []
                for j in range(2):
                    Sj = S[j]
                    if not float(Sj[0, 0]) * float(Sj[1, 1]) - float(Sj[0, 1]) ** 2 > 0.0:
                        # S singular to working precision (a tiny r_floor_mm2): this model has no
                        # likelihood, and a Kalman update through S would divide by 0
                        post_x.append(x[j])
                        post_P.append(P[j])
                        continue
                    xn, Pn = linear_update(x[j], P[j], z, Sj)
                    if not ukf.is_pd(Pn):
                        Pn, repairs = ukf.repair_psd(Pn), repairs + 1
                    post_x.append(xn)
                    post_P.append(Pn)
                logs = [math.log(max(m, 1e-300)) + f[1] for m, f in zip(mu, fits)]
                top = max(logs)
                if math.isfinite(top):
                    e = [math.exp(v - top) for v in logs]
                    mu = (e[0] / (e[0] + e[1]), e[1] / (e[0] + e[1]))
                x, P, used = tuple(post_x), tuple(post_P), True
                outliers, cand, cand_P, tentative = 0, None, None, False
            elif prev.tentative or replaced:
                # the game state changed (the ball is placed for a kick-off, a free kick, after a
                # penalty): found at once. Tentatively: if the next detection does not fit
                # either, this one was the false positive, and the next re-initialises again
                x, P = _init(z, R, cfg)
                mu, used, outliers, cand, cand_P, tentative = (0.5, 0.5), True, 0, None, None, True
            else:                                         # an outlier: one, or the start of a kick
                agrees = cand is not None and mahalanobis2(
                    float(z[0] - cand[0]), float(z[1] - cand[1]), float(cand_P[0, 0] + R[0, 0]),
                    float(cand_P[0, 1] + R[0, 1]), float(cand_P[1, 1] + R[1, 1])) <= cfg.gate_chi2
                run = outliers + 1 if agrees else 1
                if run >= cfg.gate_reinit_frames and agrees and cand_dt > 0.0:
                    # the last two outliers give a velocity; whether it is "moving" depends on
                    # how significant that velocity is against its own (large) uncertainty
                    v, Pv = (z - cand) / cand_dt, (R + cand_P) / (cand_dt * cand_dt)
                    x, P = _init(z, R, cfg, v, Pv)
                    w = mahalanobis2(float(v[0]), float(v[1]), float(Pv[0, 0]), float(Pv[0, 1]), float(Pv[1, 1]))
                    pm = min(max(1.0 - math.exp(-0.5 * w), 0.1), 0.9)
                    mu, used, outliers, cand, cand_P, tentative = (pm, 1.0 - pm), True, 0, None, None, False
                else:
                    outliers, cand, cand_P, gated = run, z.copy(), R.copy(), gated + 1
                    cand_dt = 0.0
            if used:
                cand_dt = 0.0

    valid = x is not None
    mode = ("moving" if mu[MOVING] > cfg.imm_moving_above else "stationary") if valid else "stationary"
    fss = 0 if used else prev.frames_since_seen + 1
    unseen_s = 0.0 if used else prev.unseen_s + inp.dt
    seen_speed = math.hypot(float(x[MOVING][2]), float(x[MOVING][3])) if used else prev.seen_speed_mm_s
    replaced = replaced and not used
    new = ImmState(now, inp.odometry, inp.head,
                   (_ro(np.array(x[0])), _ro(np.array(x[1]))) if valid else None,
                   (_ro(np.array(P[0])), _ro(np.array(P[1]))) if valid else None,
                   (float(mu[0]), float(mu[1])), mode, fss, outliers,
                   _ro(cand) if cand is not None else None, _ro(cand_P) if cand_P is not None else None,
                   cand_dt, tentative, game, replaced, unseen_s, seen_speed, rejected, repairs, gated)
    return new, estimate(tick, new, cfg)


def estimate(tick: Tick, st: ImmState, cfg: Optional[FilterConfig] = None) -> r.BallEstimate:
    """The output record: the more probable model's state, both models, P(moving)."""
    pose = tick.pose
    px, py, pth = (pose.x_mm, pose.y_mm, pose.theta_rad) if pose is not None else (0.0, 0.0, 0.0)
    if st.x is None:
        zero4 = r.ModeEstimate(x=[0.0] * 4, cov=[[0.0] * 4 for _ in range(4)])
        zero2 = r.ModeEstimate(x=[0.0, 0.0], cov=[[0.0, 0.0], [0.0, 0.0]])
        return r.BallEstimate(frame=tick.frame, mode="stationary", weight=0.0, x_mm=0.0, y_mm=0.0, vx_mm_s=0.0,
                              vy_mm_s=0.0, cov=zero2.cov, moving=zero4, stationary=zero2, seen=False,
                              frames_since_seen=st.frames_since_seen, field_x_mm=float(px), field_y_mm=float(py),
                              valid=False, mode_probability=0.0)
    xm, Pm = st.x[MOVING], st.P[MOVING]
    xs, Ps = st.x[STATIONARY], st.P[STATIONARY]
    moving = r.ModeEstimate(x=xm.tolist(), cov=Pm.tolist())
    stationary = r.ModeEstimate(x=xs[:2].tolist(), cov=Ps[:2, :2].tolist())
    x, y, vx, vy, cov = chosen(st.mode, moving, stationary)
    if cfg is not None and cfg.imm_combined_position:        # the IMM's output: mixture of both models
        a, b = st.mu
        mix = a * xm[:2] + b * xs[:2]
        d0, d1 = xm[:2] - mix, xs[:2] - mix
        C = a * (Pm[:2, :2] + np.outer(d0, d0)) + b * (Ps[:2, :2] + np.outer(d1, d1))
        x, y = float(mix[0]), float(mix[1])
        cov = (0.5 * (C + C.T)).tolist()
    fx, fy = to_field(x, y, px, py, pth)
    return r.BallEstimate(frame=tick.frame, mode=st.mode, weight=float(mode_weight(xm, Pm)), x_mm=x, y_mm=y,
                          vx_mm_s=vx, vy_mm_s=vy, cov=cov, moving=moving, stationary=stationary,
                          seen=st.frames_since_seen == 0, frames_since_seen=st.frames_since_seen,
                          field_x_mm=float(fx), field_y_mm=float(fy), valid=True,
                          mode_probability=float(st.mu[MOVING]))
