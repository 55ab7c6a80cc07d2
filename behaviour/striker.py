"""A simple striker skill: walk behind the ball in line with the target goal, then kick.

Used by the goalie's attack state (§4.1.5, with ``goalie=True``) and by the simulator's
field players. Pure: (memory, inputs, cfg) -> (memory, command).

* The ball is led by its velocity for `striker_ball_lead_s` (§6.1: the 2011 striker used
  position only and walked past rolling balls).
* Kick choice: ``kick_forward`` sends the ball along the robot's heading; ``kick_side``
  sends it to the robot's LEFT (+90 deg, ``kick_dir_rad = +pi/2``), always, so a simulator
  needs no extra field to know where it goes. The side kick is chosen only when the forward
  line-up needs `side_kick_angle_deg` more turning than the side one (the goalie:
  `goalie_side_kick_angle_deg`, §4.1.5 "higher preference to forward kicks"), with a 20 deg
  hysteresis, and never for the goalie between the posts (§6.3, the HTWK goal).
* Kick when the ball is in the kick box in front of the robot, the heading is within
  `kick_angle_deg` (goalie: `goalie_kick_angle_deg`) and the pose sd is below
  `kick_loc_sd_mm` (goalie: `goalie_kick_loc_sd_mm`, §4.1.5 lowered thresholds); otherwise
  the command asks to localise (``phase == "localise"``). One kick request, then
  `kick_cooldown_frames` frames of standing still.
"""

from __future__ import annotations

import math
from typing import Any, Optional

import msgspec

from behaviour.config import BehaviourConfig
from replay.core.geometry import rotate, to_robot, wrap
from replay.core.records import WalkCommand

_HYST_DEG = 20.0
_FAR_MM = 400.0  # further than this from the line-up point: turn towards it while walking


class StrikerMemory(msgspec.Struct, frozen=True):
    kick_type: str = "kick_forward"        # current line-up: "kick_forward" or "kick_side"
    frames_since_kick: int = 1_000_000     # frames since the last kick request
    kicks: int = 0                         # kick requests so far


class StrikerCommand(msgspec.Struct, frozen=True):
    walk: WalkCommand                       # robot-relative offset to walk towards
    kick: Optional[str]                     # "kick_forward" / "kick_side" on the kicking frame, else None
    kick_dir_rad: Optional[float]           # robot-relative direction the kick sends the ball
    phase: str                              # approach, around, align, kick, cooldown, localise
    target_x_mm: float                      # field line-up pose
    target_y_mm: float
    target_theta_rad: float
    reason: str


def _pose(p: Any) -> tuple[float, float, float]:
    if hasattr(p, "x_mm"):
        return float(p.x_mm), float(p.y_mm), float(p.theta_rad)
    x, y, t = p
    return float(x), float(y), float(t)


def striker_step(memory: Optional[StrikerMemory], robot_field_pose: Any,
                 ball_field_xy: tuple[float, float], ball_field_v: tuple[float, float],
                 target_goal_xy: tuple[float, float], cfg: BehaviourConfig,
                 goalie: bool = False, between_posts: bool = False,
                 pose_sd_mm: float = 0.0) -> tuple[StrikerMemory, StrikerCommand]:
    """One striker tick. `robot_field_pose` is (x_mm, y_mm, theta_rad) or a RobotPose;
    ball position/velocity and the target are field frame; `pose_sd_mm` is
    sqrt(var_x + var_y) of the pose (0 = trust it)."""
    m = memory or StrikerMemory()
    rx, ry, rt = _pose(robot_field_pose)
    bx, by = float(ball_field_xy[0]), float(ball_field_xy[1])
    vx, vy = float(ball_field_v[0]), float(ball_field_v[1])
    gx, gy = float(target_goal_xy[0]), float(target_goal_xy[1])
    since = m.frames_since_kick + 1 if m.frames_since_kick < 1_000_000 else m.frames_since_kick
    lead = cfg.striker_ball_lead_s
    px, py = bx + vx * lead, by + vy * lead          # §6.1: where the ball will be
    goal_dir = math.atan2(gy - py, gx - px)

    # -- which kick: forward preferred; side only if it saves enough turning, never between posts
    err_fwd = abs(wrap(goal_dir - rt))
    err_side = abs(wrap(goal_dir - math.pi / 2 - rt))
    margin = cfg.goalie_side_kick_angle_deg if goalie else cfg.side_kick_angle_deg
    saving = math.degrees(err_fwd - err_side)
    side_ok = not (goalie and between_posts)
    if not side_ok:
        kick_type, why_k = "kick_forward", "between the posts: no side kick"
    elif m.kick_type == "kick_side":
        keep = saving > margin - _HYST_DEG
        kick_type = "kick_side" if keep else "kick_forward"
        why_k = f"side kick saves {saving:.0f} deg {'>' if keep else '<='} {margin - _HYST_DEG:g} deg"
    else:
        side = saving > margin
        kick_type = "kick_side" if side else "kick_forward"
        why_k = f"side kick saves {saving:.0f} deg {'>' if side else '<='} {margin:g} deg"
    kick_dir = math.pi / 2 if kick_type == "kick_side" else 0.0
    want_theta = wrap(goal_dir - kick_dir)            # robot heading for this kick

    # -- line-up point: the ball at striker_behind_mm straight ahead of the robot
    c, s = math.cos(want_theta), math.sin(want_theta)
    lx, ly = px - cfg.striker_behind_mm * c, py - cfg.striker_behind_mm * s
    ux, uy = math.cos(goal_dir), math.sin(goal_dir)  # where the ball should go
    ahead = (rx - px) * ux + (ry - py) * uy          # robot's distance past the ball along the kick
    tx, ty, phase = lx, ly, "approach"
    if ahead > -0.5 * cfg.striker_behind_mm and math.hypot(rx - px, ry - py) < 3 * cfg.striker_avoid_mm:
        # on the wrong side: go round the ball on the robot's side of the kick line
        side_sign = 1.0 if (ux * (ry - py) - uy * (rx - px)) >= 0 else -1.0
        nx, ny = -uy * side_sign, ux * side_sign
        tx = px + nx * cfg.striker_avoid_mm - ux * cfg.striker_behind_mm
        ty = py + ny * cfg.striker_avoid_mm - uy * cfg.striker_behind_mm
        phase = "around"

    dx, dy = tx - rx, ty - ry
    fwd, left = rotate(dx, dy, -rt)
    dist = math.hypot(dx, dy)
    turn_to = wrap(want_theta - rt)
    turn = math.atan2(left, fwd) if dist > _FAR_MM else turn_to

    # -- kick?
    bfx, bfy = to_robot(bx, by, rx, ry, rt)         # current ball, robot frame
    in_box = cfg.kick_x_min_mm <= bfx <= cfg.kick_x_max_mm and abs(bfy) <= cfg.kick_abs_y_mm
    ang_tol = math.radians(cfg.goalie_kick_angle_deg if goalie else cfg.kick_angle_deg)
    sd_tol = cfg.goalie_kick_loc_sd_mm if goalie else cfg.kick_loc_sd_mm
    who = "goalie" if goalie else "striker"
    target = (float(tx), float(ty), float(want_theta))
    if since < cfg.kick_cooldown_frames:
        cmd = StrikerCommand(WalkCommand(forward_mm=0.0, left_mm=0.0, turn_rad=0.0), None, None,
                             "cooldown", *target,
                             f"{who}: kicked {since} < {cfg.kick_cooldown_frames} frames ago: wait")
        return StrikerMemory(kick_type, since, m.kicks), cmd
    if in_box and abs(turn_to) <= ang_tol:
        if not pose_sd_mm < sd_tol:
            cmd = StrikerCommand(WalkCommand(forward_mm=0.0, left_mm=0.0, turn_rad=0.0), None, None,
                                 "localise", *target,
                                 f"{who}: lined up but pose sd {pose_sd_mm:.0f} mm >= {sd_tol:g} mm: localise before kicking")
            return StrikerMemory(kick_type, since, m.kicks), cmd
        cmd = StrikerCommand(WalkCommand(forward_mm=0.0, left_mm=0.0, turn_rad=0.0), kick_type, kick_dir,
                             "kick", *target,
                             f"{who}: ball at ({bfx:.0f}, {bfy:.0f}) mm in the kick box, heading error "
                             f"{math.degrees(abs(turn_to)):.0f} deg <= {math.degrees(ang_tol):.0f} deg, "
                             f"pose sd {pose_sd_mm:.0f} mm < {sd_tol:g} mm ({why_k}): {kick_type}")
        return StrikerMemory(kick_type, 0, m.kicks + 1), cmd
    if phase == "approach" and dist <= _FAR_MM:
        phase = "align"
    cmd = StrikerCommand(WalkCommand(forward_mm=float(fwd), left_mm=float(left), turn_rad=float(turn)),
                         None, None, phase, *target,
                         f"{who}: {phase} to ({tx:.0f}, {ty:.0f}) for {kick_type}, {dist:.0f} mm away ({why_k})")
    return StrikerMemory(kick_type, since, m.kicks), cmd
