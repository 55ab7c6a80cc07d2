"""Where a moving ball is missed: each tick's match situation, from the truth alone.

``eval match`` splits its moving recall (seen ticks, true speed > 300 mm/s) by what the ball
was doing just before, so that a change to the ball model shows *which* misses it removes
(docs/filters.md, "Where the moving ball is missed"). The labels, first match wins:

* ``kick``: the true ball was still (< 50 mm/s) within the last 0.5 s: the onset of a kick or
  a push, where any causal filter needs a few detections;
* ``reacquired``: the robot had not seen the ball for at least 0.5 s at some moment within the
  last 1 s (it was looking away, or the ball was hidden);
* ``deflected``: within the last 0.5 s the true ball's direction (field frame) turned by more
  than 60 degrees, or its speed rose by more than 150 mm/s from one tick to the next: a bounce
  off a robot or a second touch, which the moving model's constant course does not predict;
* ``smooth``: none of these: a ball rolling freely in view.
"""

from __future__ import annotations

import math

import numpy as np

SITUATIONS = ("kick", "reacquired", "deflected", "smooth")
STILL_MM_S = 50.0
KICK_WINDOW_S = 0.5
UNSEEN_S = 0.5
REACQUIRED_WINDOW_S = 1.0
DEFLECT_WINDOW_S = 0.5
DEFLECT_RAD = math.pi / 3
DEFLECT_MIN_MM_S = 100.0          # directions of slower samples are noise, not a course
SPEED_JUMP_MM_S = 150.0


def _window_any(t: np.ndarray, flag: np.ndarray, window_s: float) -> np.ndarray:
    """out[i]: flag[j] for some j with t[i] - window_s <= t[j] <= t[i]."""
    count = np.concatenate(([0], np.cumsum(flag, dtype=np.int64)))
    start = np.searchsorted(t, t - window_s, side="left")
    return count[np.arange(1, len(t) + 1)] - count[start] > 0


def _unseen_for(t: np.ndarray, seen: np.ndarray) -> np.ndarray:
    """Seconds since the last tick with a detection (0 at a seen tick; from the first tick
    before any detection)."""
    out = np.zeros(len(t))
    last = t[0] if len(t) else 0.0
    for i in range(len(t)):
        if seen[i]:
            last = t[i]
        else:
            out[i] = t[i] - last
    return out


def _deflected(t: np.ndarray, vx: np.ndarray, vy: np.ndarray) -> np.ndarray:
    speed = np.hypot(vx, vy)
    jump = np.concatenate(([False], np.diff(speed) > SPEED_JUMP_MM_S))
    start = np.searchsorted(t, t - DEFLECT_WINDOW_S, side="left")
    out = _window_any(t, jump, DEFLECT_WINDOW_S)
    cos_limit = math.cos(DEFLECT_RAD)
    for i in np.flatnonzero(~out & (speed > DEFLECT_MIN_MM_S)):
        s = slice(start[i], i)
        fast = speed[s] > DEFLECT_MIN_MM_S
        if fast.any():
            cos = (vx[s][fast] * vx[i] + vy[s][fast] * vy[i]) / (speed[s][fast] * speed[i])
            out[i] = bool((cos < cos_limit).any())
    return out


def situations(t: np.ndarray, speed: np.ndarray, field_vx: np.ndarray, field_vy: np.ndarray,
               seen: np.ndarray) -> np.ndarray:
    """One label (an index into SITUATIONS) per tick of one robot, ticks in time order;
    ``speed`` and ``field_v*`` are the true ball's, ``seen`` whether the robot had a detection."""
    n = len(t)
    label = np.full(n, SITUATIONS.index("smooth"), dtype=np.int64)
    if n == 0:
        return label
    kick = _window_any(t, speed < STILL_MM_S, KICK_WINDOW_S)
    reacq = _window_any(t, _unseen_for(t, seen) >= UNSEEN_S, REACQUIRED_WINDOW_S)
    defl = _deflected(t, field_vx, field_vy)
    # first match wins: assign in reverse priority so the earlier labels overwrite
    label[defl] = SITUATIONS.index("deflected")
    label[reacq] = SITUATIONS.index("reacquired")
    label[kick] = SITUATIONS.index("kick")
    return label
