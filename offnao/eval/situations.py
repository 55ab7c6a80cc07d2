"""Where a moving ball is missed: each tick's match situation, from the truth alone.

``eval match`` splits its moving recall (seen ticks, true speed > 300 mm/s) by what the ball
was doing just before, so that a change to the ball model shows *which* misses it removes
(docs/filters.md, "Where the moving ball is missed"). The labels, first match wins:

* ``kick``: the true ball was still (< 50 mm/s) within the last 0.5 s: the onset of a kick or
  a push, where any causal filter needs a few detections;
* ``reacquired``: the robot had not seen the ball for at least 0.5 s at some moment within the
  last 1 s (it was looking away, or the ball was hidden);
* ``deflected``: within the last 0.5 s the true ball's course (field frame, between samples
  faster than 100 mm/s) turned by more than 60 degrees, or its speed rose by more than
  150 mm/s from one tick to the next outside a kick's own onset: a bounce off a robot or a
  second touch, which the moving model's constant course does not predict;
* ``smooth``: none of these: a ball rolling freely in view.

Every window includes its ends, on the ticks' integer nanoseconds (so a tick exactly 0.5 s
after another is inside, whatever the float seconds round to).
"""

from __future__ import annotations

import math

import numpy as np

SITUATIONS = ("kick", "reacquired", "deflected", "smooth")
STILL_MM_S = 50.0                 # "still", as the speed classes of eval match
KICK_LABEL_NS = 500_000_000
UNSEEN_NS = 500_000_000
REACQUIRED_LABEL_NS = 1_000_000_000
DEFLECT_LABEL_NS = 500_000_000
DEFLECT_RAD = math.pi / 3
DEFLECT_MIN_MM_S = 100.0          # directions of slower samples are noise, not a course
SPEED_JUMP_MM_S = 150.0


def _window_any(t_ns: np.ndarray, flag: np.ndarray, window_ns: int) -> np.ndarray:
    """out[i]: flag[j] for some j with t_ns[i] - window_ns <= t_ns[j] <= t_ns[i]."""
    count = np.concatenate(([0], np.cumsum(flag, dtype=np.int64)))
    start = np.searchsorted(t_ns, t_ns - window_ns, side="left")
    return count[np.arange(1, len(t_ns) + 1)] - count[start] > 0


def _unseen_ns(t_ns: np.ndarray, seen: np.ndarray) -> np.ndarray:
    """Nanoseconds since the last tick with a detection (0 at a seen tick; from the first
    tick before any detection)."""
    out = np.zeros(len(t_ns), dtype=np.int64)
    last = int(t_ns[0]) if len(t_ns) else 0
    for i in range(len(t_ns)):
        if seen[i]:
            last = int(t_ns[i])
        else:
            out[i] = int(t_ns[i]) - last
    return out


def _deflected(t_ns: np.ndarray, vx: np.ndarray, vy: np.ndarray, kick: np.ndarray) -> np.ndarray:
    speed = np.hypot(vx, vy)
    # a jump inside a kick's window is that kick's onset, not a deflection
    jump = np.concatenate(([False], np.diff(speed) > SPEED_JUMP_MM_S)) & ~kick
    start = np.searchsorted(t_ns, t_ns - DEFLECT_LABEL_NS, side="left")
    out = _window_any(t_ns, jump, DEFLECT_LABEL_NS)
    cos_limit = math.cos(DEFLECT_RAD)
    for i in np.flatnonzero(~out & (speed > DEFLECT_MIN_MM_S)):
        s = slice(start[i], i)
        fast = speed[s] > DEFLECT_MIN_MM_S
        if fast.any():
            cos = (vx[s][fast] * vx[i] + vy[s][fast] * vy[i]) / (speed[s][fast] * speed[i])
            out[i] = bool((cos < cos_limit).any())
    return out


def situations(t_s: np.ndarray, field_vx_mm_s: np.ndarray, field_vy_mm_s: np.ndarray,
               seen: np.ndarray) -> np.ndarray:
    """One label (an index into SITUATIONS) per tick of one robot, ticks in time order
    (``t_s``, log time in seconds); ``field_v*`` is the true ball's velocity, ``seen``
    whether the robot had a detection."""
    n = len(t_s)
    label = np.full(n, SITUATIONS.index("smooth"), dtype=np.int64)
    if n == 0:
        return label
    t_ns = np.round(np.asarray(t_s, dtype=float) * 1e9).astype(np.int64)
    speed = np.hypot(field_vx_mm_s, field_vy_mm_s)
    kick = _window_any(t_ns, speed < STILL_MM_S, KICK_LABEL_NS)
    reacq = _window_any(t_ns, _unseen_ns(t_ns, seen) >= UNSEEN_NS, REACQUIRED_LABEL_NS)
    defl = _deflected(t_ns, np.asarray(field_vx_mm_s, dtype=float), np.asarray(field_vy_mm_s, dtype=float), kick)
    # first match wins: assign in reverse priority so the earlier labels overwrite
    label[defl] = SITUATIONS.index("deflected")
    label[reacq] = SITUATIONS.index("reacquired")
    label[kick] = SITUATIONS.index("kick")
    return label
