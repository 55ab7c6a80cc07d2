"""Robots and their controllers.

``OurRobot`` is one of our team's robots: body, head, odometer, localisation, vision, and the
pipeline state. Every frame it senses (records written, Tick built), runs the pipeline
(the step the simulation was handed), broadcasts, and hands the outputs to its controller, which
turns them into motion requests, a walk offset and a head command:

- ``GoalieControl``: the pipeline's ``GoalieDecision`` drives the body (closed loop).
- ``StrikerControl``: ``behaviour.striker.striker_step`` on the robot's own pose estimate
  and ball estimate (field frame), falling back to the team ball.
- ``StillControl``: stands still and points its head at its own ball estimate, or at the
  team ball (``use_team_ball``), §5.1's R1/R2.

``ScriptedRobot`` is an opponent (or the penalty kicker): no sensors and no log inputs, it
acts on the true ball, with its own noisy kick (``ScriptedKicker``). Only its truth is logged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from behaviour.striker import striker_step
from replay.core import records as r
from replay.core.geometry import rotate, to_field, to_robot
from sim2d.bodies import RobotBody
from sim2d.localisation import Localisation
from sim2d.sensors import Head, Odometer, Vision, scan_yaw, track_pitch

KICK_SPEED_FORWARD = 2200.0   # mm/s, the body's kicks (goalie's clearances, our field players)
KICK_SPEED_SIDE = 1500.0
KICK_SPEED_SIGMA = 0.1        # relative
KICK_DIR_SIGMA = 0.08         # rad
KICK_REACH = (40.0, 300.0, 150.0)  # ball robot-relative x range and |y| the kick foot reaches


@dataclass
class Walk:
    forward: float = 0.0
    left: float = 0.0
    turn: float = 0.0

    def set(self, w: Optional[r.WalkCommand]) -> None:
        if w is None:
            self.forward = self.left = self.turn = 0.0
        else:
            self.forward, self.left, self.turn = float(w.forward_mm), float(w.left_mm), float(w.turn_rad)

    def step(self, vf: float, vl: float, vt: float, dt: float) -> tuple[float, float, float]:
        """The displacement this frame towards the remaining offset at max speeds (straight
        line: all axes scaled together); the remainder shrinks by it."""
        scale = max(abs(self.forward) / (vf * dt), abs(self.left) / (vl * dt), abs(self.turn) / (vt * dt), 1.0)
        f, l, t = self.forward / scale, self.left / scale, self.turn / scale
        self.forward -= f
        self.left -= l
        self.turn -= t
        return f, l, t

    @property
    def idle(self) -> bool:
        return abs(self.forward) < 1.0 and abs(self.left) < 1.0 and abs(self.turn) < 0.005


class OurRobot:
    def __init__(self, sim, player: int, role: str, body: RobotBody, control, *,
                 vision_on: bool = True, perfect_localisation: bool = False) -> None:
        self.sim = sim
        self.player = player
        self.role = role
        self.body = body
        self.control = control
        self.vision_on = vision_on
        cfg = sim.cfg
        self.rng = np.random.default_rng([sim.seed, 0, player])
        self.robots_rng = np.random.default_rng([sim.seed, 0, player, 1])   # robot sightings' own stream
        self.head = Head(cfg.body)
        self.odom = Odometer(cfg.odometry)
        self.loc = Localisation(cfg.localisation, cfg.vision, sim.world.field, self.rng, perfect_localisation)
        self.vision = Vision(cfg.vision)
        self.walk = Walk()
        self.head_cmd = r.HeadCommand(mode="scan", camera="top")
        self.pipeline_state = None
        self.outputs = None
        self.last_tick = None
        self.kick_velocity: Optional[tuple[float, float]] = None
        self.info = r.RobotInfo(player=player, team=0, role=role)  # type: ignore[arg-type]

    def reseed(self, seed: int, trial: int) -> None:
        self.rng = np.random.default_rng([seed, trial, self.player])
        self.robots_rng = np.random.default_rng([seed, trial, self.player, 1])

    # ---------------------------------------------------------------- one tick
    def tick(self, frame: int, t_ns: int, t: float):
        sim, b = self.sim, self.body
        bx, by = sim.world.ball_xy
        rel_x, rel_y = b.to_robot(bx, by)
        cameras = ("bottom",) if self.head_cmd.camera == "bottom" else ("bottom", "top")
        own_xy = (b.x, b.y)
        occluded = sim.world.occluded(own_xy, (bx, by), b.uid) if self.vision_on else False
        det = self.vision.detect(self.rng, rel_x=rel_x, rel_y=rel_y, stance=b.motion.stance,
                                 yaw=self.head.yaw, pitch=self.head.pitch, yaw_rate=self.head.yaw_rate,
                                 cameras=cameras, occluded=occluded, enabled=self.vision_on,
                                 on_carpet=self._on_carpet)
        vision = r.VisionBall(frame=frame, seen=det.seen, distance_mm=det.distance_mm,
                              heading_rad=det.heading_rad, camera=det.camera)  # type: ignore[arg-type]
        others = [b.to_robot(o.x, o.y) for uid, o in sim.world.robots.items() if uid != b.uid]
        seen = self.vision.robots(self.robots_rng, others, stance=b.motion.stance, yaw=self.head.yaw,
                                  pitch=self.head.pitch, yaw_rate=self.head.yaw_rate, cameras=cameras,
                                  enabled=self.vision_on)
        robots = r.VisionRobots(robots=[r.RobotSighting(distance_mm=d, heading_rad=h) for d, h in seen])
        px, py, pth, cov = self.loc.estimate(b.x, b.y, b.theta)
        tick = sim.recorder.robot_tick(
            self.player, frame, t_ns, info=self.info,
            odometry=r.Odometry(forward_mm=float(self.odom.forward), left_mm=float(self.odom.left),
                                turn_rad=float(self.odom.turn)),
            head=r.HeadAngles(yaw_rad=float(self.head.yaw), pitch_rad=float(self.head.pitch)),
            pose=r.RobotPose(x_mm=px, y_mm=py, theta_rad=pth, cov=cov),
            motion=r.MotionState(stance=b.motion.stance),  # type: ignore[arg-type]
            team_rx=sim.network.collect(self.player, t), robots=robots, vision=vision)
        self.pipeline_state, out = sim.pipeline_step(self.pipeline_state, tick, sim.pipeline_cfg)
        sim.recorder.outputs(self.player, t_ns, out)
        self.outputs, self.last_tick = out, tick
        if sim.network.due(self.player, frame):
            mates = [p for p in sim.ours if p != self.player]
            sim.network.send(self.rng, out.packet, t, mates)
        self.control.act(self, tick, out, t)
        return tick, out

    def _on_carpet(self, rel_x: float, rel_y: float) -> bool:
        """A robot-frame point is on the carpet (the field lines plus the border)."""
        b, f = self.body, self.sim.world.field
        wx, wy = to_field(rel_x, rel_y, b.x, b.y, b.theta)
        return abs(wx) <= f.length_mm / 2 + f.border_mm and abs(wy) <= f.width_mm / 2 + f.border_mm

    # ---------------------------------------------------------------- head
    def drive_head(self, t: float, dt: float) -> None:
        h, cmd, b = self.head, self.head_cmd, self.body
        cam_cfg = self.sim.cfg.vision
        cam = cam_cfg.bottom if cmd.camera == "bottom" else cam_cfg.top
        mode = cmd.mode
        yaw, pitch = h.yaw, h.pitch
        ball = self.outputs.ball if self.outputs is not None else None
        if mode == "track":
            if ball is not None and ball.valid:
                d = math.hypot(ball.x_mm, ball.y_mm)
                yaw = math.atan2(ball.y_mm, ball.x_mm)
                pitch = track_pitch(d, b.motion.stance, cam)
            elif cmd.yaw_rad is not None:
                yaw = cmd.yaw_rad
            else:
                mode = "scan"
        if mode == "fixed":
            yaw = cmd.yaw_rad if cmd.yaw_rad is not None else yaw
            pitch = cmd.pitch_rad if cmd.pitch_rad is not None else pitch
            if cmd.pitch_rad is not None and cmd.camera == "bottom":
                pitch = cmd.pitch_rad
        elif mode == "scan":
            yaw = scan_yaw(t, 1.6, 4.0, phase=0.25)
            pitch = cmd.pitch_rad if cmd.pitch_rad is not None else (-0.35 if cmd.camera == "bottom" else 0.05)
        elif mode == "localise_scan":
            centre = cmd.yaw_rad if cmd.yaw_rad is not None else 0.0
            yaw = centre + scan_yaw(t, 1.2, 5.0, phase=0.25)
            pitch = -0.05
        h.move_towards(yaw, pitch, dt)

    def kick(self, kind: str, rel_dir: Optional[float] = None) -> None:
        """Remember the kick's ball velocity; the motion engine applies it at the contact moment."""
        if rel_dir is None:
            rel_dir = math.pi / 2 if kind == "kick_side" else 0.0
        speed = KICK_SPEED_SIDE if kind == "kick_side" else KICK_SPEED_FORWARD
        n = self.rng.standard_normal(2)
        speed *= 1.0 + KICK_SPEED_SIGMA * float(n[0])
        a = self.body.theta + rel_dir + KICK_DIR_SIGMA * float(n[1])
        self.kick_velocity = (speed * math.cos(a), speed * math.sin(a))
        self.body.motion.request("kick_forward", self.sim.t)


class GoalieControl:
    """The closed loop: the decision's action, walk and head drive the body.

    The motion engine's fall manager (as on the Nao, §4.2.3: the get-up routine is
    triggered by the motion once the robot lies flat): a robot lying after a dive gets up
    by itself unless the decision holds the dive (the §4.3 penalty goalie repeats its dive
    action to stay down). Behaviour answers a lying stance with ``none`` ("not ready,
    keep"), which must not mean "lie there for good"."""

    def act(self, robot: OurRobot, tick, out, t: float) -> None:
        d = out.decision
        if d is None:
            return
        robot.head_cmd = d.head
        m = robot.body.motion
        if d.action == "none" and m.lying(t):
            robot.walk.set(None)
            m.request("stand", t)   # lying: any non-dive request starts the get-up
            return
        if d.action in ("kick_forward", "kick_side") or d.kick:
            if m.can_walk:
                robot.kick(d.kick or d.action)
            return
        if d.action == "walk" or (d.action == "none" and d.walk is not None):
            if d.walk is not None:
                robot.walk.set(d.walk)
            m.request("walk", t)
        elif d.action != "none":
            robot.walk.set(None)
            m.request(d.action, t)


class StillControl:
    """Stand and track: own ball estimate, or the team ball (§5.1's R2)."""

    def __init__(self, use_team_ball: bool = False) -> None:
        self.use_team_ball = use_team_ball

    def act(self, robot: OurRobot, tick, out, t: float) -> None:
        if self.use_team_ball:
            tb = out.team_ball
            if tb.valid and tick.pose is not None:
                p = tick.pose
                fx, fy = to_robot(tb.x_mm, tb.y_mm, p.x_mm, p.y_mm, p.theta_rad)
                yaw = math.atan2(fy, fx)
                pitch = track_pitch(math.hypot(fx, fy), robot.body.motion.stance, robot.sim.cfg.vision.top)
                robot.head_cmd = r.HeadCommand(mode="fixed", camera="top", yaw_rad=yaw, pitch_rad=pitch)
            else:
                robot.head_cmd = r.HeadCommand(mode="scan", camera="top")
        else:
            robot.head_cmd = r.HeadCommand(mode="track" if out.ball.valid else "scan", camera="top")


class StrikerControl:
    """Our field player: behaviour's striker skill on the robot's own estimates."""

    def __init__(self, target=(3000.0, 0.0)) -> None:
        self.memory = None
        self.target = target

    def act(self, robot: OurRobot, tick, out, t: float) -> None:
        ball, tb = out.ball, out.team_ball
        if ball.valid and ball.frames_since_seen < 60:
            bxy = (ball.field_x_mm, ball.field_y_mm)
            p = tick.pose
            bv = rotate(ball.vx_mm_s, ball.vy_mm_s, p.theta_rad)
            robot.head_cmd = r.HeadCommand(mode="track", camera="top")
        elif tb.valid:
            bxy, bv = (tb.x_mm, tb.y_mm), (0.0, 0.0)
            robot.head_cmd = r.HeadCommand(mode="scan", camera="top")
        else:
            robot.head_cmd = r.HeadCommand(mode="scan", camera="top")
            robot.walk.set(r.WalkCommand(forward_mm=0.0, left_mm=0.0, turn_rad=0.5))
            robot.body.motion.request("walk", t)
            return
        p = tick.pose
        sd = math.sqrt(p.cov[0][0] + p.cov[1][1])
        self.memory, cmd = striker_step(self.memory, p, bxy, bv, self.target, robot.sim.skill_cfg,
                                        pose_sd_mm=sd)
        m = robot.body.motion
        if cmd.kick and m.can_walk:
            robot.walk.set(None)
            robot.kick(cmd.kick, cmd.kick_dir_rad)
        else:
            robot.walk.set(cmd.walk)
            m.request("walk", t)


class ScriptedRobot:
    """An opponent or the penalty kicker: acts on the true ball (it is scenery, not tested)."""

    def __init__(self, sim, uid: int, body: RobotBody, skill) -> None:
        self.sim = sim
        self.uid = uid
        self.body = body
        self.skill = skill
        self.walk = Walk()
        self.kick_velocity: Optional[tuple[float, float]] = None

    def act(self, t: float) -> None:
        self.skill.act(self, t)
