"""The frame loop: sense -> pipeline -> act for every robot, then physics for one frame.

All robots tick at the same 30 Hz frame times (frame k at ``k * 1e9 // 30`` ns), in player
order; team packets always have a latency >= 10 ms, so a packet never arrives in the tick it
was sent. Frame k, at log time t_k:

1. ``/game`` if it changed;
2. each of our robots (ascending player): inputs (info, odometry, head, pose, motion,
   team/rx..., vision/robots, vision/ball last), pipeline step, outputs (ball, team_ball, behaviour);
   its broadcast (if due) and its controller's requests;
3. scripted robots decide (on truth);
4. ``/truth/ball`` and ``/truth/robot/N`` (the state the sensors saw);
5. physics from t_k to t_k+1: walking, head servos, stance transitions, kicks, the pymunk
   sub-steps, odometry and localisation updates.
"""

from __future__ import annotations

import math
from typing import Any, Callable, Optional

from behaviour.config import BehaviourConfig
from replay.core import records as r
from replay.core.geometry import to_field
from sim2d.agents import KICK_REACH, OurRobot, ScriptedRobot
from sim2d.comms import Network
from sim2d.config import FPS, SimConfig, frame_time_ns
from sim2d.recorder import Recorder
from sim2d.world import World

OPPONENT_TRUTH_OFFSET = 5   # opponent player p (team 1) is logged as /truth/robot/(5 + p)


class Simulation:
    def __init__(self, cfg: SimConfig, step: Callable, step_config: Any, recorder: Recorder,
                 seed: int, skill_config: Optional[BehaviourConfig] = None) -> None:
        """``step(state, tick, step_config) -> (state, Outputs)`` runs on each of our robots
        (it is handed over, never imported); ``skill_config`` is the striker skill's config
        for the scripted players and our field players (default ``BehaviourConfig()``)."""
        self.pipeline_step = step
        self.cfg = cfg
        self.pipeline_cfg = step_config
        self.skill_cfg = skill_config if skill_config is not None else BehaviourConfig()
        self.recorder = recorder
        self.seed = seed
        self.world = World(cfg)
        self.network = Network(cfg.comms)
        self.robots: dict[int, OurRobot] = {}
        self.scripted: dict[int, ScriptedRobot] = {}
        self.frame = 0
        self.game = r.GameState(state="playing")
        self.dt = 1.0 / FPS

    @property
    def t(self) -> float:
        return self.frame / FPS

    @property
    def ours(self) -> list[int]:
        return sorted(self.robots)

    # ---------------------------------------------------------------- setup
    def add_robot(self, player: int, role: str, x: float, y: float, theta: float, control, *,
                  stance: str = "stand", vision_on: bool = True, perfect_localisation: bool = False) -> OurRobot:
        body = self.world.add_robot(player, x, y, theta, stance)
        rob = OurRobot(self, player, role, body, control, vision_on=vision_on,
                       perfect_localisation=perfect_localisation)
        self.robots[player] = rob
        return rob

    def add_scripted(self, player: int, x: float, y: float, theta: float, skill,
                     stance: str = "stand") -> ScriptedRobot:
        uid = OPPONENT_TRUTH_OFFSET + player
        body = self.world.add_robot(uid, x, y, theta, stance)
        sr = ScriptedRobot(self, uid, body, skill)
        self.scripted[uid] = sr
        return sr

    def reseed(self, trial: int) -> None:
        """Fresh per-trial random streams (np.random.default_rng([seed, trial, stream]))."""
        for rob in self.robots.values():
            rob.reseed(self.seed, trial)

    def set_game(self, state: str, phase: Optional[str] = None) -> None:
        self.game = r.GameState(state=state, phase=phase or self.game.phase)  # type: ignore[arg-type]

    # ---------------------------------------------------------------- loop
    def step(self) -> None:
        k, t = self.frame, self.t
        t_ns = frame_time_ns(k)
        rec = self.recorder
        rec.set_game(self.game, t_ns)
        for p in self.ours:
            self.robots[p].tick(k, t_ns, t)
        for sr in self.scripted.values():
            sr.act(t)
        bx, by = self.world.ball_xy
        vx, vy = self.world.ball_v
        truth = {}
        for uid, rb in self.world.robots.items():
            team = 1 if uid in self.scripted else 0  # scripted robots are the opponents
            truth[uid] = r.TruthRobot(x_mm=rb.x, y_mm=rb.y, theta_rad=rb.theta,  # type: ignore[arg-type]
                                      stance=rb.motion.stance, team=team)
        rec.truth(t_ns, r.TruthBall(x_mm=bx, y_mm=by, vx_mm_s=vx, vy_mm_s=vy), truth)
        self._physics(t)
        self.frame += 1

    def _physics(self, t: float) -> None:
        dt, bc = self.dt, self.cfg.body
        t1 = (self.frame + 1) / FPS
        movers = [(rob, True) for rob in self.robots.values()] + [(sr, False) for sr in self.scripted.values()]
        motions = []
        for agent, ours in movers:
            b = agent.body
            m = b.motion
            m.update(t)
            if m.can_walk and not agent.walk.idle:
                f, l, th = agent.walk.step(bc.walk_forward_mm_s, bc.walk_left_mm_s, bc.walk_turn_rad_s, dt)
                if m.stance == "stand":
                    m.stance = "walk"
            else:
                f = l = th = 0.0
                if m.stance == "walk" and m.keys is None:
                    m.stance = "stand"
            mid = b.theta + 0.5 * th
            x1, y1 = to_field(f, l, b.x, b.y, mid)
            th1 = b.theta + th
            if ours:
                agent.drive_head(t, dt)
            motions.append((agent, ours, f, l, th))
            b.drive(t1, x1, y1, th1, dt)
        self.world.t = t
        self.world.step(dt)
        self.world.t = t1
        bx, by = self.world.ball_xy
        for agent, ours, f, l, th in motions:
            b = agent.body
            m = b.motion
            if m.kick_due is not None and t1 >= m.kick_due:
                m.kick_due = None
                rx, ry = b.to_robot(bx, by)
                if agent.kick_velocity is not None and KICK_REACH[0] <= rx <= KICK_REACH[1] and abs(ry) <= KICK_REACH[2]:
                    self.world.kick_ball(*agent.kick_velocity)
                agent.kick_velocity = None
            m.update(t1)
            if ours:
                agent.odom.add(agent.rng, f, l, th)
                fell = m.just_dived
                m.just_dived = False
                scanning = agent.head_cmd.mode == "localise_scan"
                seen = agent.loc.landmarks_seen(b.x, b.y, b.theta, m.stance, agent.head.yaw, agent.head.pitch)
                agent.loc.step(agent.rng, moved_mm=math.hypot(f, l), turned_rad=th, seen=seen,
                               scanning=scanning, fell=fell)
            else:
                m.just_dived = False

    def run(self, frames: int, stop: Optional[Callable[["Simulation"], bool]] = None,
            progress: Optional[Callable[[int], None]] = None) -> int:
        """Step up to ``frames`` frames (or until ``stop(sim)``); returns frames run."""
        for i in range(frames):
            self.step()
            if progress is not None:
                progress(1)
            if stop is not None and stop(self):
                return i + 1
        return frames
