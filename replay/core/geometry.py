"""Frames, rotations and angles: the one place offnao writes them down.

Convention (docs/log-format.md):

* **Field frame**: origin at the centre spot, x towards the opponent goal, y to the left
  seen from our goal, millimetres. Our goal line is at x = -length / 2.
* **Robot frame**: origin at the robot, x forward, y left, millimetres.
* **Angles** are counter-clockwise positive, in radians. A robot's pose theta is its
  heading in the field frame; a heading in the robot frame is relative to x forward.
* ``wrap`` maps any angle into [-pi, pi] with IEEE remainder: it is exact (no rounding),
  and an angle already in range comes back unchanged, bit for bit.

Scalar functions for the steps and the simulator; ``*_many`` versions on stacked numpy
arrays (one row per tick) for the sinks. Both use the same formulas, in the same order.
"""

from __future__ import annotations

import math

import numpy as np

TAU = 2.0 * math.pi


def wrap(angle_rad: float) -> float:
    """The angle in [-pi, pi], exactly (``math.remainder``)."""
    return math.remainder(angle_rad, TAU)


def rotate(x: float, y: float, theta_rad: float) -> tuple[float, float]:
    """The vector (x, y) rotated counter-clockwise by ``theta_rad``."""
    c, s = math.cos(theta_rad), math.sin(theta_rad)
    return c * x - s * y, s * x + c * y


def to_robot(field_x: float, field_y: float, pose_x: float, pose_y: float,
             pose_theta: float) -> tuple[float, float]:
    """A field-frame point in the frame of a robot at pose (x, y, theta)."""
    return rotate(field_x - pose_x, field_y - pose_y, -pose_theta)


def to_field(rel_x: float, rel_y: float, pose_x: float, pose_y: float,
             pose_theta: float) -> tuple[float, float]:
    """A robot-frame point of a robot at pose (x, y, theta), in the field frame."""
    dx, dy = rotate(rel_x, rel_y, pose_theta)
    return pose_x + dx, pose_y + dy


def polar_to_xy(distance: float, heading_rad: float) -> tuple[float, float]:
    """Robot-relative (distance, heading) to robot-frame (x, y) (report §3.2.1)."""
    return distance * math.cos(heading_rad), distance * math.sin(heading_rad)


def xy_to_polar(x: float, y: float) -> tuple[float, float]:
    """Robot-frame (x, y) to (distance, heading)."""
    return math.hypot(x, y), math.atan2(y, x)


# ---------------------------------------------------------------- stacked (numpy)


def rotation_many(theta_rad: np.ndarray) -> np.ndarray:
    """(N,) angles -> (N, 2, 2) counter-clockwise rotation matrices."""
    theta = np.asarray(theta_rad, dtype=np.float64)
    c, s = np.cos(theta), np.sin(theta)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def rotate_many(theta_rad: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(N, 2) vectors, each rotated by its (N,) angle."""
    theta = np.asarray(theta_rad, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    c, s = np.cos(theta), np.sin(theta)
    return np.stack([c * v[:, 0] - s * v[:, 1], s * v[:, 0] + c * v[:, 1]], -1)


def to_field_many(pose: np.ndarray, rel: np.ndarray) -> np.ndarray:
    """Robot-frame points to the field frame. pose: (N, 3) x, y, theta; rel: (N, 2), or
    (N, K, 2) for K points per pose. Returns rel's shape."""
    pose = np.asarray(pose, dtype=np.float64)
    rel = np.asarray(rel, dtype=np.float64)
    c, s = np.cos(pose[:, 2]), np.sin(pose[:, 2])
    x0, y0 = pose[:, 0], pose[:, 1]
    if rel.ndim == 3:
        c, s, x0, y0 = c[:, None], s[:, None], x0[:, None], y0[:, None]
    return np.stack([x0 + (c * rel[..., 0] - s * rel[..., 1]), y0 + (s * rel[..., 0] + c * rel[..., 1])], -1)


def rotate_cov_many(theta_rad: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """(N, 2, 2) covariances rotated by (N,) angles: R C R^T."""
    r = rotation_many(theta_rad)
    return r @ np.asarray(cov, dtype=np.float64) @ np.swapaxes(r, -1, -2)


def polar_to_xy_many(distance: np.ndarray, heading_rad: np.ndarray) -> np.ndarray:
    """(N,) distances and headings -> (N, 2) robot-frame points."""
    d = np.asarray(distance, dtype=np.float64)
    h = np.asarray(heading_rad, dtype=np.float64)
    return np.stack([d * np.cos(h), d * np.sin(h)], -1)
