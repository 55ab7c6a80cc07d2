"""Where the field view starts (the blueprint's VisualBounds2D): where the action is.

* a penalty: the defended goal's end (goal, goal box, penalty spot and what moved there,
  PAD_MM around, widened towards the centre to the view's shape, VIEW_ASPECT).
  A log is a penalty when its metadata says ``scenario = penalty``; a log without a
  scenario (a bag, a real log) or with another one than ``match`` is taken for one when all
  of its robots and balls stay in one end: between a goal line and PENALTY_END_MM beyond
  the penalty spot;
* else the robot followed with ``--robot``: its poses, PAD_ROBOT_MM around, at least
  MIN_ROBOT_VIEW_MM;
* else (a match) the whole field with its border.

Positions are robust: each axis from the ROBUST percentiles of the points clipped to the
walls, so a few wild estimates do not widen the view. Bounds are in the field frame (y up);
`view_range` turns them into the field view's frame (y down, see sink.py's flip).
docs/rendering.md, "Field view", states the rule.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from offnao.sinks import shapes as draw

PAD_MM = 300.0                       # around a penalty end's contents
VIEW_ASPECT = 1.6                    # the field view's width / height in the default layout
PENALTY_END_MM = 500.0               # a penalty end reaches this far beyond the penalty spot
PAD_ROBOT_MM = 1500.0                # around a followed robot's poses
MIN_ROBOT_VIEW_MM = (3000.0, 2000.0)
ROBUST = (2.0, 98.0)                 # percentiles for each axis' extent


@dataclass(frozen=True)
class Bounds:
    xmin: float
    xmax: float
    ymin: float
    ymax: float
    kind: str                        # "penalty", "robot N" or "field"

    def view_range(self) -> tuple[list[float], list[float]]:
        """(x_range, y_range) in the field view's frame: y is flipped (the view draws y down)."""
        return [self.xmin, self.xmax], [-self.ymax, -self.ymin]


class Positions:
    """The positions a recording shows: per robot its poses, and every ball (estimates and
    truth) and true robot, in the field frame; collected as the sink flushes."""

    def __init__(self) -> None:
        self.robots: dict[int, list[np.ndarray]] = {}
        self.others: list[np.ndarray] = []

    def robot(self, rid: int, xy: np.ndarray) -> None:
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        self.robots.setdefault(int(rid), []).append(xy[np.isfinite(xy).all(1)])

    def point(self, xy: np.ndarray) -> None:
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        self.others.append(xy[np.isfinite(xy).all(1)])

    def of_robot(self, rid: Optional[int]) -> np.ndarray:
        return np.concatenate(self.robots.get(rid, []) + [np.empty((0, 2))])

    def all(self) -> np.ndarray:
        return np.concatenate([p for ps in self.robots.values() for p in ps] + self.others + [np.empty((0, 2))])


def _extent(points: np.ndarray, field) -> Optional[tuple[float, float, float, float]]:
    p = draw.clip_to_field(points, field)
    if len(p) == 0:
        return None
    lo, hi = np.percentile(p, ROBUST, axis=0) if len(p) >= 20 else (p.min(0), p.max(0))
    return float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])


def _clip(box, field, kind: str) -> Bounds:
    xmin, xmax, ymin, ymax = draw.field_extent(field)
    return Bounds(max(box[0], xmin), min(box[1], xmax), max(box[2], ymin), min(box[3], ymax), kind)


def penalty_end(field, points: np.ndarray) -> Optional[int]:
    """-1 (our goal) or +1 when every point (robustly) lies in that end: between its goal line
    and PENALTY_END_MM beyond its penalty spot; None otherwise or without points."""
    ext = _extent(points, field)
    if ext is None:
        return None
    reach = field.length_mm / 2 - field.penalty_spot_mm - PENALTY_END_MM   # |x| the end reaches down to
    if ext[1] <= -reach:
        return -1
    if ext[0] >= reach:
        return 1
    return None


def end_bounds(field, end: int, points: np.ndarray) -> Bounds:
    """An end's goal, goal box and penalty spot, with what the points cover, PAD_MM around."""
    hl = field.length_mm / 2
    xs = [end * (hl + field.goal_depth_mm), end * (hl - field.box_depth_mm), end * (hl - field.penalty_spot_mm)]
    box = [min(xs), max(xs), -field.box_width_mm / 2, field.box_width_mm / 2]
    ext = _extent(points, field)
    if ext is not None:
        box = [min(box[0], ext[0]), max(box[1], ext[1]), min(box[2], ext[2]), max(box[3], ext[3])]
    _, _, ymin, ymax = draw.field_extent(field)
    outer = hl + max(field.border_mm, field.goal_depth_mm + 50.0)     # the wall, or the goal's back
    box = [max(box[0] - PAD_MM, -outer), min(box[1] + PAD_MM, outer),
           max(box[2] - PAD_MM, ymin), min(box[3] + PAD_MM, ymax)]
    # the view is wider than the end: widen it towards the field's centre (the viewer would
    # widen both ways, half of it behind the goal)
    grow = max(0.0, VIEW_ASPECT * (box[3] - box[2]) - (box[1] - box[0]))
    if end < 0:
        box[1] = min(box[1] + grow, outer)
    else:
        box[0] = max(box[0] - grow, -outer)
    return Bounds(*box, "penalty")


def robot_bounds(field, rid: int, poses: np.ndarray) -> Optional[Bounds]:
    ext = _extent(poses, field)
    if ext is None:
        return None
    cx, cy = (ext[0] + ext[1]) / 2, (ext[2] + ext[3]) / 2
    hx = max((ext[1] - ext[0]) / 2 + PAD_ROBOT_MM, MIN_ROBOT_VIEW_MM[0] / 2)
    hy = max((ext[3] - ext[2]) / 2 + PAD_ROBOT_MM, MIN_ROBOT_VIEW_MM[1] / 2)
    return _clip((cx - hx, cx + hx, cy - hy, cy + hy), field, f"robot {rid}")


def field_view(field, positions: Positions, scenario: Optional[str] = None,
               follow: Optional[int] = None) -> Bounds:
    """Where the field view starts (the module docstring's rule)."""
    points = positions.all()
    if scenario == "penalty":
        end = penalty_end(field, points) or (-1 if len(points) == 0 or np.median(points[:, 0]) <= 0 else 1)
        return end_bounds(field, end, points)
    if scenario != "match":
        end = penalty_end(field, points)
        if end is not None:
            return end_bounds(field, end, points)
    if follow is not None:
        b = robot_bounds(field, follow, positions.of_robot(follow))
        if b is not None:
            return b
    return Bounds(*draw.field_extent(field), "field")
