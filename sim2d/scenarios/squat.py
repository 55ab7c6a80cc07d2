"""§5.2's centre-squat test: ball at 3 cm intervals across the stance, 3 tries each, the
return to the goalie sit in each variant (``naive``: feet slide together; ``foot_forward``:
§4.2.1's new transition).

A motion test: the goalie (player 1) is a body only (no pipeline; the log holds truth and
/game). Per test: the goalie is placed in the centre squat at (-2900, 0) facing the field,
the ball at rest against its shins at robot-frame y = offset (offsets -150..150 mm every
30 mm; where the ball would overlap a foot it is placed just in front of it) with a
U(-2, 2) mm jitter per try (rng = default_rng([seed, test, 2000])), then ``sit`` is
requested. Judged over 7 s from the request: ``held`` if the ball stayed in the sit's pocket
between the feet for more than 5 s; ``shot_forward`` if it ended more than 250 mm in front of
the robot; ``neither`` otherwise.
"""

from __future__ import annotations

import numpy as np

from sim2d import bodies
from sim2d.agents import ScriptedRobot, Walk
from sim2d.config import with_overrides
from sim2d.engine import Simulation

OFFSETS = [30.0 * (i - 5) for i in range(11)]
TRIES = 3
JUDGE_S = 7.0
HELD_S = 5.0
FORWARD_MM = 250.0


class _Idle:
    def act(self, robot, t):
        pass


def stage(sim: Simulation, *, variant: str = "both", progress=None) -> list[dict]:
    variants = ["naive", "foot_forward"] if variant == "both" else [variant]
    x0 = -sim.world.field.length_mm / 2 + 100.0
    body = sim.world.add_robot(1, x0, 0.0, 0.0, "squat")
    holder = ScriptedRobot(sim, 1, body, _Idle())
    sim.scripted[1] = holder
    sim.set_game("playing", "normal")
    r = sim.world.field.ball_radius_mm
    out = []
    test = 0
    for var in variants:
        body.motion.cfg = with_overrides(sim.cfg, body__squat_return=var).body
        for off in OFFSETS:
            for k in range(TRIES):
                rng = np.random.default_rng([sim.seed, test, 2000])
                jx, jy = (float(v) for v in rng.uniform(-2.0, 2.0, 2))
                body.teleport(x0, 0.0, 0.0, "squat")
                holder.walk = Walk()
                bx = bodies.SQUAT.box[1] + r + 1.0
                if abs(off) + r > bodies.SQUAT_POCKET_HALF_Y:  # would overlap a foot: in front of it
                    bx = bodies.SQUAT.lfoot[0] + bodies.FOOT_HALF_X + r + 1.0
                sim.world.place_ball(x0 + bx + jx, off + jy)
                sim.run(3, progress=progress)
                body.motion.request("sit", sim.t)
                t0 = sim.t
                in_pocket_since = None
                held = False
                while sim.t - t0 < JUDGE_S:
                    sim.run(1, progress=progress)
                    rx, ry = body.to_robot(*sim.world.ball_xy)
                    p = bodies.SIT_POCKET
                    inside = p[0] <= rx <= p[1] and p[2] <= ry <= p[3]
                    if inside:
                        in_pocket_since = sim.t if in_pocket_since is None else in_pocket_since
                        if sim.t - in_pocket_since > HELD_S:
                            held = True
                    else:
                        in_pocket_since = None
                rx, ry = body.to_robot(*sim.world.ball_xy)
                outcome = "held" if held else ("shot_forward" if rx > FORWARD_MM else "neither")
                out.append({"test": test, "variant": var, "offset_mm": off, "try": k, "outcome": outcome,
                            "final_rel_x_mm": round(rx, 1), "final_rel_y_mm": round(ry, 1)})
                test += 1
    return out


def summarise(trials: list[dict]) -> dict:
    s: dict = {"tests": len(trials)}
    for var in sorted({t["variant"] for t in trials}):
        rows = [t for t in trials if t["variant"] == var]
        s[var] = {o: sum(t["outcome"] == o for t in rows) for o in ("held", "shot_forward", "neither")}
    return s


def line(s: dict) -> str:
    parts = [f"{v}: held {c['held']}, shot forward {c['shot_forward']}, neither {c['neither']}"
             for v, c in s.items() if isinstance(c, dict)]
    return f"squat ({s['tests']} tests): " + "; ".join(parts)
