"""Geometry shared by the Rerun and video sinks: frames, ellipses, the goalie's line.

Everything here is plain numpy and works on stacked arrays (one row per tick), so the
Rerun sink can compute 10,000 ellipses in one call and the video sink the same helpers on
one row. Field frame: origin at the centre spot, x to the opponent goal, y left, mm.
Robot frame: x forward, y left. Nothing here draws; it returns coordinates.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Any, Iterable, Iterator, Optional

import numpy as np

from replay.core.geometry import polar_to_xy_many, rotate_cov_many, rotate_many, rotation_many, to_field_many

# Goalie ranges on the robot's own y axis (robot frame x = 0): the report's squat and dive
# ranges (intercept within +-SQUAT -> squat, within +-DIVE -> dive).
SQUAT_RANGE_MM = 100.0
DIVE_RANGE_MM = 800.0
# Covariance ellipses and variance circles are drawn at this many standard deviations.
N_SIGMA = 2.0
# Velocity arrows show where the ball would be after this long.
VELOCITY_HORIZON_S = 1.0
ELLIPSE_POINTS = 32

# The mode weight threshold, if no config gives one (filters' report constant).
DEFAULT_W_THRESHOLD = 3.5e-3
_THRESHOLD_NAMES = ("mode_threshold", "w_threshold", "weight_threshold", "moving_threshold",
                    "stationary_threshold", "mode_weight_threshold", "switch_threshold")


def w_threshold(config: Any = None, threshold: Optional[float] = None) -> float:
    """The mode weight threshold: the explicit value, else one read from a config object
    (a PipelineConfig, a FilterConfig, or anything with one of the usual names), else the
    default."""
    if threshold is not None:
        return float(threshold)
    for obj in (getattr(config, "filters", None), config):
        if obj is None:
            continue
        for name in _THRESHOLD_NAMES:
            v = getattr(obj, name, None)
            if isinstance(v, (int, float)):
                return float(v)
    return DEFAULT_W_THRESHOLD


# ---------------------------------------------------------------- frames (replay.core.geometry)

rot = rotation_many
robot_to_field = to_field_many
rotate_vectors = rotate_many
rotate_cov = rotate_cov_many
polar_to_robot = polar_to_xy_many


# ---------------------------------------------------------------- shapes


_CIRCLES: dict[int, np.ndarray] = {}


def _unit_circle(n: int) -> np.ndarray:
    c = _CIRCLES.get(n)
    if c is None:
        t = np.linspace(0.0, 2.0 * np.pi, n + 1)
        c = _CIRCLES[n] = np.stack([np.cos(t), np.sin(t)], -1)  # (n+1, 2), closed
    return c


def ellipse_axes(cov: np.ndarray, n_sigma: float = N_SIGMA) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Semi-axes and orientation of covariance ellipses: cov (N, 2, 2) -> (major, minor,
    angle_rad of the major axis from +x), closed form for symmetric 2x2 (non-finite
    entries count as 0, negative eigenvalues as 0)."""
    cov = np.asarray(cov, dtype=np.float64).reshape(-1, 2, 2)
    if len(cov) == 1:                       # one ellipse (the video's): scalar arithmetic
        a, b01, b10, c = (v if math.isfinite(v) else 0.0 for v in cov.reshape(4).tolist())
        b = 0.5 * (b01 + b10)
        mid, rad = 0.5 * (a + c), math.hypot(0.5 * (a - c), b)
        return (np.array([n_sigma * math.sqrt(max(mid + rad, 0.0))]),
                np.array([n_sigma * math.sqrt(max(mid - rad, 0.0))]), np.array([0.5 * math.atan2(2.0 * b, a - c)]))
    cov = np.where(np.isfinite(cov), cov, 0.0)
    a, c = cov[:, 0, 0], cov[:, 1, 1]
    b = 0.5 * (cov[:, 0, 1] + cov[:, 1, 0])
    mid, rad = 0.5 * (a + c), np.hypot(0.5 * (a - c), b)
    major = n_sigma * np.sqrt(np.clip(mid + rad, 0.0, None))
    minor = n_sigma * np.sqrt(np.clip(mid - rad, 0.0, None))
    return major, minor, 0.5 * np.arctan2(2.0 * b, a - c)


def cov_ellipses(mean: np.ndarray, cov: np.ndarray, n_sigma: float = N_SIGMA,
                 n: int = ELLIPSE_POINTS) -> np.ndarray:
    """Closed polygons of covariance ellipses: mean (N, 2), cov (N, 2, 2) -> (N, n+1, 2).

    Rotated ellipses (Rerun's Ellipses2D has no rotation, so they are drawn as line strips).
    A non-finite or non-positive covariance gives a degenerate polygon at the mean."""
    return _ellipse_polygons(mean, *ellipse_axes(cov, n_sigma), n)


def _ellipse_polygons(mean: np.ndarray, major: np.ndarray, minor: np.ndarray, ang: np.ndarray,
                      n: int = ELLIPSE_POINTS) -> np.ndarray:
    mean = np.asarray(mean, dtype=np.float64).reshape(-1, 2)
    u = _unit_circle(n)
    ca, sa = np.cos(ang)[:, None], np.sin(ang)[:, None]
    ex, ey = major[:, None] * u[None, :, 0], minor[:, None] * u[None, :, 1]
    return np.stack([mean[:, 0, None] + ca * ex - sa * ey, mean[:, 1, None] + sa * ex + ca * ey], -1)


def circles(centre: np.ndarray, radius: np.ndarray, n: int = ELLIPSE_POINTS) -> np.ndarray:
    """Closed circle polygons: centre (N, 2), radius (N,) -> (N, n+1, 2)."""
    centre = np.asarray(centre, dtype=np.float64).reshape(-1, 2)
    radius = np.asarray(radius, dtype=np.float64).reshape(-1)
    return centre[:, None, :] + radius[:, None, None] * _unit_circle(n)[None]


def heading_arrows(pose: np.ndarray, length: float = 250.0) -> np.ndarray:
    """(N, 3) poses -> (N, 2) heading vectors of the given length."""
    pose = np.asarray(pose, dtype=np.float64)
    return length * np.stack([np.cos(pose[:, 2]), np.sin(pose[:, 2])], -1)


@dataclass(frozen=True)
class GoalieLine:
    """The goalie's line (its own y axis, x = 0 in the robot frame) in the field frame."""

    squat: np.ndarray   # (N, 2, 2): the squat range segment, y in [-100, 100]
    dive: np.ndarray    # (N, 2, 2, 2): two segments, y in [-800, -100] and [100, 800]


def goalie_line(pose: np.ndarray, squat_mm: float = SQUAT_RANGE_MM, dive_mm: float = DIVE_RANGE_MM) -> GoalieLine:
    """Squat and dive ranges on the robot's x = 0 line, in the field frame."""
    pose = np.asarray(pose, dtype=np.float64)
    n = len(pose)
    ys = np.array([-dive_mm, -squat_mm, squat_mm, dive_mm])
    rel = np.zeros((n, 4, 2))
    rel[:, :, 1] = ys
    f = robot_to_field(pose, rel)                              # (N, 4, 2)
    squat = f[:, 1:3]
    dive = np.stack([f[:, 0:2], f[:, 2:4]], 1)
    return GoalieLine(squat, dive)


def intercept_points(pose: np.ndarray, rel_y: np.ndarray, field_xy: np.ndarray) -> np.ndarray:
    """(N, 2) field-frame crossing points of the decisions: the robot rule's ``rel_y`` on the
    robot's line x = 0 through the pose, or the field rule's point ``field_xy`` as it is (nan
    where a decision has neither)."""
    pose = np.asarray(pose, dtype=np.float64)
    rel_y = np.asarray(rel_y, dtype=np.float64).reshape(-1)
    out = np.asarray(field_xy, dtype=np.float64).reshape(-1, 2).copy()
    robot = np.isfinite(rel_y)
    if robot.any():
        out[robot] = robot_to_field(pose[robot], np.stack([np.zeros(int(robot.sum())), rel_y[robot]], -1))
    return out


# ---------------------------------------------------------------- uncertainty that informs, not hides

# docs/rendering.md, "Uncertainty": an ellipse or circle is drawn faint (thin, low alpha,
# under every other mark) when its largest N_SIGMA semi-axis is longer than FAINT_RADIUS_MM,
# or, for the ball's modes, when the ball has been unseen for longer than FAINT_UNSEEN_S.
# Every uncertainty shape is clipped to the field's walls (field_extent).
FAINT_RADIUS_MM = 500.0
FAINT_UNSEEN_S = 1.0
FAINT_ALPHA = 56          # of 255
FAINT_FADE = 0.3          # the video (no alpha): the colour mixed this much into FIELD_GREEN


def faint(radius: np.ndarray, unseen_s: Optional[np.ndarray] = None) -> np.ndarray:
    """(N,) mask of the uncertainty shapes to draw faint: radius (the largest semi-axis, mm)
    above FAINT_RADIUS_MM or not finite, or unseen_s (seconds since the estimate last saw the
    ball) above FAINT_UNSEEN_S."""
    r = np.asarray(radius, dtype=np.float64).reshape(-1)
    out = ~(r <= FAINT_RADIUS_MM)
    if unseen_s is not None:
        out |= np.asarray(unseen_s, dtype=np.float64).reshape(-1) > FAINT_UNSEEN_S
    return out


def clip_to_field(points: np.ndarray, field) -> np.ndarray:
    """Points (..., 2) moved onto the field's walls where they lie beyond them: a shape that
    spills over the wall is drawn along it, never outside the field view."""
    xmin, xmax, ymin, ymax = field_extent(field)
    p = np.array(points, dtype=np.float64)
    p[..., 0] = np.clip(p[..., 0], xmin, xmax)
    p[..., 1] = np.clip(p[..., 1], ymin, ymax)
    return p


def uncertainty(centre: np.ndarray, cov: Optional[np.ndarray] = None, var: Optional[np.ndarray] = None,
                field=None, n_sigma: float = N_SIGMA) -> tuple[np.ndarray, np.ndarray]:
    """The N_SIGMA outlines of N estimates, clipped to the field, and their largest semi-axis:
    covariance ellipses (cov (N, 2, 2)) or circles of radius n_sigma sqrt(var) (var (N,))."""
    if cov is not None:
        axes = ellipse_axes(cov, n_sigma)
        poly, radius = _ellipse_polygons(centre, *axes), axes[0]
    else:
        radius = n_sigma * np.sqrt(np.clip(np.asarray(var, dtype=np.float64).reshape(-1), 0, None))
        poly = circles(centre, radius)
    return (clip_to_field(poly, field) if field is not None else poly), radius


# ---------------------------------------------------------------- field


@dataclass(frozen=True)
class FieldLayers:
    markings: list[np.ndarray]   # outline, halfway line
    boxes: list[np.ndarray]      # goal boxes
    goals: list[np.ndarray]      # goal frames behind the goal lines
    circle: list[np.ndarray]     # centre circle
    spots: np.ndarray            # (K, 2): centre spot and penalty spots
    posts: np.ndarray            # (4, 2): goal posts


def field_layers(field) -> FieldLayers:
    """Sort ``field.lines()`` into markings, boxes, goals and the centre circle (by their
    geometry, so a change to lines() keeps working), plus spots and posts."""
    hl, hw = field.length_mm / 2, field.width_mm / 2
    markings, boxes, goals, circle = [], [], [], []
    for line in field.lines():
        a = np.asarray(line, dtype=np.float64)
        if len(a) > 8:
            circle.append(a)
        elif np.abs(a[:, 0]).max() > hl + 1e-6:
            goals.append(a)
        elif len(a) == 4 and np.abs(a[:, 1]).max() < hw - 1e-6:
            boxes.append(a)
        else:
            markings.append(a)
    spot = hl - field.penalty_spot_mm
    spots = np.array([[0.0, 0.0], [-spot, 0.0], [spot, 0.0]])
    gy = field.goal_post_y_mm
    posts = np.array([[-hl, -gy], [-hl, gy], [hl, -gy], [hl, gy]])
    return FieldLayers(markings, boxes, goals, circle, spots, posts)


def field_extent(field) -> tuple[float, float, float, float]:
    """(xmin, xmax, ymin, ymax) of the field with its border."""
    hl = field.length_mm / 2 + field.border_mm
    hw = field.width_mm / 2 + field.border_mm
    return -hl, hl, -hw, hw


# ---------------------------------------------------------------- per-tick extraction


def pose_array(pose) -> tuple[float, float, float]:
    """A RobotPose (or None) as (x, y, theta); None is the identity pose."""
    if pose is None:
        return (0.0, 0.0, 0.0)
    return (pose.x_mm, pose.y_mm, pose.theta_rad)


def cov2(m, i: int = 0) -> tuple[float, float, float, float]:
    """The 2x2 block at (i, i) of a covariance given as nested lists, row by row (nan if too
    small)."""
    try:
        r0, r1 = m[i], m[i + 1]
        return (float(r0[i]), float(r0[i + 1]), float(r1[i]), float(r1[i + 1]))
    except (IndexError, TypeError):
        return NAN4


NAN4 = (math.nan, math.nan, math.nan, math.nan)


def pick_robot(results: Iterable, robot: Optional[int] = None,
               lookahead: int = 512) -> tuple[Optional[int], Iterator]:
    """The robot a single-robot sink follows, and the results to iterate (unconsumed).

    The given robot; else the first robot whose tick.info.role is "goalie" within the first
    `lookahead` results; else the lowest robot number among them. Peeks without losing
    anything, so `results` may be a generator."""
    it = iter(results)
    if robot is not None:
        return robot, it
    head: list = []
    chosen: Optional[int] = None
    for res in it:
        head.append(res)
        if res.tick.role == "goalie":
            chosen = res.robot
            break
        if len(head) >= lookahead:
            break
    if chosen is None and head:
        chosen = min(res.robot for res in head)
    return chosen, itertools.chain(head, it)


# ---------------------------------------------------------------- colours (RGB 0-255), both sinks
FIELD_GREEN = (34, 120, 52)
LINE_WHITE = (240, 240, 240)
GOAL_YELLOW = (235, 210, 40)
TRUTH_BALL = (255, 255, 255)
TRUTH_ROBOT = (180, 180, 180)
TRUTH_OPPONENT = (255, 120, 120)
VISION = (255, 80, 200)
SIGHTED = (255, 200, 120)    # robots the camera saw
MOVING = (255, 140, 0)
STATIONARY = (60, 170, 255)
TEAM = (170, 90, 255)
THEIRS = (140, 255, 140)     # the robot's own software's ball (a bag's), beside offnao's
INTERCEPT = (255, 40, 40)
SQUAT = (255, 230, 60)
DIVE = (255, 110, 60)
DIM = 0.45            # the unchosen mode is drawn at this brightness
THRESHOLD = (200, 200, 200)
LOGGED = (15, 15, 15)         # what-if: the logged ball, beside the recomputed one
SAME, DIFFERS = (110, 110, 110), (230, 30, 30)   # what-if: the decision lane
COLOUR_NAMES = {MOVING: "orange", STATIONARY: "light blue", TEAM: "purple", VISION: "pink",
                TRUTH_BALL: "white", THRESHOLD: "grey", LOGGED: "black"}

# one colour per robot number (cycled)
ROBOT_COLOURS = [(40, 100, 255), (0, 220, 220), (255, 90, 90), (255, 200, 0), (120, 255, 120),
                 (230, 120, 255)]
ROBOT_COLOUR_NAMES = ["blue", "cyan", "red", "yellow", "green", "violet"]

# state timeline / enum colours (cycled over the values seen)
PALETTE = [(76, 175, 80), (33, 150, 243), (255, 193, 7), (244, 67, 54), (156, 39, 176),
           (0, 188, 212), (255, 87, 34), (121, 85, 72), (96, 125, 139), (205, 220, 57),
           (233, 30, 99), (63, 81, 181)]


def robot_colour(robot: int) -> tuple[int, int, int]:
    return ROBOT_COLOURS[(int(robot) - 1) % len(ROBOT_COLOURS)]


def dim(c: tuple[int, int, int], f: float = DIM) -> tuple[int, int, int]:
    return tuple(int(v * f) for v in c)  # type: ignore[return-value]


def fade(c: tuple[int, int, int], f: float = FAINT_FADE) -> tuple[int, int, int]:
    """A colour mixed `f` of the way from FIELD_GREEN: a faint mark where there is no alpha."""
    return tuple(int(round(g + f * (v - g))) for v, g in zip(c, FIELD_GREEN))  # type: ignore[return-value]


def colour_name(c: Optional[tuple[int, int, int]], robot: Optional[int] = None) -> str:
    """A colour's name for titles (the robot's colour when `c` is None)."""
    if c is None and robot is not None:
        return ROBOT_COLOUR_NAMES[(int(robot) - 1) % len(ROBOT_COLOUR_NAMES)]
    return COLOUR_NAMES.get(c, "")


def rgba32(c: tuple[int, int, int], a: int = 255) -> int:
    """An RGB triple as Rerun's packed 0xRRGGBBAA."""
    return (c[0] << 24) | (c[1] << 16) | (c[2] << 8) | a


def bgr(c: tuple[int, int, int]) -> tuple[int, int, int]:
    return (c[2], c[1], c[0])


def truth_robot_colour(truth) -> tuple[int, int, int]:
    """Grey for our robots, light red for the opponents (TruthRobot.team == 1)."""
    return TRUTH_OPPONENT if getattr(truth, "team", None) == 1 else TRUTH_ROBOT
