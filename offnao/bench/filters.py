"""Benchmark of the ball model: microseconds per robot-frame, both modes together.

Three rows on the same inputs (a seeded 'kicked' trajectory, 30 Hz, 5% missed detections):
* ``ball_step``: the full model (odometry, head, gating, both modes, the output record);
* ``filters.ukf x2``: our bare UnscentedKalmanFilter, a 4-state and a 2-state, predict+update;
* ``filterpy x2``: filterpy's UnscentedKalmanFilter on exactly the same problem.
Each figure is the best of several repeats (the machine may be shared).
"""

from __future__ import annotations

import time

import numpy as np


def _fx_stationary(x, dt, **_kw):
    """The stationary mode's motion model: the position holds (batched sigma points)."""
    return x


_REPEATS = [5]


def _best(fn, repeats: int = 0) -> float:
    repeats = repeats or _REPEATS[0]
    best = float("inf")
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def measure(repeats: int = 5) -> dict[str, float]:
    """Microseconds per robot frame: the full model (physical and imm) and the bare filters."""
    _REPEATS[0] = repeats
    from filters import ball as b
    from filters.ball import ball_step
    from filters.config import filter_preset
    from filters.ukf import UnscentedKalmanFilter
    from offnao.eval.synth import trajectory

    cfg = filter_preset("physical")
    ticks, _ = trajectory("kicked", 1, seconds=20.0, cfg=cfg)
    n = len(ticks)
    obs = [b.observation(t.vision, 0.0, cfg) if t.vision.seen else None for t in ticks]
    fxa = dict(friction_per_s=cfg.friction_per_s, decel_mm_s2=cfg.decel_mm_s2)
    dt = 1 / 30

    def full():
        s = None
        for t in ticks:
            s, _ = ball_step(s, t, cfg)

    def filters_pair(make):
        mov, sta = make()
        z0, R0 = next(o for o in obs if o is not None)
        mov.x, mov.P = np.array([z0[0], z0[1], 0.0, 0.0]), np.diag([R0[0, 0], R0[1, 1], 1e6, 1e6])
        sta.x, sta.P = z0.copy(), R0.copy()
        mov.Q, sta.Q = np.diag([1.0, 1.0, 8000.0, 8000.0]), np.eye(2) * 13.0

        def go():
            for o in obs:
                mov.predict(dt, **fxa)
                sta.predict(dt)
                if o is not None:
                    mov.update(o[0], R=o[1])
                    sta.update(o[0], R=o[1])
        return go

    def ours():
        sigma = dict(alpha=cfg.ukf_alpha, beta=cfg.ukf_beta, kappa=cfg.ukf_kappa, batched=True)
        return (UnscentedKalmanFilter(4, 2, b.fx_moving, b.hx_position, **sigma),
                UnscentedKalmanFilter(2, 2, _fx_stationary, b.hx_position, **sigma))

    rows = [("ball_step physical (full model, both modes)", _best(full) / n)]
    imm = filter_preset("imm")

    def full_imm():
        s = None
        for t in ticks:
            s, _ = ball_step(s, t, imm)
    rows.append(("ball_step imm (full model)", _best(full_imm) / n))
    rows.append(("filters.ukf x2 (bare predict+update)", _best(filters_pair(ours)) / n))
    try:
        from filterpy.kalman import MerweScaledSigmaPoints
        from filterpy.kalman import UnscentedKalmanFilter as FUKF

        def single(f):
            return lambda x, *a, **k: f(np.asarray(x)[None, :], *a, **k)[0]

        def theirs():
            p4 = MerweScaledSigmaPoints(4, cfg.ukf_alpha, cfg.ukf_beta, cfg.ukf_kappa)
            p2 = MerweScaledSigmaPoints(2, cfg.ukf_alpha, cfg.ukf_beta, cfg.ukf_kappa)
            return (FUKF(4, 2, dt, single(b.hx_position), single(b.fx_moving), p4),
                    FUKF(2, 2, dt, single(b.hx_position), single(_fx_stationary), p2))

        rows.append(("filterpy x2 (bare predict+update)", _best(filters_pair(theirs)) / n))
    except ImportError:
        pass                      # filterpy is a test extra: the row is left out
    return {name: round(sec * 1e6, 1) for name, sec in rows}
