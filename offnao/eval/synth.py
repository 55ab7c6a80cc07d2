"""A small seeded generator of true ball trajectories and noisy polar detections.

Used to calibrate the ``physical`` preset (filters/calibrate.py) and by the tests, until the
simulator's logs exist. Not a step: it draws from ``numpy.random.default_rng(seed)``, so the
same seed gives the same ticks. The detection noise is the model the simulator uses for its
vision (docs/filters.md): sigma_d = 0.05 d + 10 mm, sigma_h = 0.02 rad + head_blur_s * head
angular speed; a detection is missed with probability ``p_miss``.

Kinds: ``stationary`` (ball still), ``rolling`` (ball rolling from the start with a linear
deceleration of ``decel_mm_s2`` until it stops), ``kicked`` (still, then kicked at a random
time). The robot stands at the field origin facing +x, so robot frame = field frame.
"""

from __future__ import annotations

import math

import numpy as np

from filters.config import FilterConfig
from replay.core import records as r
from replay.core.geometry import wrap
from replay.core.tick import Tick

KINDS = ("stationary", "rolling", "kicked")
FRAME_NS = 33_333_333                          # 30 Hz


def roll(p: np.ndarray, v: np.ndarray, dt: float, decel: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact linear-deceleration roll for dt seconds (stops, never reverses)."""
    speed = float(np.hypot(*v))
    if speed <= 0.0:
        return p, v
    t = min(dt, speed / decel) if decel > 0 else dt
    u = v / speed
    p = p + u * (speed * t - 0.5 * decel * t * t)
    v = u * max(speed - decel * dt, 0.0) if decel > 0 else v
    return p, v


def trajectory(kind: str, seed: int, seconds: float = 6.0, decel_mm_s2: float = 400.0,
               p_miss: float = 0.05, head_yaw=None, cfg: FilterConfig | None = None,
               robot: int = 1) -> tuple[list[Tick], np.ndarray]:
    """Ticks and the truth (n, 4) array of x, y, vx, vy (robot frame, mm and mm/s).

    ``head_yaw``: optional function of time (s) -> head yaw (rad), for head-scan tests.
    """
    if kind not in KINDS:
        raise ValueError(f"unknown kind {kind!r}")
    cfg = cfg or FilterConfig()
    rng = np.random.default_rng(seed)
    d0, h0 = rng.uniform(500.0, 4000.0), rng.uniform(-1.0, 1.0)
    p = np.array([d0 * math.cos(h0), d0 * math.sin(h0)])
    v = np.zeros(2)
    speed, ang = rng.uniform(400.0, 2500.0), rng.uniform(-math.pi, math.pi)
    kick_at = rng.uniform(1.0, 3.0) if kind == "kicked" else (0.0 if kind == "rolling" else math.inf)
    n = int(round(seconds * 30.0))
    ticks, truth = [], np.zeros((n, 4))
    pose = r.RobotPose(x_mm=0.0, y_mm=0.0, theta_rad=0.0, cov=[[100.0, 0, 0], [0, 100.0, 0], [0, 0, 1e-4]])
    odo = r.Odometry(forward_mm=0.0, left_mm=0.0, turn_rad=0.0)
    prev_yaw = head_yaw(0.0) if head_yaw else 0.0
    for i in range(n):
        t = i * FRAME_NS * 1e-9
        if i > 0:
            p, v = roll(p, v, FRAME_NS * 1e-9, decel_mm_s2)
        if t >= kick_at:
            v = speed * np.array([math.cos(ang), math.sin(ang)])
            kick_at = math.inf
        truth[i] = (p[0], p[1], v[0], v[1])
        yaw = head_yaw(t) if head_yaw else 0.0
        omega = abs(yaw - prev_yaw) / (FRAME_NS * 1e-9) if i > 0 else 0.0
        prev_yaw = yaw
        d, h = float(np.hypot(*p)), math.atan2(p[1], p[0])
        sd = cfg.sigma_d_frac * d + cfg.sigma_d_mm
        sh = cfg.sigma_h_rad + cfg.head_blur_s * omega
        dn, hn = rng.normal(0.0, sd), rng.normal(0.0, sh)
        seen = bool(rng.uniform() >= p_miss)
        vision = (r.VisionBall(frame=i, seen=True, distance_mm=max(d + dn, 1.0),
                               heading_rad=wrap(h + hn), camera="top")
                  if seen else r.VisionBall(frame=i, seen=False))
        ticks.append(Tick(robot=robot, frame=i, time_ns=i * FRAME_NS, vision=vision, odometry=odo,
                          head=r.HeadAngles(yaw_rad=yaw, pitch_rad=0.3), pose=pose))
    return ticks, truth
