"""§4.1.4 intercept: where the ball will cross the goalie's line, and which block that asks for.

Two rules, chosen by `cfg.intercept_frame`:

* ``"robot"`` (the report's final rule): robot-relative position (x, y) and velocity
  (vx, vy). x_new = x + vx t, y_new = y + vy t; the ball must approach (x_new < x); the
  line through both points meets the robot's line x = 0 at POI_y = -b / m with
  m = (x_new - x) / (y_new - y), b = x - m y. Simplified, POI_y = y - x vy / vx, which is
  the same number and also covers vy = 0 (m infinite: the ball comes straight at the robot,
  POI_y = y). vx = 0 (ball moving parallel to the robot's line) never reaches the formula:
  it fails the approach check. POI_y does not depend on t (both points lie on one line);
  t > 0 only sets the sign of the approach check.
* ``"field"`` (the report's first rule): the same in field coordinates with the goal line
  x = goal_line_x_mm, blocking when |POI_y| < field_post_y_mm (posts taken as +-1000). The
  side to block is the robot-frame y of the crossing point (so left/right are the robot's).

Both return an `Intercept`: the candidate action (dive_left, dive_right, squat or None),
the POI, the ball distance and a reason fragment.
"""

from __future__ import annotations

import math
from typing import Optional

import msgspec

from behaviour.config import BehaviourConfig
from replay.core.geometry import rotate, to_field, to_robot


class Intercept(msgspec.Struct, frozen=True):
    action: Optional[str]        # "dive_left", "dive_right", "squat" or None (no block)
    poi_y_mm: Optional[float]    # crossing point: robot y on x = 0 (robot rule), field y on the goal line (field rule)
    distance_mm: float           # robot-relative ball distance
    reason: str
    frame: str = "robot"         # which frame poi_y_mm is in: "robot" or "field"
    line_x_mm: float = 0.0       # the line crossed: robot x = 0, or the goal line's field x
    approach_mm_s: float = 0.0   # how fast the ball comes towards the line (the approach check)
    side_y_mm: Optional[float] = None   # the robot-frame y that chose the block side (None: no block side)


def choose_block(cfg: BehaviourConfig, poi: float, label: str, half_width: float) -> tuple[Optional[str], str]:
    """§4.1.4: |POI_y| < half width blocks; > 100 dive left, < -100 dive right, else squat."""
    sq = cfg.squat_half_width_mm
    if not abs(poi) < half_width:
        return None, f"|{label}| {abs(poi):.0f} mm >= {half_width:g} mm: no block"
    if poi > sq:
        return "dive_left", f"{label} {poi:.0f} mm > {sq:g} mm"
    if poi < -sq:
        return "dive_right", f"{label} {poi:.0f} mm < -{sq:g} mm"
    return "squat", f"|{label}| {abs(poi):.0f} mm <= {sq:g} mm"


def intercept_robot(cfg: BehaviourConfig, x: float, y: float, vx: float, vy: float,
                    min_speed: float) -> Intercept:
    dist = math.hypot(x, y)
    t = cfg.intercept_t_s
    x_new = x + vx * t
    if not x_new < x or not (x - x_new) > min_speed * t:
        if min_speed > 0.0 and x_new < x:
            why = f"approach speed {-vx:.0f} mm/s <= {min_speed:g} mm/s: not coming"
        else:
            why = f"x_new {x_new:.0f} mm >= x {x:.0f} mm: ball not coming"
        return Intercept(None, None, dist, why, approach_mm_s=-vx)
    poi = y - x * vy / vx   # = -b/m of §4.1.4; vx != 0 here (x_new < x)
    action, why = choose_block(cfg, poi, "POI_y", cfg.block_half_width_mm)
    return Intercept(action, poi, dist, why, approach_mm_s=-vx, side_y_mm=poi)


def intercept_field(cfg: BehaviourConfig, rx: float, ry: float, rtheta: float,
                    x: float, y: float, vx: float, vy: float, min_speed: float) -> Intercept:
    """The report's first rule (§4.1.4 steps 1-5), from the pose and the relative ball."""
    dist = math.hypot(x, y)
    t = cfg.intercept_t_s
    x_abs, y_abs = to_field(x, y, rx, ry, rtheta)
    fvx, fvy = rotate(vx, vy, rtheta)
    x_new, y_new = x_abs + fvx * t, y_abs + fvy * t
    if not x_new < x_abs or not (x_abs - x_new) > min_speed * t:
        return Intercept(None, None, dist, f"field x_new {x_new:.0f} mm >= x_abs {x_abs:.0f} mm: ball not coming",
                         "field", cfg.goal_line_x_mm, approach_mm_s=-fvx)
    a = y_new - y_abs
    b = x_abs - x_new                      # > 0 here
    c = a * x_abs + b * y_abs
    poi = (c - cfg.goal_line_x_mm * a) / b  # the report's (C + 3000 A) / B for x = -3000
    if not abs(poi) < cfg.field_post_y_mm:
        return Intercept(None, poi, dist,
                         f"|field POI_y| {abs(poi):.0f} mm >= {cfg.field_post_y_mm:g} mm: no block",
                         "field", cfg.goal_line_x_mm, approach_mm_s=-fvx)
    _, side_y = to_robot(cfg.goal_line_x_mm, poi, rx, ry, rtheta)
    action, why = choose_block(cfg, side_y, "POI robot y", math.inf)
    return Intercept(action, poi, dist, f"|field POI_y| {abs(poi):.0f} mm < {cfg.field_post_y_mm:g} mm, {why}",
                     "field", cfg.goal_line_x_mm, approach_mm_s=-fvx, side_y_mm=side_y)


class Confirmed(msgspec.Struct, frozen=True):
    fire: Optional[str]        # the block to perform now, or None
    action: Optional[str]      # the candidate being confirmed
    count: int                 # consecutive frames with this candidate (capped at n)
    text: str                  # reason fragment


def confirm_block(ic: Intercept, prev_action: Optional[str], prev_count: int, n: int,
                  dive_mm: float, squat_mm: float) -> Confirmed:
    """§4.1.4: the same action `n` frames in a row, then dive only within `dive_mm`, squat
    only within `squat_mm` (the squat is the faster transition)."""
    a = ic.action
    if a is None:
        return Confirmed(None, None, 0, ic.reason)
    count = min(prev_count + 1, n) if a == prev_action else 1
    lim = squat_mm if a == "squat" else dive_mm
    if count < n:
        return Confirmed(None, a, count, f"{ic.reason}, {count}/{n} frames: confirming {a}")
    if ic.distance_mm < lim:
        return Confirmed(a, a, count, f"{ic.reason}, ball {ic.distance_mm:.0f} mm < {lim:g} mm, {count}/{n} frames: {a}")
    return Confirmed(None, a, count,
                     f"{ic.reason}, {count}/{n} frames, but ball {ic.distance_mm:.0f} mm >= {lim:g} mm: wait to {a}")
