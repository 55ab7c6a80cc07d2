"""Why the goalie did *not* block: for the nearest block that did not happen, every condition
of the §4.1.4 rule in the order the rule tests it, each with its value, its limit and a ✓ or
✗, and for the first failed one by how much. It answers "why did the goalie not dive?"
without stepping through the log, e.g.

    dive_left not taken: own ball ✓, moving ✓, approach 820 mm/s > 0 mm/s ✓, |POI_y| 435 mm < 1000 mm ✓,
    POI_y 435 mm > 100 mm ✓, 3/3 frames ✓, ball 1.52 m ≥ 1.40 m ✗ (120 mm too far)

The line is a pure function of what the rule saw (`View`, `Intercept`, `Confirmed`); it
changes no decision. (ours: the report has no such explanation; issue 15.)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

from behaviour.config import BehaviourConfig
from behaviour.intercept import Confirmed, Intercept


@dataclass(frozen=True, slots=True)
class BlockRule:
    """The limits of one caller of the rule: the goalie (§4.1.4) or the penalty goalie (§4.3)."""
    frames: int                 # consecutive frames to confirm
    dive_mm: float              # dive only within this ball distance
    squat_mm: float             # squat only within this ball distance
    gate_mm: Optional[float]    # the goalie considers a block only within this distance (None: always)
    min_speed_mm_s: float       # the approach speed the rule asks for


def _ok(flag: bool) -> str:
    return "✓" if flag else "✗"


def _m(mm: float) -> str:
    return f"{mm / 1000.0:.2f} m"


def _side(cfg: BehaviourConfig, y_mm: float) -> tuple[str, str]:
    """The block a crossing at robot y `y_mm` asks for, and the side condition as text."""
    sq = cfg.squat_half_width_mm
    if y_mm > sq:
        return "dive_left", f"POI_y {y_mm:.0f} mm > {sq:g} mm ✓"
    if y_mm < -sq:
        return "dive_right", f"POI_y {y_mm:.0f} mm < -{sq:g} mm ✓"
    return "squat", f"|POI_y| {abs(y_mm):.0f} mm ≤ {sq:g} mm ✓"


def why_not(cfg: BehaviourConfig, rule: BlockRule, *, own: bool, frames_unseen: int, distance_mm: float,
            moving: bool, ball_y_mm: float, ic: Optional[Intercept], c: Optional[Confirmed]) -> str:
    """The "why not" line, or "" when the block was taken (``c.fire``)."""
    if c is not None and c.fire is not None:
        return ""
    checks: list[str] = []

    def line(candidate: str) -> str:
        return f"{candidate} not taken: " + ", ".join(checks)

    nearest = _side(cfg, ball_y_mm)[0]          # before there is a crossing point: the ball's side
    checks.append(f"own ball {_ok(own)}" + ("" if own else f" (unseen {frames_unseen} frames)"))
    if not own:
        return line(nearest)
    if rule.gate_mm is not None:
        inside = distance_mm < rule.gate_mm
        checks.append(f"ball {_m(distance_mm)} {'<' if inside else '≥'} {_m(rule.gate_mm)} {_ok(inside)}"
                      + ("" if inside else f" ({distance_mm - rule.gate_mm:.0f} mm too far)"))
        if not inside:
            return line(nearest)
    if cfg.intercept_requires_moving:
        checks.append(f"moving {_ok(moving)}" + ("" if moving else " (stationary mode)"))
        if not moving:
            return line(nearest)
    if ic is None:
        return line(nearest)
    coming = ic.poi_y_mm is not None             # the rule's own verdict (no rounding disagreement)
    checks.append(f"approach {ic.approach_mm_s:.0f} mm/s {'>' if coming else '≤'} {rule.min_speed_mm_s:g} mm/s "
                  f"{_ok(coming)}")
    if not coming:
        return line(nearest)
    if ic.side_y_mm is None:                     # a crossing point, but off the goal (field rule)
        half = cfg.field_post_y_mm
        checks.append(f"|field POI_y| {abs(ic.poi_y_mm or 0.0):.0f} mm ≥ {half:g} mm ✗ "
                      f"({abs(ic.poi_y_mm or 0.0) - half:.0f} mm wide)")
        return line(nearest)
    candidate, side = _side(cfg, ic.side_y_mm)
    if ic.frame == "robot":
        half = cfg.block_half_width_mm
        inside = abs(ic.side_y_mm) < half
        checks.append(f"|POI_y| {abs(ic.side_y_mm):.0f} mm {'<' if inside else '≥'} {half:g} mm {_ok(inside)}"
                      + ("" if inside else f" ({abs(ic.side_y_mm) - half:.0f} mm wide)"))
        if not inside:
            return line(candidate)
    else:
        checks.append(f"|field POI_y| {abs(ic.poi_y_mm or 0.0):.0f} mm < {cfg.field_post_y_mm:g} mm ✓")
    checks.append(side)
    count = c.count if c is not None and c.action == candidate else 0
    confirmed = count >= rule.frames
    checks.append(f"{count}/{rule.frames} frames {_ok(confirmed)}"
                  + ("" if confirmed else f" ({rule.frames - count} more)"))
    lim = rule.squat_mm if candidate == "squat" else rule.dive_mm
    near = distance_mm < lim
    checks.append(f"ball {_m(distance_mm)} {'<' if near else '≥'} {_m(lim)} {_ok(near)}"
                  + ("" if near else f" ({distance_mm - lim:.0f} mm too far)"))
    return line(candidate)
