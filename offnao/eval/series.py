"""Replaying a simulated log with a config and lining every tick up with the ground truth.

``series(path, cfg, robot)`` runs ``replay.replayer.Replayer`` over the log and returns,
per tick of ``robot``, numpy arrays of the estimate, the true ball in that robot's *true*
robot frame (so localisation error does not count against the ball model: the filters
work in the robot frame), the raw observation and the stance. ``peers`` are extra
estimators fed the same ticks (the filterpy reference).
"""

from __future__ import annotations

import math
from typing import Callable, Optional, Sequence

import numpy as np

from filters.ball import observation
from filters.config import FilterConfig
from offnao.inspect.truth import truth_ball_rel
from offnao.pipeline import open_replay

MOVING_MM_S = 50.0   # truth: the ball is moving when its speed exceeds this (issue 7)
STILL_FRAMES = 15    # "still" = true speed <= 50 mm/s for at least this many frames (0.5 s)
UNSTABLE = ("fallen", "getup", "dive_left", "dive_right")  # the robot is down: camera unusable


def series(path: str, cfg, robot: int = 1, peers: Sequence[Callable] = ()) -> dict[str, np.ndarray]:
    rows: list[list[float]] = []
    peer_rows: list[list[list[float]]] = [[] for _ in peers]
    raw_cfg = FilterConfig()
    for res in open_replay(path, cfg, robots={robot}):
        truth = truth_ball_rel(res) if res.robot == robot else None
        if truth is None:
            continue
        tick, est, tb = res.tick, res.outputs.ball, res.truth_ball
        tx, ty, tvx, tvy = truth
        obs = observation(tick.vision, 0.0, raw_cfg) if tick.vision.seen else None
        zx, zy, rxx, rxy, ryy = (obs[0][0], obs[0][1], obs[1][0, 0], obs[1][0, 1], obs[1][1, 1]) if obs else (math.nan,) * 5
        cov = est.cov
        mv = est.moving.x if est.valid else [math.nan] * 4
        stance = tick.motion.stance if tick.motion is not None else "stand"
        rows.append([tick.time_ns * 1e-9, float(est.valid), float(est.mode == "moving"), est.x_mm, est.y_mm,
                     est.vx_mm_s, est.vy_mm_s, cov[0][0], cov[0][1], cov[1][1], mv[2], mv[3],
                     tx, ty, tvx, tvy, math.hypot(tb.vx_mm_s, tb.vy_mm_s), float(est.frames_since_seen),
                     zx, zy, rxx, rxy, ryy, float(stance in ("sit", "squat")), float(est.weight),
                     float(stance in UNSTABLE)])
        for i, peer in enumerate(peers):
            out = peer(tick)
            peer_rows[i].append(list(out) if out is not None else [math.nan] * 7)
    names = ("t", "valid", "moving", "x", "y", "vx", "vy", "pxx", "pxy", "pyy", "mvx", "mvy",
             "tx", "ty", "tvx", "tvy", "tspeed", "fss", "zx", "zy", "rxx", "rxy", "ryy", "low", "w", "unstable")
    a = np.array(rows, dtype=float).reshape(-1, len(names))
    out = {n: a[:, i] for i, n in enumerate(names)}
    for i, pr in enumerate(peer_rows):
        p = np.array(pr, dtype=float).reshape(-1, 7)
        out[f"peer{i}"] = p  # x, y, vx, vy, pxx, pxy, pyy
    return out


def still_mask(tspeed: np.ndarray, frames: int = STILL_FRAMES) -> np.ndarray:
    """True where the true ball has been at or below ``MOVING_MM_S`` for ``frames`` ticks."""
    still = tspeed <= MOVING_MM_S
    run = np.zeros(len(still), dtype=int)
    n = 0
    for i, v in enumerate(still):
        n = n + 1 if v else 0
        run[i] = n
    return run >= frames


def nees2(ex: np.ndarray, ey: np.ndarray, pxx: np.ndarray, pxy: np.ndarray, pyy: np.ndarray) -> np.ndarray:
    det = pxx * pyy - pxy * pxy
    with np.errstate(invalid="ignore", divide="ignore"):
        return (pyy * ex * ex - 2 * pxy * ex * ey + pxx * ey * ey) / det


def thin(xs: np.ndarray, every: int = 1, digits: int = 1) -> list:
    return [None if not math.isfinite(v) else round(float(v), digits) for v in xs[::every]]


def percentile(xs: Sequence[float], q: float) -> Optional[float]:
    return round(float(np.percentile(np.asarray(xs, dtype=float), q)), 1) if len(xs) else None
