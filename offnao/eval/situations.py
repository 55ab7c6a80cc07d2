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


def _window_any(flag: np.ndarray, start: np.ndarray) -> np.ndarray:
    """out[i]: flag[j] for some j with start[i] <= j <= i (``start``: ``_window_start``)."""
    count = np.concatenate(([0], np.cumsum(flag, dtype=np.int64)))
    return count[1:] - count[start] > 0


def _window_start(t_ns: np.ndarray, window_ns: int) -> np.ndarray:
    """The first tick of each tick's window."""
    return np.searchsorted(t_ns, t_ns - window_ns, side="left")


def _unseen_ns(t_ns: np.ndarray, seen: np.ndarray) -> np.ndarray:
    """Nanoseconds since the last tick with a detection (0 at a seen tick; from the first
    tick before any detection)."""
    last_seen = np.maximum.accumulate(np.where(seen, t_ns, t_ns[0]))
    return np.where(seen, 0, t_ns - last_seen)


def _deflected(t_ns: np.ndarray, vx: np.ndarray, vy: np.ndarray, speed: np.ndarray,
               kick: np.ndarray) -> np.ndarray:
    # a jump inside a kick's window is that kick's onset, not a deflection
    jump = np.concatenate(([False], np.diff(speed) > SPEED_JUMP_MM_S)) & ~kick
    start = _window_start(t_ns, DEFLECT_LABEL_NS)
    out = _window_any(jump, start)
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
    vx, vy = np.asarray(field_vx_mm_s, dtype=float), np.asarray(field_vy_mm_s, dtype=float)
    speed = np.hypot(vx, vy)
    kick = _window_any(speed < STILL_MM_S, _window_start(t_ns, KICK_LABEL_NS))
    reacq = _window_any(_unseen_ns(t_ns, np.asarray(seen, dtype=bool)) >= UNSEEN_NS,
                        _window_start(t_ns, REACQUIRED_LABEL_NS))
    defl = _deflected(t_ns, vx, vy, speed, kick)
    # first match wins: assign in reverse priority so the earlier labels overwrite
    label[defl] = SITUATIONS.index("deflected")
    label[reacq] = SITUATIONS.index("reacquired")
    label[kick] = SITUATIONS.index("kick")
    return label
