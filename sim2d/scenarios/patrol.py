"""Table 5.2's patrol test: balls rolled to random spots in our half; is the goalie in its
region's target, facing the ball?

Positions are relative to our goal line g (g = -3000 on the report's spl2011 field, where
they are the numbers below; -4500 on spl2020). The goalie (player 1) starts standing at the
centre target (g + 400, 0) and is never reset between trials (as in a game; its localisation
drifts and it must re-localise). Trial i (rng = default_rng([seed, i, 2000])): the ball is
placed at x ~ U(-300, 300), y ~ U(-1500, 1500) and rolled (at the speed that stops it there
under the 400 mm/s^2 rolling friction) to x ~ g + U(1100, 2600) (U(-1900, -400) on spl2011),
y ~ U(-1700, 1700): our half, outside the goalie's attack zone (§4.1.5: x < g + 1000 and
|y| < 1500, or within 800 mm). The goalie is judged on truth
``SETTLE_S`` = 12 s after the roll started:

- region: from the ball's heading seen from our goal centre (§4.1.2: left > 38 deg, centre
  within 33 deg, right < -38 deg; in a 33-38 deg band either neighbour counts);
- in position: within ``POS_TOL_MM`` = 200 mm of that region's target (§4.1.2's targets);
- facing: the ball within ``HEADING_TOL_DEG`` = 45 deg of the goalie's heading (§4.1.2's
  "range of 45 degrees");
- categories: correct (both), out_of_position (facing but not in position),
  incorrect_heading (in position but not facing), incorrect_both.
"""

from __future__ import annotations

import math

import numpy as np

from replay.core.geometry import wrap
from sim2d.engine import Simulation
from sim2d.scenarios.common import add_goalie, roll_to

SETTLE_S = 12.0
POS_TOL_MM = 200.0
HEADING_TOL_DEG = 45.0
# §4.1.2's targets as (distance in front of our goal line, y): (-2670, +-520) and (-2600, 0) on spl2011
TARGETS_FROM_GOAL = {"left": (330.0, 520.0), "centre": (400.0, 0.0), "right": (330.0, -520.0)}


def targets(goal_x: float = -3000.0) -> dict[str, tuple[float, float]]:
    return {r: (goal_x + dx, y) for r, (dx, y) in TARGETS_FROM_GOAL.items()}


TARGETS = targets()   # the report's field


def regions_for(bx: float, by: float, goal_x: float = -3000.0) -> list[str]:
    h = math.degrees(math.atan2(by, bx - goal_x))
    if h > 38.0:
        return ["left"]
    if h < -38.0:
        return ["right"]
    if abs(h) <= 33.0:
        return ["centre"]
    return ["centre", "left"] if h > 0 else ["centre", "right"]


def classify(gx: float, gy: float, gth: float, bx: float, by: float, goal_x: float = -3000.0) -> dict:
    regs = regions_for(bx, by, goal_x)
    tg = targets(goal_x)
    dists = {r: math.hypot(gx - tg[r][0], gy - tg[r][1]) for r in regs}
    region = min(dists, key=dists.get)
    pos_ok = dists[region] <= POS_TOL_MM
    bearing = math.degrees(wrap(math.atan2(by - gy, bx - gx) - gth))
    facing = abs(bearing) <= HEADING_TOL_DEG
    cat = ("correct" if facing else "incorrect_heading") if pos_ok else ("out_of_position" if facing else "incorrect_both")
    return {"region": region, "target_dist_mm": round(dists[region], 1), "ball_bearing_deg": round(bearing, 1),
            "category": cat}


def stage(sim: Simulation, *, trials: int = 12, progress=None) -> list[dict]:
    gx = -sim.world.field.length_mm / 2
    goalie = add_goalie(sim, x=gx + TARGETS_FROM_GOAL["centre"][0])
    sim.set_game("playing", "normal")
    out = []
    for i in range(trials):
        rng = np.random.default_rng([sim.seed, i, 2000])
        sim.reseed(i)
        x0, y0 = float(rng.uniform(-300, 300)), float(rng.uniform(-1500, 1500))
        x1, y1 = gx + float(rng.uniform(1100, 2600)), float(rng.uniform(-1700, 1700))
        roll_to(sim, x0, y0, x1, y1)
        sim.run(round(SETTLE_S * 30), progress=progress)
        b = goalie.body
        bx, by = sim.world.ball_xy
        res = classify(b.x, b.y, b.theta, bx, by, gx)
        d = goalie.outputs.decision
        res.update({"trial": i, "ball_x_mm": round(bx, 1), "ball_y_mm": round(by, 1),
                    "goalie_x_mm": round(b.x, 1), "goalie_y_mm": round(b.y, 1),
                    "goalie_theta_deg": round(math.degrees(b.theta), 1),
                    "state": d.state if d is not None else None})
        out.append(res)
    return out


CATEGORIES = ("correct", "out_of_position", "incorrect_heading", "incorrect_both")


def summarise(trials: list[dict]) -> dict:
    s = {"trials": len(trials)}
    for c in CATEGORIES:
        s[c] = sum(t["category"] == c for t in trials)
    return s


def line(s: dict) -> str:
    return (f"patrol: correct {s['correct']}/{s['trials']}, out of position {s['out_of_position']}, "
            f"incorrect heading {s['incorrect_heading']}, both {s['incorrect_both']}")
