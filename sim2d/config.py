"""Every constant of the simulated world, sensors and agents, in one frozen config.

Units: mm, rad, s, mm/s, kg. Where a number comes from the report (Teh 2011) the section is
named; the rest are modelling choices documented in docs/sim2d.md.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from dataclasses import field as _field
from typing import Any

FPS = 30  # camera frame rate; one robot tick per camera frame
FRAME_NS = 1_000_000_000 // FPS  # nominal; frame k is at k * 1e9 // 30 ns exactly


def frame_time_ns(k: int) -> int:
    """Log time of frame k (integer ns, no drift)."""
    return k * 1_000_000_000 // FPS


@dataclass(frozen=True)
class BallConfig:
    deceleration_mm_s2: float = 400.0   # rolling friction as a linear deceleration (filters calibrate on it)
    elasticity: float = 1.0             # multiplied by the other shape's elasticity (pymunk)
    max_step_mm: float = 12.0           # sub-step so the ball moves at most this per sub-step (no tunnelling)
    min_substeps: int = 2


@dataclass(frozen=True)
class BodyConfig:
    robot_elasticity: float = 0.45      # ball off a robot's leg (soft)
    post_elasticity: float = 0.75       # ball off a post rebounds
    wall_elasticity: float = 0.5
    # stance transition durations (s); §4.2: squat fast, dive slower, get-up seconds
    t_stand_sit: float = 0.6
    t_sit_stand: float = 0.6
    t_squat: float = 0.25               # into the centre squat (§4.1.4: "much faster transition")
    t_squat_return: float = 0.9         # centre squat back to the goalie sit (§4.2.1)
    t_dive: float = 0.45                # falling part of the dive (§4.2.2: shrunk to two thirds)
    t_getup: float = 3.0                # get-up routine (§4.2.3)
    t_tall: float = 0.4
    t_kick: float = 0.7
    dive_reach_mm: float = 630.0        # §5.2: the dive reaches 63 cm to one side
    squat_return: str = "foot_forward"  # "foot_forward" (§4.2.1) or "naive"
    # walk engine (max speeds of the rUNSWift 2011 walk, roughly)
    walk_forward_mm_s: float = 150.0
    walk_left_mm_s: float = 100.0
    walk_turn_rad_s: float = 0.8
    head_yaw_rad_s: float = 4.0         # head servo speed limit
    head_pitch_rad_s: float = 3.0
    head_yaw_limit: float = 2.08
    head_pitch_min: float = -0.67       # looking up
    head_pitch_max: float = 0.51        # looking down


@dataclass(frozen=True)
class CameraConfig:
    name: str
    tilt_rad: float          # optical axis below the horizontal at head pitch 0
    hfov_rad: float
    vfov_rad: float
    height_offset_mm: float  # camera height relative to the top camera


@dataclass(frozen=True)
class VisionConfig:
    top: CameraConfig = field(default_factory=lambda: CameraConfig("top", 0.021, 1.063, 0.831, 0.0))
    bottom: CameraConfig = field(default_factory=lambda: CameraConfig("bottom", 0.693, 1.063, 0.831, -45.0))
    max_range_mm: float = 6500.0
    p_detect_near: float = 0.97         # detection probability at short range ...
    p_detect_far: float = 0.35          # ... falling linearly to this at max_range_mm
    near_range_mm: float = 1000.0
    sigma_d_rel: float = 0.05           # sigma_d = sigma_d_rel * d + sigma_d_abs
    sigma_d_abs_mm: float = 10.0
    sigma_h_rad: float = 0.02           # heading noise ...
    blur_rad_per_rad_s: float = 0.03    # ... plus this times the head's angular speed (§3.2.4)
    blur_miss_per_rad_s: float = 0.08   # detection probability lost per rad/s of head speed
    false_positive_rate: float = 0.003  # per frame
    stance_distance_bias: bool = False  # §6.1: kinematics calibrated only when standing
    occlusion: bool = True
    # robot detections (ours: the 2011 report has none; rUNSWift's detector's range and rate
    # are not in ../shared/ros2): a robot's feet in a camera's view (the ball's FOV and ground
    # band) within this range, seen with this probability, with the ball's distance and
    # heading noise; no occlusion, no false positives
    robot_max_range_mm: float = 4000.0
    robot_p_detect: float = 0.9


@dataclass(frozen=True)
class OdometryConfig:
    sigma_rel: float = 0.08             # proportional noise on each increment
    turn_sigma_rel: float = 0.08


@dataclass(frozen=True)
class LocalisationConfig:
    """The simulated pose estimate = truth + an error that random-walks with motion."""

    drift_rel: float = 0.06             # position error std per mm walked
    turn_drift_rel: float = 0.05        # heading error std per rad turned
    idle_sigma_mm: float = 0.0          # per-frame drift when still
    scan_gain: float = 0.12             # fraction of the error removed per frame a landmark is seen (localise scan)
    glimpse_gain: float = 0.01          # same, while not scanning (landmarks glimpsed while tracking)
    floor_mm: float = 40.0              # best achievable position error std
    floor_rad: float = 0.04
    reset_mm: float = 500.0             # error std after a dive or fall
    reset_rad: float = 0.6
    initial_mm: float = 60.0
    initial_rad: float = 0.05
    landmark_range_mm: float = 3500.0


@dataclass(frozen=True)
class CommsConfig:
    rate_hz: float = 5.0
    latency_mean_s: float = 0.08
    latency_sigma_s: float = 0.02
    latency_min_s: float = 0.01
    loss: float = 0.1


@dataclass(frozen=True)
class SimConfig:
    field: str = "spl2011"
    ball: BallConfig = _field(default_factory=BallConfig)
    body: BodyConfig = _field(default_factory=BodyConfig)
    vision: VisionConfig = _field(default_factory=VisionConfig)
    odometry: OdometryConfig = _field(default_factory=OdometryConfig)
    localisation: LocalisationConfig = _field(default_factory=LocalisationConfig)
    comms: CommsConfig = _field(default_factory=CommsConfig)


def with_overrides(cfg: SimConfig, **kw: Any) -> SimConfig:
    """``section__key=value`` overrides, e.g. ``vision__stance_distance_bias=True``."""
    for key, value in kw.items():
        section, _, name = key.partition("__")
        if not name:
            cfg = replace(cfg, **{section: value})
        else:
            cfg = replace(cfg, **{section: replace(getattr(cfg, section), **{name: value})})
    return cfg
