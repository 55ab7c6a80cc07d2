"""Goalie step cost per call, three typical situations (best of 7 x 500 calls)."""

from __future__ import annotations

import time


def _inputs():
    from replay.core import records as r
    from replay.core.geometry import to_field
    from replay.core.tick import Tick

    pose = r.RobotPose(x_mm=-2600.0, y_mm=0.0, theta_rad=0.0,
                       cov=[[1250.0, 0.0, 0.0], [0.0, 1250.0, 0.0], [0.0, 0.0, 0.0025]])
    i4 = [[1.0 if i == j else 0.0 for j in range(4)] for i in range(4)]
    i2 = [[1.0, 0.0], [0.0, 1.0]]

    def ball(x, y, vx=0.0, vy=0.0, seen=True, since=0):
        fx, fy = to_field(x, y, pose.x_mm, pose.y_mm, pose.theta_rad)
        return r.BallEstimate(frame=5, mode="moving" if abs(vx) + abs(vy) > 1 else "stationary", weight=1.0,
                              x_mm=x, y_mm=y, vx_mm_s=vx, vy_mm_s=vy, cov=i4,
                              moving=r.ModeEstimate(x=[x, y, vx, vy], cov=i4), stationary=r.ModeEstimate(x=[x, y], cov=i2),
                              seen=seen, frames_since_seen=since, field_x_mm=fx, field_y_mm=fy, valid=seen)

    def tick(stance):
        return Tick(robot=1, frame=5, time_ns=5 * 33_333_333, vision=r.VisionBall(frame=5, seen=True), pose=pose,
                    motion=r.MotionState(stance=stance), info=r.RobotInfo(player=1, team=1, role="goalie"),
                    game=r.GameState(state="playing", phase="normal"), team_rx=())

    team = r.TeamBall(frame=5, x_mm=0.0, y_mm=0.0, var_mm2=1e4, contributors=[], valid=False)
    return team, {
        "defend, ball rolling in": (tick("sit"), ball(1300.0, 300.0, -900.0, -100.0)),
        "patrol, ball in our half": (tick("stand"), ball(1100.0, 1500.0, 300.0, 0.0)),
        "find ball": (tick("stand"), ball(0.0, 0.0, seen=False, since=1000)),
    }


def measure(repeats: int = 7) -> dict[str, float]:
    """Microseconds per goalie_step call, by situation."""
    from behaviour.config import behaviour_preset
    from behaviour.goalie import goalie_step

    cfg = behaviour_preset("physical")
    team, cases = _inputs()
    out = {}
    for name, (tick, ball) in cases.items():
        m, _ = goalie_step(None, tick, ball, team, cfg)
        best = float("inf")
        for _ in range(repeats):
            t0 = time.perf_counter()
            for _ in range(500):
                goalie_step(m, tick, ball, team, cfg)
            best = min(best, (time.perf_counter() - t0) / 500)
        out[name] = round(best * 1e6, 2)
    return out
