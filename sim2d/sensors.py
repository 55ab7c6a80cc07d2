"""Sensor models: the two cameras' ball detections, odometry, and the head servos.

Vision (30 Hz). Each camera looks along the head yaw; its ground band follows from the
camera height (which depends on the stance), its tilt plus the head pitch, and its vertical
field of view. A ball is detectable when it is inside the horizontal FOV, inside that band,
within ``max_range_mm`` and not occluded by another robot (pymunk segment query). Detection
probability falls linearly from ``p_detect_near`` (up to ``near_range_mm``) to
``p_detect_far`` at max range, minus ``blur_miss_per_rad_s`` per rad/s of head yaw speed.
Noise: sigma_d = 0.05 d + 10 mm, sigma_h = 0.02 rad + 0.03 * |head yaw rate| (blur, §3.2.4).
Rare false positives (0.3 % of frames) appear at a random place in the camera's view, but
only on the carpet (``on_carpet``): the 2011 vision searched for the ball below the field edge,
so nothing behind the walls (a goalie facing its own goal) is reported as a ball.
``stance_distance_bias`` scales the measured distance as if the kinematics assumed the
standing camera height (§6.1), by ``1 + 0.3 (h_stand / h - 1)``.

Robot detections (ours, ``Vision.robots``): every other robot whose feet are in a camera's
view as a ball there would be, within ``robot_max_range_mm``, is seen with probability
``robot_p_detect``, with the ball's distance and heading noise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

from replay.core.geometry import wrap
from sim2d.config import BodyConfig, CameraConfig, OdometryConfig, VisionConfig

# top-camera height above the ground per stance (mm); the bottom camera is 45 mm lower
CAMERA_HEIGHT = {"stand": 460.0, "walk": 460.0, "kick": 450.0, "tall": 510.0, "sit": 330.0,
                 "squat": 300.0, "getup": 250.0, "dive_left": 130.0, "dive_right": 130.0,
                 "fallen": 120.0}
STAND_HEIGHT = CAMERA_HEIGHT["stand"]
STANCE_BIAS_GAIN = 0.3


def camera_height(stance: str, cam: CameraConfig) -> float:
    return CAMERA_HEIGHT.get(stance, STAND_HEIGHT) + cam.height_offset_mm


def in_view(cam: CameraConfig, h: float, yaw: float, pitch: float, dist: float, bearing: float,
            max_range: float) -> bool:
    if dist > max_range or dist < 1.0:
        return False
    if abs(wrap(bearing - yaw)) > 0.5 * cam.hfov_rad:
        return False
    depression = math.atan2(h, dist)
    return abs(depression - (cam.tilt_rad + pitch)) <= 0.5 * cam.vfov_rad


@dataclass
class Detection:
    seen: bool
    distance_mm: Optional[float] = None
    heading_rad: Optional[float] = None
    camera: Optional[str] = None
    false_positive: bool = False


class Vision:
    def __init__(self, cfg: VisionConfig) -> None:
        self.cfg = cfg

    def p_detect(self, d: float, yaw_rate: float) -> float:
        c = self.cfg
        if d <= c.near_range_mm:
            p = c.p_detect_near
        else:
            s = min(1.0, (d - c.near_range_mm) / (c.max_range_mm - c.near_range_mm))
            p = c.p_detect_near + (c.p_detect_far - c.p_detect_near) * s
        return max(0.0, p - c.blur_miss_per_rad_s * abs(yaw_rate))

    def visible_camera(self, stance: str, yaw: float, pitch: float, dist: float, bearing: float,
                       cameras: tuple[str, ...]) -> Optional[str]:
        c = self.cfg
        for name in cameras:
            cam = c.bottom if name == "bottom" else c.top
            if in_view(cam, camera_height(stance, cam), yaw, pitch, dist, bearing, c.max_range_mm):
                return name
        return None

    def detect(self, rng: np.random.Generator, *, rel_x: float, rel_y: float, stance: str,
               yaw: float, pitch: float, yaw_rate: float, cameras: tuple[str, ...],
               occluded: bool, enabled: bool = True,
               on_carpet: Optional[Callable[[float, float], bool]] = None) -> Detection:
        """One frame's ball reading. Draws a fixed number of variates per call, so one
        robot's random stream does not depend on what it saw. ``on_carpet(rel_x, rel_y)``
        (robot frame) says whether a point is on the field's carpet (None: everywhere)."""
        c = self.cfg
        u_det, u_fp, u_fpd, u_fph = (float(v) for v in rng.random(4))
        n_d, n_h = rng.standard_normal(2)
        if not enabled:
            return Detection(False)
        d = math.hypot(rel_x, rel_y)
        b = math.atan2(rel_y, rel_x)
        cam = self.visible_camera(stance, yaw, pitch, d, b, cameras)
        if cam is not None and not (occluded and c.occlusion) and u_det < self.p_detect(d, yaw_rate):
            sd = c.sigma_d_rel * d + c.sigma_d_abs_mm
            sh = c.sigma_h_rad + c.blur_rad_per_rad_s * abs(yaw_rate)
            dm = d + sd * float(n_d)
            if c.stance_distance_bias:
                h = camera_height(stance, c.top)
                dm *= 1.0 + STANCE_BIAS_GAIN * (STAND_HEIGHT / h - 1.0)
            hm = wrap(b + sh * float(n_h))
            return Detection(True, max(1.0, dm), hm, cam)
        if u_fp < c.false_positive_rate:
            fcam = cameras[-1]
            half = 0.5 * (c.bottom if fcam == "bottom" else c.top).hfov_rad
            fd, fh = 300.0 + 2700.0 * u_fpd, wrap(yaw + half * (2 * u_fph - 1))
            if on_carpet is None or on_carpet(fd * math.cos(fh), fd * math.sin(fh)):
                return Detection(True, fd, fh, fcam, True)
        return Detection(False)

    def robots(self, rng: np.random.Generator, rel: list[tuple[float, float]], *, stance: str,
               yaw: float, pitch: float, yaw_rate: float, cameras: tuple[str, ...],
               enabled: bool = True) -> list[tuple[float, float]]:
        """One frame's robot sightings (distance mm, heading rad) of the robots at ``rel``
        (robot frame). Draws three variates per robot, seen or not."""
        c = self.cfg
        n = len(rel)
        u = rng.random(n)
        noise = rng.standard_normal((n, 2))
        if not enabled:
            return []
        out = []
        sh = c.sigma_h_rad + c.blur_rad_per_rad_s * abs(yaw_rate)
        for k, (x, y) in enumerate(rel):
            d = math.hypot(x, y)
            if d > c.robot_max_range_mm or u[k] >= c.robot_p_detect:
                continue
            b = math.atan2(y, x)
            if self.visible_camera(stance, yaw, pitch, d, b, cameras) is None:
                continue
            sd = c.sigma_d_rel * d + c.sigma_d_abs_mm
            out.append((max(1.0, d + sd * float(noise[k, 0])), wrap(b + sh * float(noise[k, 1]))))
        return out


class Odometer:
    """Cumulative robot-frame odometry with proportional noise on every increment."""

    def __init__(self, cfg: OdometryConfig) -> None:
        self.cfg = cfg
        self.forward = 0.0
        self.left = 0.0
        self.turn = 0.0

    def add(self, rng: np.random.Generator, df: float, dl: float, dth: float) -> None:
        n = rng.standard_normal(3)
        c = self.cfg
        self.forward += df * (1.0 + c.sigma_rel * float(n[0]))
        self.left += dl * (1.0 + c.sigma_rel * float(n[1]))
        self.turn += dth * (1.0 + c.turn_sigma_rel * float(n[2]))


class Head:
    """Head yaw/pitch servos moving at limited speed towards the commanded angles."""

    def __init__(self, cfg: BodyConfig) -> None:
        self.cfg = cfg
        self.yaw = 0.0
        self.pitch = 0.0
        self.yaw_rate = 0.0

    def move_towards(self, yaw: float, pitch: float, dt: float) -> None:
        c = self.cfg
        yaw = min(max(yaw, -c.head_yaw_limit), c.head_yaw_limit)
        pitch = min(max(pitch, c.head_pitch_min), c.head_pitch_max)
        dy = min(max(yaw - self.yaw, -c.head_yaw_rad_s * dt), c.head_yaw_rad_s * dt)
        dp = min(max(pitch - self.pitch, -c.head_pitch_rad_s * dt), c.head_pitch_rad_s * dt)
        self.yaw += dy
        self.pitch += dp
        self.yaw_rate = dy / dt


def scan_yaw(t: float, amplitude: float, period: float, phase: float = 0.0) -> float:
    """Triangle-wave sweep (constant head speed)."""
    s = ((t / period + phase) % 1.0)
    tri = 4 * s - 1 if s < 0.5 else 3 - 4 * s
    return amplitude * tri


def track_pitch(dist: float, stance: str, cam: CameraConfig) -> float:
    """Head pitch that puts a ground point at dist on the camera's optical axis."""
    return math.atan2(camera_height(stance, cam), max(dist, 50.0)) - cam.tilt_rad
