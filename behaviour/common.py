"""Shared pieces of the goalie step: its memory, the per-tick view of the inputs, the head
commands and the stance dwell (§6.3). Pure functions of plain data."""

from __future__ import annotations

import math
from typing import Optional

import msgspec

from behaviour.config import BehaviourConfig
from behaviour.intercept import Intercept
from behaviour.localise import is_localised, localised, pose_sd
from behaviour.striker import StrikerMemory
from replay.core.geometry import to_robot
from replay.core.records import BallEstimate, GoalieDecision, HeadCommand, TeamBall, WalkCommand
from replay.core.tick import Tick

HEAD_YAW_LIMIT_RAD = 2.0857             # Nao head yaw range, for the yaw hints
POSTURES = ("stand", "sit", "tall")     # the stance changes the dwell applies to (§6.3)
NOT_READY = ("fallen", "getup", "dive_left", "dive_right")
BLOCKS = ("dive_left", "dive_right", "squat")


class GoalieMemory(msgspec.Struct, frozen=True):
    """Everything the goalie remembers between ticks. Never mutated; each tick returns a new one."""

    state: str = "find_ball"                 # last decision's state
    ball_region: Optional[str] = None        # §4.1.2 region of the ball (with hysteresis)
    region: Optional[str] = None             # §4.1.2 "current region": the target last reached
    facing_turn: bool = False                # §4.1.2 turning to face the ball (past 45 deg, until 10)
    confirm_action: Optional[str] = None     # §4.1.4 candidate block being confirmed ...
    confirm_count: int = 0                   # ... and for how many consecutive frames (capped)
    block_action: Optional[str] = None       # §4.1.4 block commanded (dive/squat), held a while
    block_ns: Optional[int] = None           # when it was commanded
    penalty_block: Optional[str] = None      # §4.3 the penalty goalie's block, kept forever
    penalty_block_ns: Optional[int] = None
    posture: Optional[str] = None            # last commanded stance-type action ...
    posture_since_ns: int = 0                # ... and since when (§6.3 dwell)
    seen_streak: int = 0                     # consecutive frames with the ball seen (§4.1.3)
    stationary_streak: int = 0               # consecutive frames in stationary mode (§4.1.3)
    lost_since_ns: Optional[int] = None      # §4.1.1 when find_ball started
    osc_dir: int = 0                         # §4.1.1 body oscillation direction (+1 left, -1 right)
    localise_rule: int = 0                   # §4.1.3 rule that started the running scan (0 = none)
    localise_start_ns: Optional[int] = None  # running scan's start
    last_scan_ns: Optional[int] = None       # start of the last scan (for the 10 s rescan rule)
    reposition: bool = False                 # §4.1.6 walking back to the goal centre
    reposition_why: str = ""
    attacking: bool = False                  # §4.1.5 running the striker skill
    striker: Optional[StrikerMemory] = None
    kicks: int = 0                           # kick requests so far (a new kick: decision.kick set)
    camera: str = "top"                      # tracking camera (bottom when near, hysteresis)


class View:
    """The tick's inputs as the rules use them (computed once per tick)."""

    __slots__ = ("now", "px", "py", "pth", "pose_ok", "pos_sd", "theta_sd", "loc", "_cfg",
                 "stance", "source", "rx", "ry", "fx", "fy", "vx", "vy", "dist", "bearing",
                 "seen", "stationary", "moving", "frames_unseen", "own")

    def __init__(self, tick: Tick, ball: BallEstimate, team: TeamBall, cfg: BehaviourConfig):
        # (the finiteness tests are written out, not generators: this runs every goalie tick)
        self.now = tick.time_ns
        self._cfg = cfg
        p = tick.pose
        isfinite = math.isfinite
        if p is not None and isfinite(p.x_mm) and isfinite(p.y_mm) and isfinite(p.theta_rad):
            self.px, self.py, self.pth, self.pose_ok = float(p.x_mm), float(p.y_mm), float(p.theta_rad), True
            self.pos_sd, self.theta_sd = pose_sd(p)
        else:   # no pose: not localised, at the centre of our goal facing the field
            self.px, self.py, self.pth, self.pose_ok = cfg.goal_line_x_mm, 0.0, 0.0, False
            self.pos_sd, self.theta_sd = math.inf, math.inf
        self.loc = is_localised(cfg, self.pos_sd, self.theta_sd)
        self.stance = tick.motion.stance if tick.motion is not None else None
        ok = (ball.valid and isfinite(ball.x_mm) and isfinite(ball.y_mm) and isfinite(ball.vx_mm_s)
              and isfinite(ball.vy_mm_s) and isfinite(ball.field_x_mm) and isfinite(ball.field_y_mm))
        self.seen = bool(ok and ball.seen)
        self.frames_unseen = ball.frames_since_seen if ok else max(ball.frames_since_seen, cfg.not_seen_while_frames)
        self.stationary = bool(ok and ball.mode == "stationary")
        self.moving = bool(ok and ball.mode == "moving")
        self.own = bool(ok and ball.frames_since_seen <= cfg.ball_lost_frames)
        self.vx = self.vy = 0.0
        if self.own:
            self.source = "own"
            self.rx, self.ry = float(ball.x_mm), float(ball.y_mm)
            self.fx, self.fy = float(ball.field_x_mm), float(ball.field_y_mm)
            self.vx, self.vy = float(ball.vx_mm_s), float(ball.vy_mm_s)
        elif (team.valid and math.isfinite(team.x_mm) and math.isfinite(team.y_mm)
              and any(c != tick.robot for c in team.contributors)):
            # The team ball fuses the own estimate too (§3.2.5): with no teammate in it, it is
            # just the own ball we have already called lost, and following it would never
            # start the §4.1.1 search (the goalie stared at a stale spot for good).
            self.source = "team"
            self.fx, self.fy = float(team.x_mm), float(team.y_mm)
            self.rx, self.ry = to_robot(self.fx, self.fy, self.px, self.py, self.pth)
        else:
            self.source = None
            self.rx = self.ry = self.fx = self.fy = 0.0
        self.dist = math.hypot(self.rx, self.ry)
        self.bearing = math.atan2(self.ry, self.rx) if self.source else 0.0

    @property
    def loc_why(self) -> str:
        """Why the goalie is localised or not, in words (only a localise decision says it)."""
        return localised(self._cfg, self.pos_sd, self.theta_sd)[1]


def clamp_yaw(a: float) -> float:
    return max(-HEAD_YAW_LIMIT_RAD, min(HEAD_YAW_LIMIT_RAD, a))


def pick_camera(cfg: BehaviourConfig, m: GoalieMemory, v: View) -> str:
    """Bottom camera when the ball is near, top when far, keep in between (§4.3, §6.3 flicker)."""
    if v.source is None:
        return m.camera
    if v.dist < cfg.camera_near_mm:
        return "bottom"
    if v.dist > cfg.camera_far_mm:
        return "top"
    return m.camera


def track_head(cfg: BehaviourConfig, v: View, camera: str) -> HeadCommand:
    """Own ball: `track` (yaw given as a hint). Team ball: `fixed` at its bearing and distance.

    Head pitch is the Nao HeadPitch joint angle: positive = looking down. The ray to the
    ball is `atan2(head height, distance)` below the horizontal; the chosen camera already
    looks its tilt below the head's axis, so the joint angle is the ray minus that tilt
    (without it the bottom camera looked 40 deg too low and never saw a team ball)."""
    yaw = clamp_yaw(v.bearing)
    if v.source == "team":
        tilt = cfg.bottom_camera_tilt_rad if camera == "bottom" else cfg.top_camera_tilt_rad
        pitch = math.atan2(cfg.head_height_mm, max(v.dist, 1.0)) - tilt
        return HeadCommand(mode="fixed", camera=camera, yaw_rad=float(yaw), pitch_rad=float(pitch))
    return HeadCommand(mode="track", camera=camera, yaw_rad=float(yaw))


def apply_dwell(cfg: BehaviourConfig, m: GoalieMemory, action: str, now: int) -> tuple[str, str, Optional[str], int]:
    """§6.3 dwell: a change between two postures (stand, sit, tall) waits `stance_dwell_s`
    after the last posture change. Blocks, kicks and walking are never delayed.
    Returns (action, reason suffix, posture, posture_since_ns)."""
    prev, since = m.posture, m.posture_since_ns
    if action == "none":
        return action, "", prev, since
    if action in POSTURES and prev in POSTURES and action != prev:
        held = (now - since) * 1e-9
        if held < cfg.stance_dwell_s:
            return prev, f"; dwell: keep {prev} {held:.1f} s < {cfg.stance_dwell_s:g} s (wanted {action})", prev, since
    if action != prev:
        return action, "", action, now
    return action, "", prev, since


def decision(tick: Tick, state: str, action: str, reason: str, head: HeadCommand, *,
             walk: Optional[WalkCommand] = None, target: Optional[tuple[float, float, float]] = None,
             region: Optional[str] = None, intercept: Optional[Intercept] = None, confirm: int = 0,
             kick: Optional[str] = None, why_not: str = "") -> GoalieDecision:
    tx = ty = tt = None
    if target is not None:
        tx, ty, tt = target
        tx, ty, tt = float(tx), float(ty), float(tt)
    return GoalieDecision(frame=tick.frame, state=state, action=action, reason=reason, head=head,
                          walk=walk, target_x_mm=tx, target_y_mm=ty, target_theta_rad=tt,
                          region=region, **_intercept_fields(intercept),
                          confirm_frames=int(confirm), kick=kick, why_not=why_not)


def _intercept_fields(ic: Optional[Intercept]) -> dict[str, Optional[float]]:
    """The decision's crossing point, in the frame its rule computed it in."""
    if ic is None or ic.poi_y_mm is None:
        return {}
    if ic.frame == "field":
        return {"field_intercept_x_mm": float(ic.line_x_mm), "field_intercept_y_mm": float(ic.poi_y_mm)}
    return {"rel_intercept_y_mm": float(ic.poi_y_mm)}


def walk_to(v: View, tx: float, ty: float, turn: float) -> WalkCommand:
    """§4.1.2: the field difference rotated by -theta (move_x, move_y); the walk engine
    moves towards it."""
    f, l = to_robot(tx, ty, v.px, v.py, v.pth)
    return WalkCommand(forward_mm=float(f), left_mm=float(l), turn_rad=float(turn))
