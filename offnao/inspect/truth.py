"""Ground truth seen from a robot: the true ball in the robot's *true* frame.

The ball model works in the robot frame, so measuring it against truth in the robot's true
frame keeps localisation error out of the ball model's error. Shared by the replay summary
and the evaluations.
"""

from __future__ import annotations

from typing import Optional

from replay.core.geometry import rotate, to_robot
from replay.core.outputs import TickResult


def truth_ball_rel(res: TickResult) -> Optional[tuple[float, float, float, float]]:
    """(x_mm, y_mm, vx_mm_s, vy_mm_s) of the true ball in the robot's true frame, or None
    when the log has no truth for this tick."""
    tb, tr = res.truth_ball, res.truth_robots.get(res.robot)
    if tb is None or tr is None:
        return None
    x, y = to_robot(tb.x_mm, tb.y_mm, tr.x_mm, tr.y_mm, tr.theta_rad)
    vx, vy = rotate(tb.vx_mm_s, tb.vy_mm_s, -tr.theta_rad)
    return x, y, vx, vy
