"""The patrol regions of §4.1.2 and the goal-box tests (pure functions, plain floats).

Frames and rotations are ``replay.core.geometry``'s."""

from __future__ import annotations

import math
from typing import Optional

from behaviour.config import BehaviourConfig

REGIONS = ("left", "centre", "right")


def ball_heading_deg(cfg: BehaviourConfig, ball_x: float, ball_y: float) -> float:
    """§4.1.2: the ball's global heading seen from our goal centre, degrees."""
    return math.degrees(math.atan2(ball_y, ball_x - cfg.goal_line_x_mm))


def classify_region(cfg: BehaviourConfig, heading_deg: float, previous: Optional[str]) -> tuple[str, str]:
    """§4.1.2 regions with the 5 degree hysteresis band. Returns (region, reason).

    left above `region_side_deg`, right below -`region_side_deg`, centre for
    |heading| < `region_centre_deg`; in the band between, the previous region is kept
    (with no previous region, the nearer threshold decides)."""
    side, centre = cfg.region_side_deg, cfg.region_centre_deg
    h = heading_deg
    if h > side:
        return "left", f"ball heading {h:.1f} deg > {side:g} deg: left"
    if h < -side:
        return "right", f"ball heading {h:.1f} deg < -{side:g} deg: right"
    if abs(h) < centre:
        return "centre", f"|ball heading| {abs(h):.1f} deg < {centre:g} deg: centre"
    if previous is not None and (previous == "centre" or (previous == "left") == (h > 0)):
        return previous, f"ball heading {h:.1f} deg in the {centre:g}-{side:g} deg band: keep {previous}"
    mid = 0.5 * (side + centre)
    if abs(h) >= mid:
        r = "left" if h > 0 else "right"
    else:
        r = "centre"
    # A previous side region on the other side, or none: the nearer threshold decides.
    return r, f"ball heading {h:.1f} deg in the {centre:g}-{side:g} deg band, nearer {r}: {r}"


def region_target(cfg: BehaviourConfig, region: str) -> tuple[float, float]:
    if region == "left":
        return cfg.left_target_x_mm, cfg.left_target_y_mm
    if region == "right":
        return cfg.right_target_x_mm, cfg.right_target_y_mm
    return cfg.centre_target_x_mm, cfg.centre_target_y_mm


def in_box(cfg: BehaviourConfig, x: float, y: float, margin: float = 0.0) -> bool:
    """Inside our goal box (from the goal line), grown by `margin`."""
    return (x <= cfg.goal_line_x_mm + cfg.box_depth_mm + margin
            and abs(y) <= cfg.box_half_width_mm + margin)


def between_posts(cfg: BehaviourConfig, x: float, y: float) -> bool:
    """§6.3: the goalie is "between the posts": in the box depth and |y| within the posts."""
    return x <= cfg.goal_line_x_mm + cfg.box_depth_mm and abs(y) < cfg.goal_post_y_mm
