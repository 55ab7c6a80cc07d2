"""§5.1's team-ball experiment: R2's vision is off; it tracks the ball with its head from the
team ball alone while the ball is rolled around in its view.

Our goalie (player 1) stands in its goal as usual. R1 = player 2 at (0, 1000) facing -y,
vision on, tracking its own ball; R2 = player 3 at (0, -1000) facing +y, vision off, pose
hard-coded (perfect localisation, as in the report), head pointed at the team ball. Every
``ROLL_S`` s the ball (rng = default_rng([seed, roll, 2000])) is rolled from where it lies to a
random spot in x, y in [-800, 800] x [-500, 500]. Per frame: R2's bearing error to the true
ball using the team ball (``with_team_ball``) and using its own ball estimate
(``without_team_ball``, None while that estimate is invalid), and R2's head-yaw error.
"""

from __future__ import annotations

import math

import numpy as np

from replay.core.geometry import wrap
from sim2d.agents import StillControl
from sim2d.engine import Simulation
from sim2d.scenarios.common import add_goalie, roll_to

ROLL_S = 4.0


def _bearing_err(est_fx, est_fy, b, bx, by):
    true = math.atan2(by - b.y, bx - b.x)
    est = math.atan2(est_fy - b.y, est_fx - b.x)
    return abs(wrap(est - true))


def stage(sim: Simulation, *, seconds: float = 20.0, progress=None) -> list[dict]:
    add_goalie(sim)
    sim.add_robot(2, "supporter", 0.0, 1000.0, -math.pi / 2, StillControl(False))
    r2 = sim.add_robot(3, "supporter", 0.0, -1000.0, math.pi / 2, StillControl(True),
                       vision_on=False, perfect_localisation=True)
    sim.set_game("playing", "normal")
    sim.world.place_ball(0.0, 0.0)
    out = []
    frames = round(seconds * 30)
    roll = 0
    for k in range(frames):
        if k % round(ROLL_S * 30) == round(ROLL_S * 15):
            rng = np.random.default_rng([sim.seed, roll, 2000])
            roll += 1
            x0, y0 = sim.world.ball_xy
            roll_to(sim, x0, y0, float(rng.uniform(-800, 800)), float(rng.uniform(-500, 500)))
        sim.run(1, progress=progress)
        o, b = r2.outputs, r2.body
        bx, by = sim.world.ball_xy
        true_rel = math.atan2(*reversed(b.to_robot(bx, by)))
        row = {"frame": k, "with_team_ball": None, "without_team_ball": None,
               "head_yaw_err": abs(wrap(r2.head.yaw - true_rel))}
        if o.team_ball.valid:
            row["with_team_ball"] = _bearing_err(o.team_ball.x_mm, o.team_ball.y_mm, b, bx, by)
        if o.ball.valid and o.ball.frames_since_seen < 60:
            row["without_team_ball"] = _bearing_err(o.ball.field_x_mm, o.ball.field_y_mm, b, bx, by)
        out.append(row)
    return out


def _median(xs):
    xs = sorted(x for x in xs if x is not None)
    return float(xs[len(xs) // 2]) if xs else None


def summarise(trials: list[dict]) -> dict:
    w = [t["with_team_ball"] for t in trials]
    wo = [t["without_team_ball"] for t in trials]
    return {"frames": len(trials),
            "with_team_ball_frames": sum(x is not None for x in w),
            "without_team_ball_frames": sum(x is not None for x in wo),
            "median_bearing_err_team_rad": _median(w),
            "median_bearing_err_own_rad": _median(wo),
            "median_head_yaw_err_rad": _median(t["head_yaw_err"] for t in trials),
            "head_within_15deg": sum(t["head_yaw_err"] < math.radians(15) for t in trials)}


def line(s: dict) -> str:
    m = s["median_bearing_err_team_rad"]
    h = s["median_head_yaw_err_rad"]
    ms = "n/a" if m is None else f"{math.degrees(m):.1f} deg"
    return (f"teamball: R2 (no vision) had a team ball in {s['with_team_ball_frames']}/{s['frames']} frames, "
            f"median bearing error {ms}, head within 15 deg of the ball in {s['head_within_15deg']} frames "
            f"(median head error {math.degrees(h):.1f} deg); own estimate in {s['without_team_ball_frames']} frames")
