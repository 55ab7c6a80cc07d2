"""Simulated localisation: not solved, modelled.

The estimate is the true pose plus an error e = (ex, ey, etheta) with a diagonal variance.
Every frame:
- motion: e gains N(0, (drift_rel * distance walked)^2) per axis and N(0, (turn_drift_rel *
  |turn|)^2) in heading; the variance grows by the same amounts;
- landmarks (posts, goal-box corners, T-junctions, field corners, centre marks) inside a
  camera's view and ``landmark_range_mm``: e shrinks by ``scan_gain`` per frame during a
  ``localise_scan`` head motion (``glimpse_gain`` otherwise), towards noise of the floor's
  size; the variance shrinks likewise but never below the floor;
- a dive or fall (the motion engine reports it when the robot lands) resets e to a draw from
  N(0, reset^2) and the variance to reset^2 (§4.2.1: "localisation would be reset each time").
The logged RobotPose is truth + e with cov = diag(var_x, var_y, var_theta).
"""

from __future__ import annotations

import math

import numpy as np

from replay.core.field import FieldGeometry
from replay.core.geometry import wrap
from sim2d.config import LocalisationConfig, VisionConfig
from sim2d.sensors import camera_height


def landmarks(f: FieldGeometry) -> np.ndarray:
    hl, hw, bd, bw = f.length_mm / 2, f.width_mm / 2, f.box_depth_mm, f.box_width_mm / 2
    pts = []
    for sx in (-1.0, 1.0):
        x = sx * hl
        for sy in (-1.0, 1.0):
            pts += [(x, sy * f.goal_post_y_mm), (x, sy * bw), (x - sx * bd, sy * bw), (x, sy * hw)]
    pts += [(0.0, hw), (0.0, -hw), (0.0, f.centre_circle_radius_mm), (0.0, -f.centre_circle_radius_mm)]
    return np.array(pts, dtype=float)


class Localisation:
    def __init__(self, cfg: LocalisationConfig, vision: VisionConfig, field: FieldGeometry,
                 rng: np.random.Generator, perfect: bool = False) -> None:
        self.cfg = cfg
        self.vision = vision
        self.marks = landmarks(field)
        self.perfect = perfect  # e.g. §5.1's R2, whose pose was hard-coded
        self.reset(rng, cfg.initial_mm, cfg.initial_rad)

    def reset(self, rng: np.random.Generator, sigma_mm: float, sigma_rad: float) -> None:
        n = rng.standard_normal(3)
        if self.perfect:
            self.e = [0.0, 0.0, 0.0]
            self.var = [1.0, 1.0, 1e-4]
            return
        self.e = [sigma_mm * float(n[0]), sigma_mm * float(n[1]), sigma_rad * float(n[2])]
        self.var = [sigma_mm ** 2, sigma_mm ** 2, sigma_rad ** 2]

    def landmarks_seen(self, x: float, y: float, theta: float, stance: str, yaw: float,
                       pitch: float) -> int:
        """How many landmarks are inside a camera's view and ``landmark_range_mm``: each tested
        as ``sensors.in_view`` tests it, with its bearing off the head's yaw worked out once for
        both cameras (docs/performance.md, "Tenth pass": ``in_view`` was called ~26 times a tick)."""
        d = self.marks - (x, y)
        dist = np.hypot(d[:, 0], d[:, 1])
        bearing = np.arctan2(d[:, 1], d[:, 0]) - theta
        near = np.nonzero(dist < self.cfg.landmark_range_mm)[0]
        cams = [(0.5 * cam.hfov_rad, camera_height(stance, cam), cam.tilt_rad + pitch, 0.5 * cam.vfov_rad)
                for cam in (self.vision.top, self.vision.bottom)]
        n = 0
        for di, bi in zip(dist[near].tolist(), bearing[near].tolist()):
            if di < 1.0:                                   # (and within range: ``near``)
                continue
            off = abs(wrap(bi - yaw))
            for half_h, h, axis, half_v in cams:
                if not off > half_h and abs(math.atan2(h, di) - axis) <= half_v:
                    n += 1
                    break
        return n

    def step(self, rng: np.random.Generator, *, moved_mm: float, turned_rad: float, seen: int,
             scanning: bool, fell: bool) -> None:
        c = self.cfg
        n = rng.standard_normal(6)
        if self.perfect:
            return
        if fell:
            self.reset(rng, c.reset_mm, c.reset_rad)
            return
        sp = c.drift_rel * moved_mm + c.idle_sigma_mm
        st = c.turn_drift_rel * abs(turned_rad)
        self.e[0] += sp * float(n[0])
        self.e[1] += sp * float(n[1])
        self.e[2] += st * float(n[2])
        self.var[0] += sp * sp
        self.var[1] += sp * sp
        self.var[2] += st * st
        if seen:
            g = (c.scan_gain if scanning else c.glimpse_gain) * min(1.0, seen / 2.0)
            k = 1.0 - g
            self.e[0] = k * self.e[0] + g * c.floor_mm * float(n[3])
            self.e[1] = k * self.e[1] + g * c.floor_mm * float(n[4])
            self.e[2] = k * self.e[2] + g * c.floor_rad * float(n[5])
            self.var[0] = max(self.var[0] * k * k, c.floor_mm ** 2)
            self.var[1] = max(self.var[1] * k * k, c.floor_mm ** 2)
            self.var[2] = max(self.var[2] * k * k, c.floor_rad ** 2)

    def estimate(self, x: float, y: float, theta: float) -> tuple[float, float, float, list[list[float]]]:
        cov = [[float(self.var[0]), 0.0, 0.0], [0.0, float(self.var[1]), 0.0], [0.0, 0.0, float(self.var[2])]]
        return (float(x + self.e[0]), float(y + self.e[1]),
                float(wrap(theta + self.e[2])), cov)
