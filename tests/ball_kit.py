"""Ball-estimate records for the filter and team-ball tests."""

from __future__ import annotations

from replay.core import records as r


def est(fx, fy, var=100.0, x=1000.0, y=0.0, valid=True, seen=True) -> r.BallEstimate:
    """A stationary estimate at (x, y) in the robot frame, (fx, fy) in the field, variance var."""
    cov = [[var, 0.0], [0.0, var]]
    m = r.ModeEstimate(x=[x, y, 0.0, 0.0], cov=[[var, 0, 0, 0], [0, var, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])
    return r.BallEstimate(frame=0, mode="stationary", weight=0.0, x_mm=x, y_mm=y, vx_mm_s=0.0, vy_mm_s=0.0,
                          cov=cov, moving=m, stationary=r.ModeEstimate(x=[x, y], cov=cov), seen=seen,
                          frames_since_seen=0 if seen else 30, field_x_mm=fx, field_y_mm=fy, valid=valid)


def no_ball_yet(frame, field_x_mm, field_y_mm, **kw) -> r.BallEstimate:
    """The output before the first detection: invalid, every number 0, at the robot's pose."""
    z4, z2 = [[0.0] * 4 for _ in range(4)], [[0.0] * 2 for _ in range(2)]
    return r.BallEstimate(frame=frame, mode="stationary", weight=0.0, x_mm=0.0, y_mm=0.0, vx_mm_s=0.0, vy_mm_s=0.0,
                          cov=z2, moving=r.ModeEstimate(x=[0.0] * 4, cov=z4),
                          stationary=r.ModeEstimate(x=[0.0, 0.0], cov=z2), seen=False, frames_since_seen=1,
                          field_x_mm=field_x_mm, field_y_mm=field_y_mm, valid=False, **kw)
