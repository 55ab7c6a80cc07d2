"""§5.2's penalty experiment: the penalty goalie (§4.3) against a striker at the penalty spot.

Per shot i (rng = default_rng([seed, i, 2000])): the goalie is placed standing at the centre
of the goal (x = goal line + 80 mm) facing the field, the ball on the penalty spot, the
kicker 350 mm behind it; ``/game`` goes ``set`` for 1 s (the behaviour resets its penalty
block on it), then ``playing``; the kicker walks up and kicks at 1.5 s. The kick aims between
the goalie and a post: side left/right with p = 1/2, target y = side * U(200, 650) mm on the
goal line (the goalie covers +-100 mm standing, the posts' inner edges are at +-700 mm),
speed U(1700, 2300) mm/s, direction noise N(0, 0.04 rad). Outcome: the aimed
direction from the goalie's view (where the launched ball would cross the goalie's line:
centre if |y| <= 170 mm, the centre squat's half width), the goalie's first block action
(``none`` if it never blocked), saved = the ball did not wholly cross the goal line between
the posts within 6 s of the kick; on_target = the launched line crosses the goal line
between the posts (a wide shot is not a goal, so it counts as saved, and is reported as wide).
"""

from __future__ import annotations

import math

import numpy as np

from sim2d.engine import Simulation
from sim2d.scenarios.common import PenaltyKicker, add_goalie, first_block

SET_S = 1.0
KICK_AT_S = 1.5
TIMEOUT_S = 6.0
CENTRE_HALF_WIDTH = 170.0
AIM_MIN_MM, AIM_MAX_MM = 200.0, 650.0  # §5.2: "between the goalie and the goal posts"


def stage(sim: Simulation, *, shots: int = 10, progress=None) -> list[dict]:
    f = sim.world.field
    gx = -f.length_mm / 2
    spot = (gx + f.penalty_spot_mm, 0.0)
    goalie = add_goalie(sim)
    kicker = PenaltyKicker()
    striker = sim.add_scripted(1, spot[0] + 350.0, 0.0, math.pi, kicker)
    sim.set_game("set", "penalty_shootout")
    out = []
    for i in range(shots):
        rng = np.random.default_rng([sim.seed, i, 2000])
        sim.reseed(i)
        side = 1.0 if rng.random() < 0.5 else -1.0
        ty = side * float(rng.uniform(AIM_MIN_MM, AIM_MAX_MM))
        speed = float(rng.uniform(1700.0, 2300.0))
        a = math.atan2(ty - spot[1], gx - spot[0]) + 0.04 * float(rng.standard_normal())
        vel = (speed * math.cos(a), speed * math.sin(a))
        goalie.body.teleport(gx + 80.0, 0.0, 0.0, "stand")
        goalie.walk.set(None)
        striker.body.teleport(spot[0] + 350.0, 0.0, math.pi, "stand")
        striker.walk.set(None)
        sim.world.place_ball(*spot)
        sim.set_game("set")
        sim.run(round(SET_S * 30), progress=progress)
        sim.set_game("playing")
        t0 = sim.t
        kicker.arm(vel, t0 + KICK_AT_S - SET_S)
        block = None
        scored = False
        kicked_at = None
        for _ in range(round((KICK_AT_S - SET_S + TIMEOUT_S + 1.0) * 30)):
            sim.run(1, progress=progress)
            if kicker.kicked and kicked_at is None and sim.world.ball_v != (0.0, 0.0):
                kicked_at = sim.t
            if kicked_at is not None:
                block = block or first_block(sim)
                if sim.world.ball_in_goal(-1.0):
                    scored = True
                    # log the ball inside the goal: truth is logged before each physics
                    # step, so without this frame a fast ball's crossing never is
                    sim.run(1, progress=progress)
                    break
                if sim.t - kicked_at > TIMEOUT_S:
                    break
        goalie_x = gx + 80.0
        y_cross = spot[1] + (goalie_x - spot[0]) * math.tan(a - math.pi) if abs(math.cos(a)) > 1e-6 else 0.0
        aimed = "centre" if abs(y_cross) <= CENTRE_HALF_WIDTH else ("left" if y_cross > 0 else "right")
        y_line = spot[1] + (gx - spot[0]) * math.tan(a - math.pi) if abs(math.cos(a)) > 1e-6 else 0.0
        on_target = abs(y_line) < f.goal_post_y_mm
        out.append({"shot": i, "aimed": aimed, "aim_y_mm": round(y_cross, 1), "speed_mm_s": round(speed, 1),
                    "goalie_action": block or "none", "saved": not scored, "on_target": on_target,
                    "kicked": kicked_at is not None})
    return out


def summarise(trials: list[dict]) -> dict:
    saved = sum(t["saved"] for t in trials)
    table = {}
    for d in ("left", "centre", "right"):
        rows = [t for t in trials if t["aimed"] == d]
        table[d] = {"kicks": len(rows),
                    "dives": sum(t["goalie_action"].startswith("dive") for t in rows),
                    "squats": sum(t["goalie_action"] == "squat" for t in rows),
                    "saved": sum(t["saved"] for t in rows)}
    wide = sum(not t.get("on_target", True) for t in trials)
    return {"shots": len(trials), "saved": saved, "wide": wide, "by_direction": table}


def line(s: dict) -> str:
    wide = f" ({s['wide']} wide)" if s.get("wide") else ""
    return f"penalty: saved {s['saved']}/{s['shots']}{wide}"
