"""Small constructors of the goalie's input records, for tests and hand-made scenarios.

Not used by the step itself. `ball(...)` builds a BallEstimate from a robot-relative
position and velocity (and the field position from the given pose), `tick(...)` a Tick.
"""

from __future__ import annotations

import math
from typing import Optional, Sequence

from replay.core import records as r
from replay.core.geometry import rotate, to_field, to_robot
from replay.core.tick import Tick

FPS = 30
FRAME_NS = 1_000_000_000 // FPS

_I4 = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
_I2 = [[1.0, 0.0], [0.0, 1.0]]


def pose(x: float = -2600.0, y: float = 0.0, theta: float = 0.0, sd_mm: float = 50.0,
         sd_rad: float = 0.05) -> r.RobotPose:
    """A pose with var_x = var_y = sd_mm^2 / 2 (so sqrt(var_x + var_y) = sd_mm)."""
    v = sd_mm * sd_mm / 2.0
    return r.RobotPose(x_mm=float(x), y_mm=float(y), theta_rad=float(theta),
                       cov=[[v, 0.0, 0.0], [0.0, v, 0.0], [0.0, 0.0, sd_rad * sd_rad]])


def ball(x: float = 1000.0, y: float = 0.0, vx: float = 0.0, vy: float = 0.0, *, frame: int = 0,
         mode: Optional[str] = None, seen: bool = True, frames_since_seen: int = 0,
         valid: bool = True, at: Optional[r.RobotPose] = None) -> r.BallEstimate:
    """A robot-relative ball; mode defaults to moving when the speed is above 1 mm/s."""
    if mode is None:
        mode = "moving" if math.hypot(vx, vy) > 1.0 else "stationary"
    p = at if at is not None else pose()
    fx, fy = to_field(x, y, p.x_mm, p.y_mm, p.theta_rad)
    return r.BallEstimate(
        frame=frame, mode=mode, weight=1.0, x_mm=float(x), y_mm=float(y),
        vx_mm_s=float(vx), vy_mm_s=float(vy), cov=[row[:] for row in _I4],
        moving=r.ModeEstimate(x=[float(x), float(y), float(vx), float(vy)], cov=[row[:] for row in _I4]),
        stationary=r.ModeEstimate(x=[float(x), float(y)], cov=[row[:] for row in _I2]),
        seen=seen, frames_since_seen=frames_since_seen, field_x_mm=float(fx), field_y_mm=float(fy),
        valid=valid)


def ball_at_field(fx: float, fy: float, at: r.RobotPose, vx: float = 0.0, vy: float = 0.0,
                  **kw) -> r.BallEstimate:
    """A ball at a field position with a field-frame velocity, seen from pose `at`
    (stationary unless it moves or `mode` says otherwise)."""
    rx, ry = to_robot(fx, fy, at.x_mm, at.y_mm, at.theta_rad)
    rvx, rvy = rotate(vx, vy, -at.theta_rad)
    return ball(rx, ry, rvx, rvy, at=at, **kw)


def lost_ball(frames: int = 1000, frame: int = 0) -> r.BallEstimate:
    return ball(0.0, 0.0, frame=frame, seen=False, frames_since_seen=frames, valid=False)


def team(x: float = 0.0, y: float = 0.0, valid: bool = False, frame: int = 0) -> r.TeamBall:
    return r.TeamBall(frame=frame, x_mm=float(x), y_mm=float(y), var_mm2=1e4,
                      contributors=[2] if valid else [], valid=valid)


def tick(frame: int = 0, *, at: Optional[r.RobotPose] = None, stance: Optional[str] = "stand",
         state: str = "playing", phase: str = "normal", no_pose: bool = False,
         time_ns: Optional[int] = None, team_rx: Sequence[r.TeamPacket] = ()) -> Tick:
    return Tick(robot=1, frame=frame, time_ns=frame * FRAME_NS if time_ns is None else time_ns,
                vision=r.VisionBall(frame=frame, seen=True),
                pose=None if no_pose else (at if at is not None else pose()),
                motion=None if stance is None else r.MotionState(stance=stance),
                info=r.RobotInfo(player=1, team=1, role="goalie"),
                game=r.GameState(state=state, phase=phase), team_rx=tuple(team_rx))
