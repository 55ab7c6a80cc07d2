"""A short match: our goalie and two (up to four: ``players``) field players against three
scripted opponents.

Ours: goalie player 1 (closed loop), players 2-3 (2-5) run the pipeline (ball, team ball) and
behaviour's striker skill on their own estimates, attacking +x. Opponents (team 1, truth
only, logged as /truth/robot/6..8) run the same skill on the true ball towards our goal
(-3000, 0), with short dribble kicks far from it and shots near it. Game states: initial
(1 s), ready (1 s), set (1 s), playing; after a goal, set for 2 s with everyone back at
kick-off positions; finished at the end. A ball over a touch line is put back 200 mm
inside; over a goal line outside the posts, to the nearest corner of the goal box.
"""

from __future__ import annotations

import math

import numpy as np

from sim2d.agents import StrikerControl
from sim2d.engine import Simulation
from sim2d.scenarios.common import GOALIE, ScriptedStriker, add_goalie, first_block

OURS = {GOALIE: (-2900.0, 0.0, 0.0), 2: (-1200.0, 600.0, 0.0), 3: (-600.0, -500.0, 0.0),
        4: (-1800.0, -1000.0, 0.0), 5: (-400.0, 1200.0, 0.0)}
MAX_PLAYERS = len(OURS)
THEIRS = {1: (1200.0, -400.0, math.pi), 2: (600.0, 500.0, math.pi), 3: (2000.0, 0.0, math.pi)}


def _kickoff(sim: Simulation) -> None:
    for p, (x, y, th) in OURS.items():
        if p not in sim.robots:
            continue
        rob = sim.robots[p]
        rob.body.teleport(x, y, th, "stand")
        rob.walk.set(None)
    for p, (x, y, th) in THEIRS.items():
        sr = sim.scripted[5 + p]
        sr.body.teleport(x, y, th, "stand")
        sr.walk.set(None)
    sim.world.place_ball(0.0, 0.0)


def stage(sim: Simulation, *, minutes: float = 1.0, players: int = 3, progress=None) -> list[dict]:
    if not 2 <= players <= MAX_PLAYERS:
        raise ValueError(f"match: players must be 2..{MAX_PLAYERS}, not {players}")
    f = sim.world.field
    hl, hw = f.length_mm / 2, f.width_mm / 2
    add_goalie(sim, *OURS[GOALIE][:2])
    for p in range(2, players + 1):
        x, y, th = OURS[p]
        sim.add_robot(p, "striker", x, y, th, StrikerControl((hl, 0.0)))
    for p, (x, y, th) in THEIRS.items():
        sim.add_scripted(p, x, y, th, ScriptedStriker(np.random.default_rng([sim.seed, 0, 3000 + p]), (-hl, 0.0)))
    _kickoff(sim)
    for state in ("initial", "ready", "set"):
        sim.set_game(state, "normal")
        sim.run(30, progress=progress)
    sim.set_game("playing")
    events: list[dict] = []
    score = [0, 0]
    end = sim.t + 60.0 * minutes
    blocks = 0
    last_block = None
    while sim.t < end:
        sim.run(1, progress=progress)
        blk = first_block(sim)
        if blk and blk != last_block:
            blocks += 1
            events.append({"t_s": round(sim.t, 2), "event": blk})
        last_block = blk
        bx, by = sim.world.ball_xy
        scored = 1 if sim.world.ball_in_goal(-1.0) else (0 if sim.world.ball_in_goal(1.0) else None)
        if scored is not None:
            score[scored] += 1
            events.append({"t_s": round(sim.t, 2), "event": "goal", "team": scored})
            sim.set_game("set")
            _kickoff(sim)
            sim.run(60, progress=progress)
            sim.set_game("playing")
        elif abs(by) > hw + 50.0:
            sim.world.place_ball(bx, math.copysign(hw - 200.0, by))
        elif abs(bx) > hl + 50.0 and abs(by) >= f.goal_post_y_mm:
            sim.world.place_ball(math.copysign(hl - f.box_depth_mm, bx), math.copysign(f.box_width_mm / 2, by))
    sim.set_game("finished")
    sim.run(1, progress=progress)
    events.append({"t_s": round(sim.t, 2), "event": "final", "score": list(score), "blocks": blocks})
    return events


def summarise(trials: list[dict]) -> dict:
    final = trials[-1]
    return {"score_ours": final["score"][0], "score_theirs": final["score"][1],
            "goalie_blocks": final["blocks"], "events": len(trials)}


def line(s: dict) -> str:
    return f"match: {s['score_ours']}-{s['score_theirs']}, goalie blocks {s['goalie_blocks']}"
