"""Pieces the scenarios share: placing our goalie, scripted skills on the true ball."""

from __future__ import annotations

import math
from typing import Optional

import numpy as np

from sim2d.agents import GoalieControl
from sim2d.engine import Simulation

GOALIE = 1  # our goalie is player 1 in every scenario (the SPL convention)


def add_goalie(sim: Simulation, x: Optional[float] = None, y: float = 0.0, theta: float = 0.0,
               stance: str = "stand"):
    f = sim.world.field
    if x is None:
        x = -f.length_mm / 2 + 80.0
    return sim.add_robot(GOALIE, "goalie", x, y, theta, GoalieControl(), stance=stance)


def roll_to(sim: Simulation, x0: float, y0: float, x1: float, y1: float) -> None:
    """Place the ball at (x0, y0) and roll it so it stops at (x1, y1) on an open field."""
    d = math.hypot(x1 - x0, y1 - y0)
    v = math.sqrt(2.0 * sim.cfg.ball.deceleration_mm_s2 * d)
    a = math.atan2(y1 - y0, x1 - x0)
    sim.world.place_ball(x0, y0, v * math.cos(a), v * math.sin(a))


class PenaltyKicker:
    """Walks up to the ball from behind and kicks it once at ``velocity`` at ``kick_at`` s."""

    def __init__(self) -> None:
        self.velocity: Optional[tuple[float, float]] = None
        self.kick_at = math.inf
        self.kicked = False

    def arm(self, velocity: tuple[float, float], kick_at: float) -> None:
        self.velocity, self.kick_at, self.kicked = velocity, kick_at, False

    def act(self, robot, t: float) -> None:
        b = robot.body
        bx, by = robot.sim.world.ball_xy
        rx, _ = b.to_robot(bx, by)
        if not self.kicked and t >= self.kick_at - 0.8 and rx > 190.0:
            from replay.core.records import WalkCommand
            robot.walk.set(WalkCommand(forward_mm=rx - 180.0, left_mm=0.0, turn_rad=0.0))
            b.motion.request("walk", t)
        if not self.kicked and t >= self.kick_at and b.motion.can_walk:
            robot.walk.set(None)
            robot.kick_velocity = self.velocity
            b.motion.request("kick_forward", t)
            self.kicked = True


class ScriptedStriker:
    """An opponent: behaviour's striker skill on the true pose and ball, towards our goal;
    short dribble kicks far from the goal, shots near it (speed and direction noise)."""

    def __init__(self, rng: np.random.Generator, target=(-3000.0, 0.0)) -> None:
        self.rng = rng
        self.memory = None
        self.target = target

    def act(self, robot, t: float) -> None:
        from behaviour.striker import striker_step
        sim, b = robot.sim, robot.body
        if sim.game.state != "playing":
            robot.walk.set(None)
            return
        bxy, bv = sim.world.ball_xy, sim.world.ball_v
        self.memory, cmd = striker_step(self.memory, (b.x, b.y, b.theta), bxy, bv, self.target,
                                        sim.skill_cfg)
        if cmd.kick and b.motion.can_walk:
            dist = math.hypot(bxy[0] - self.target[0], bxy[1] - self.target[1])
            speed = (2000.0 if dist < 2500.0 else 800.0) * (1.0 + 0.15 * float(self.rng.standard_normal()))
            a = b.theta + (cmd.kick_dir_rad or 0.0) + 0.1 * float(self.rng.standard_normal())
            robot.walk.set(None)
            robot.kick_velocity = (speed * math.cos(a), speed * math.sin(a))
            b.motion.request("kick_forward", t)
        else:
            robot.walk.set(cmd.walk)
            b.motion.request("walk", t)


def first_block(sim: Simulation) -> Optional[str]:
    rob = sim.robots.get(GOALIE)
    d = rob.outputs.decision if rob is not None and rob.outputs is not None else None
    if d is not None and d.action in ("dive_left", "dive_right", "squat"):
        return d.action
    return None
