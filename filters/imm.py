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
every model's gate is an outlier. The gate (``_weigh``) weighs the ball's likelihood against
the false positives' density, so that a long-unseen ball's grown covariance cannot swallow a
false positive; ``gate_reinit_frames`` consecutive agreeing outliers then re-initialise (a ball moved
while unseen, passing close or behind the robot: found again within those frames), with the
velocity of the last two (a kicked ball that left the gate is moving, not stationary). A change
of game state (the ball is placed) re-initialises at the first detection outside the gates.
While unseen, the moving -> stationary rate follows the rolling-out time (``rolling_speed``).
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Optional

import msgspec
import numpy as np

from filters import aot, kernels, ukf
from filters.config import FilterConfig
from filters.mates import ball_at_a_robot, held_mates, held_sightings
from filters.models import (
    TickInputs,
    chosen,
    mahalanobis2,
    mode_weight_of,
    odometry_transform,
    placed_ball,
    tick_inputs,
)
from replay.core import records as r
from replay.core.geometry import to_field
from replay.core.tick import Tick

MOVING, STATIONARY = 0, 1


def _ro(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)        # ~0.2 us less than through a.flags, twice a tick (Ninth pass)
    return a


class ImmState(msgspec.Struct, frozen=True):
    time_ns: int
    odometry: Optional[r.Odometry] = None
    head: Optional[r.HeadAngles] = None
    x: Optional[np.ndarray] = None                        # (model, 4): moving, stationary; None until a detection
    P: Optional[np.ndarray] = None                        # (model, 4, 4)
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
    mates: tuple[tuple[int, float, float, int], ...] = ()  # (sender, field x, y, sent_ns): each teammate's last position
    sighted: tuple[tuple[float, float], ...] = ()         # the robots of the last robot detections (robot frame x, y)
    sighted_ns: int = 0                                   # when they were received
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


def _transitions(dt: float, cfg: FilterConfig, speed: float, own_kick: bool = False,
                 near: bool = False) -> np.ndarray:
    """Pi[i, j] = P(model j now | model i before) over dt seconds. The moving -> stationary
    rate depends on the moving model's speed: a ball that has rolled out (under
    ``stopped_mm_s``) stops at ``imm_stopped_rate_per_s``, a rolling one only when something
    stops it (``imm_stop_rate_per_s``). This is the transition model the mode follows while
    the ball is unseen. The kick rate is the robot's own-kick rate while it kicks, the
    near-kick rate while the ball is at a teammate's feet or at a robot the camera sees
    (``filters.mates.ball_at_a_robot``), otherwise the plain one.

    The chain is the exact solution of the two-state continuous-time chain with those rates
    (a: stop, b: kick): Pi(dt) = E + exp(-(a + b) dt) (I - E), E's rows the equilibrium
    (b, a) / (a + b); so Pi(dt1) Pi(dt2) = Pi(dt1 + dt2) and a dropped frame changes nothing."""
    a = cfg.imm_stopped_rate_per_s if speed < cfg.stopped_mm_s else cfg.imm_stop_rate_per_s
    b = (cfg.imm_own_kick_rate_per_s if own_kick else
         cfg.imm_near_kick_rate_per_s if near else cfg.imm_kick_rate_per_s)
    return _chain(dt, a, b)


@lru_cache(maxsize=64)
def _chain(dt: float, a: float, b: float) -> np.ndarray:
    """``_transitions``' matrix for the rates (a, b), once per (dt, a, b): a simulated log's
    frame intervals repeat, and building it was ~1.3 us of a ~40 us tick (docs/performance.md,
    "Eighth pass"; a robot's jittered timestamps miss the cache, which costs only that time).
    Read-only, as it is shared."""
    pm, ps = b / (a + b), a / (a + b)
    e = math.exp(-(a + b) * dt)
    return _ro(np.array([[pm + ps * e, ps * (1.0 - e)], [pm * (1.0 - e), ps + pm * e]]))


def _combined(xm, xs, mu) -> tuple[float, float]:
    """The IMM's combined ball position (robot frame), sum_j mu_j x_j, from the moving and
    the stationary model's states (arrays or lists): the chain's teammate test and the output."""
    a, b = mu
    return a * float(xm[0]) + b * float(xs[0]), a * float(xm[1]) + b * float(xs[1])


@lru_cache(maxsize=32)
def _packed(q_acc, q_stat, odo_trans, odo_turn, head_pitch, head_yaw, friction, decel, kick_sd, alpha, beta,
            kappa) -> np.ndarray:
    wm, wc, c = ukf.merwe_weights(4, alpha, beta, kappa)
    prm = np.concatenate(([q_acc, q_stat, odo_trans, odo_turn, head_pitch, head_yaw, friction, decel, kick_sd ** 2,
                           c], wm, wc), dtype=float)      # float64, as the kernels read it
    assert prm.shape == (kernels.N_PRM,)
    return _ro(prm)


def packed(cfg: FilterConfig) -> np.ndarray:
    """The configuration as ``filters.kernels`` reads it (``prm``)."""
    return _packed(cfg.q_acc_mm2_s3, cfg.q_stat_mm2_s, cfg.odo_trans_frac, cfg.odo_turn_frac, cfg.head_pitch_gain,
                   cfg.head_yaw_gain, cfg.friction_per_s, cfg.decel_mm_s2, cfg.imm_kick_sd_mm_s, cfg.ukf_alpha,
                   cfg.ukf_beta, cfg.ukf_kappa)


def _init(z: np.ndarray, R: np.ndarray, cfg: FilterConfig, v: Optional[np.ndarray] = None,
          Pv: Optional[np.ndarray] = None) -> tuple[np.ndarray, np.ndarray]:
    """Both models at a detection, as X (model, 4) and P (model, 4, 4): the moving one with
    velocity ``v`` (default 0, prior variance), the stationary one at rest with its kick
    covariance."""
    X = np.zeros((2, 4))
    X[:, :2] = z
    if v is not None:
        X[MOVING, 2:] = v
    P = np.zeros((2, 4, 4))
    P[:, :2, :2] = R
    if Pv is None:
        P[MOVING, 2, 2] = P[MOVING, 3, 3] = cfg.init_vel_var_mm2_s2
    else:
        P[MOVING, 2:, 2:] = Pv
    P[STATIONARY, 2, 2] = P[STATIONARY, 3, 3] = cfg.imm_kick_sd_mm_s ** 2
    return X, P


# the kernels compiled ahead of time check none of their arguments (filters.aot): these calls
# check the arrays they are given, and make the others
_PREDICT, _UPDATE = kernels.UNCHECKED["imm_predict"], kernels.UNCHECKED["imm_update"]


def _fits(a, shape: tuple[int, ...]) -> bool:
    return aot.c_float64(a) and a.shape == shape


def _refuse(name: str, **arrays) -> None:
    bad = ", ".join(f"{k} {getattr(a, 'dtype', type(a).__name__)} {getattr(a, 'shape', '')}" for k, a in arrays.items())
    raise TypeError(f"imm.{name} takes C-contiguous float64 arrays X (2, 4), P (2, 4, 4), and Pi (2, 2), "
                    f"mu (2,), odometry (3,), head (2,) or z (2,) and R (2, 2): {bad}")


def _shown(v) -> Optional[np.ndarray]:
    """What a refusal names of a value given as numbers: its float64 array (None: none given),
    or an object array of what is not numbers."""
    if v is None:
        return None
    try:
        return np.array(v, dtype=float)
    except (TypeError, ValueError):
        return np.array(v, dtype=object)


_ZERO3, _ZERO2 = (0.0, 0.0, 0.0), (0.0, 0.0)


def _numbers(mu, dodo, dhead, dt) -> tuple[float, ...]:
    """predict's numbers when they are not all plain floats: mu (2,), odometry (3,) (None:
    none), head (2,) (None: none) and dt () read as float64 arrays, or refused."""
    m, odo, head, t = _shown(mu), _shown(dodo), _shown(dhead), _shown(dt)
    if not (_floats(m, (2,)) and (odo is None or _floats(odo, (3,))) and (head is None or _floats(head, (2,)))
            and _floats(t, ())):
        _refuse("predict", mu=m, odometry=odo, head=head, dt=t)
    return (*m.tolist(), *(_ZERO3 if odo is None else odo.tolist()), *(_ZERO2 if head is None else head.tolist()),
            float(t))


def _floats(a: Optional[np.ndarray], shape: tuple) -> bool:
    return a is not None and a.dtype == np.float64 and a.shape == shape


def predict(X: np.ndarray, P: np.ndarray, mu, Pi: np.ndarray, inp: TickInputs, cfg: FilterConfig):
    """Mixing by the chain ``Pi``, then each model's time update (``kernels.imm_predict``).
    Returns (X, P, c, repairs, finite), c the predicted mode probabilities."""
    if not (_fits(X, (2, 4)) and _fits(P, (2, 4, 4)) and _fits(Pi, (2, 2))):
        _refuse("predict", X=X, P=P, Pi=Pi)
    extra = cfg.unstable_var_mm2_s * inp.dt if inp.unstable else 0.0
    dodo, dhead, dt = inp.dodo, inp.dhead, inp.dt
    # the kernel takes these as numbers, not arrays: tuples of plain floats (what tick_inputs and
    # imm_step give) go straight in; anything else is read as arrays of the shapes the kernel
    # expects, or refused (a string, a set or a dict unpacks too: none is a pair of numbers)
    m0 = None
    if type(mu) is tuple and (dodo is None or type(dodo) is tuple) and (dhead is None or type(dhead) is tuple):
        try:
            m0, m1 = mu
            fwd, left, turn = _ZERO3 if dodo is None else dodo
            dyaw, dpitch = _ZERO2 if dhead is None else dhead
        except ValueError:                  # a tuple of another length
            m0 = None
    if not (type(m0) is float and type(m1) is float and type(fwd) is float and type(left) is float
            and type(turn) is float and type(dyaw) is float and type(dpitch) is float and type(dt) is float):
        m0, m1, fwd, left, turn, dyaw, dpitch, dt = _numbers(mu, dodo, dhead, dt)
    extra = float(extra)
    Xn, Pn, c = np.empty((2, 4)), np.empty((2, 4, 4)), np.empty(2)
    r = _PREDICT(X, P, m0, m1, Pi, dt, extra, fwd, left, turn, dyaw, dpitch, packed(cfg), Xn, Pn, c)
    return Xn, Pn, c, (r if r >= 0 else -1 - r), r >= 0


def update(X: np.ndarray, P: np.ndarray, z: np.ndarray, R: np.ndarray):
    """Both models' fits to a detection and their updates (``kernels.imm_update``): returns
    (X, P, [(m2, loglik) per model], repairs)."""
    if not (_fits(X, (2, 4)) and _fits(P, (2, 4, 4)) and _fits(z, (2,)) and _fits(R, (2, 2))):
        _refuse("update", X=X, P=P, z=z, R=R)
    Xn, Pn, fit = np.empty((2, 4)), np.empty((2, 4, 4)), np.empty(4)
    repairs = _UPDATE(X, P, z, R, Xn, Pn, fit)
    m2_0, m2_1, ll_0, ll_1 = fit.tolist()
    return Xn, Pn, [(m2_0, ll_0), (m2_1, ll_1)], repairs


def _weigh(fits: list[tuple[float, float]], mu, cfg: FilterConfig) -> tuple[bool, tuple[float, float]]:
    """Whether a detection is inside the gate, and mu after it (``mu`` unchanged when it is
    not): mu_j proportional to mu_j N(y_j; 0, S_j), the innovation likelihoods.

    The gate: within ``gate_chi2`` of a model, and more likely the ball than a false
    positive. The false positives' density ``imm_clutter_per_m2`` is flat; the ball's is the
    mixture sum_j mu_j N(y_j; 0, S_j), so the wider S (a ball unseen for long) the closer a
    detection must be (at sd 50 mm the chi-square gate decides, at sd 900 mm a detection beyond
    ~3.5 sd is a false positive), and an improbable model with a huge S (the moving model of a
    still ball unseen for seconds) cannot catch one (docs/filters.md). The two models written
    out: this is every detection's arithmetic (docs/performance.md, "Eighth pass")."""
    (m2_0, ll_0), (m2_1, ll_1) = fits
    if not (m2_0 <= cfg.gate_chi2 or m2_1 <= cfg.gate_chi2):
        return False, mu
    log_0 = math.log(max(mu[0], 1e-300)) + ll_0
    log_1 = math.log(max(mu[1], 1e-300)) + ll_1
    top = max(log_0, log_1)
    if not math.isfinite(top):
        return False, mu
    e_0, e_1 = math.exp(log_0 - top), math.exp(log_1 - top)
    if not top + math.log(e_0 + e_1) >= cfg.imm_clutter_log_per_mm2:         # NaN: out
        return False, mu
    return True, (e_0 / (e_0 + e_1), e_1 / (e_0 + e_1))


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
    mates = held_mates(prev.mates, tick, cfg)
    sighted, sighted_ns = held_sightings(prev.sighted, prev.sighted_ns, tick)

    if x is None:
        if obs is not None:
            x, P = _init(*obs, cfg)
            mu, used = (0.1, 0.9), True
    else:
        if inp.dt > 0.0 or inp.dodo is not None or inp.dhead is not None:
            speed = _rolled(prev.seen_speed_mm_s, prev.unseen_s + inp.dt, cfg)
            own_kick = (tick.motion is not None and tick.motion.stance == "kick"
                        and math.hypot(float(x[STATIONARY][0]), float(x[STATIONARY][1])) < cfg.imm_own_kick_reach_mm)
            near = not own_kick and ball_at_a_robot(_combined(x[MOVING], x[STATIONARY], mu), mates, tick.pose,
                                                    sighted, now - sighted_ns, cfg)
            xp, Pp, c, rep, finite = predict(x, P, mu, _transitions(inp.dt, cfg, speed, own_kick, near), inp, cfg)
            repairs += rep
            if finite:
                x, P, mu = xp, Pp, tuple(c.tolist())
            else:
                repairs += 1                              # keep the last sound state
            if cand is not None:
                cand, cand_P = _carry(cand, cand_P, inp, cfg)
        placed = placed_ball(tick, prev.game, cfg)
        if placed is not None:                            # kick-off: the ball is on the centre mark
            x, P = _init(*placed, cfg)
            mu, outliers, cand, cand_P, tentative = (0.1, 0.9), 0, None, None, False
            prev = msgspec.structs.replace(prev, unseen_s=0.0, seen_speed_mm_s=0.0)      # at rest on the mark
            replaced = False                                             # and placed: nothing to find
        if obs is not None:
            z, R = obs
            post_x, post_P, fits, rep = update(x, P, z, R)
            inside, weighed = _weigh(fits, mu, cfg)
            if inside:
                mu = weighed
                x, P, used, repairs = post_x, post_P, True, repairs + rep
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
                   _ro(x) if valid else None, _ro(P) if valid else None,
                   (float(mu[0]), float(mu[1])), mode, fss, outliers,
                   _ro(cand) if cand is not None else None, _ro(cand_P) if cand_P is not None else None,
                   cand_dt, tentative, game, replaced, unseen_s, seen_speed, mates, sighted, sighted_ns,
                   rejected, repairs, gated)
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
    (xm, xs), (Pm, Ps) = st.x.tolist(), st.P.tolist()
    moving = r.ModeEstimate(x=xm, cov=Pm)
    stationary = r.ModeEstimate(x=xs[:2], cov=[Ps[0][:2], Ps[1][:2]])
    x, y, vx, vy, cov = chosen(st.mode, moving, stationary)
    if cfg is not None and cfg.imm_combined_position:        # the IMM's output: mixture of both models
        a, b = st.mu
        x, y = _combined(xm, xs, st.mu)
        d0x, d0y, d1x, d1y = xm[0] - x, xm[1] - y, xs[0] - x, xs[1] - y
        # C[i][k] = a (Pm[i][k] + d0[i] d0[k]) + b (Ps[i][k] + d1[i] d1[k]), symmetrised: (C + C^T) / 2
        off = 0.5 * ((a * (Pm[0][1] + d0x * d0y) + b * (Ps[0][1] + d1x * d1y))
                     + (a * (Pm[1][0] + d0y * d0x) + b * (Ps[1][0] + d1y * d1x)))
        cov = [[a * (Pm[0][0] + d0x * d0x) + b * (Ps[0][0] + d1x * d1x), off],
               [off, a * (Pm[1][1] + d0y * d0y) + b * (Ps[1][1] + d1y * d1y)]]
    fx, fy = to_field(x, y, px, py, pth)
    w = mode_weight_of(xm[2], xm[3], Pm[2][2], Pm[2][3], Pm[3][3])
    return r.BallEstimate(frame=tick.frame, mode=st.mode, weight=w, x_mm=x, y_mm=y, vx_mm_s=vx, vy_mm_s=vy, cov=cov,
                          moving=moving, stationary=stationary,
                          seen=st.frames_since_seen == 0, frames_since_seen=st.frames_since_seen,
                          field_x_mm=float(fx), field_y_mm=float(fy), valid=True,
                          mode_probability=float(st.mu[MOVING]))
