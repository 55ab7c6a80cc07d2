"""A kicked ball for the IMM's transition-model tests: still at 1.5 m for 2 s, then kicked
straight away from the robot; how many frames after the kick the estimate first says
"moving" (tests/test_imm_near.py, tests/test_imm_seen.py)."""

from __future__ import annotations

from typing import Callable, Optional

from filters.ball import ball_step
from replay.core.tick import Tick


def frames_to_moving(tick_at: Callable[[int, float], Tick], cfg, kick_frame: int = 60, frames: int = 75,
                     v_mm_s: float = 900.0) -> Optional[int]:
    """``tick_at(i, x)`` is frame i's tick with the ball seen x mm ahead. Before the kick every
    estimate must be "stationary" (no false alarm); None if it never says "moving"."""
    s = None
    for i in range(frames + kick_frame):
        x = 1500.0 + (max(0, i - kick_frame) * v_mm_s / 30.0)
        s, e = ball_step(s, tick_at(i, x), cfg)
        if i < kick_frame:
            assert e.mode == "stationary", (i, e.mode_probability)
        elif e.mode == "moving":
            return i - kick_frame
    return None
