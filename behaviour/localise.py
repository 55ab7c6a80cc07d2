"""§4.1.3: when the goalie localises, and the "localised" helper of footnote 1."""

from __future__ import annotations

import math
from typing import Optional

from behaviour.config import BehaviourConfig
from replay.core.records import RobotPose


def pose_sd(pose: Optional[RobotPose]) -> tuple[float, float]:
    """(sqrt(var_x + var_y) mm, sqrt(var_theta) rad); infinite without a pose or a usable cov."""
    if pose is None:
        return math.inf, math.inf
    try:
        c = pose.cov
        vxy = float(c[0][0]) + float(c[1][1])
        vt = float(c[2][2])
    except (IndexError, TypeError, ValueError):
        return math.inf, math.inf
    if not (vxy >= 0.0 and vt >= 0.0) or not math.isfinite(vxy + vt):
        return math.inf, math.inf
    return math.sqrt(vxy), math.sqrt(vt)


def is_localised(cfg: BehaviourConfig, pos_sd: float, theta_sd: float) -> bool:
    """Footnote 1 of §4.1.3: localised from the variance in position and heading."""
    return pos_sd < cfg.localised_pos_sd_mm and theta_sd < cfg.localised_theta_sd_rad


def localised(cfg: BehaviourConfig, pos_sd: float, theta_sd: float) -> tuple[bool, str]:
    """``is_localised``, and why, in words."""
    ok = is_localised(cfg, pos_sd, theta_sd)
    if ok:
        return True, (f"localised (pos sd {pos_sd:.0f} mm < {cfg.localised_pos_sd_mm:g} mm, "
                      f"theta sd {theta_sd:.2f} rad < {cfg.localised_theta_sd_rad:g} rad)")
    if not math.isfinite(pos_sd):
        return False, "not localised (no pose)"
    return False, (f"not localised (pos sd {pos_sd:.0f} mm, theta sd {theta_sd:.2f} rad; "
                   f"need < {cfg.localised_pos_sd_mm:g} mm and < {cfg.localised_theta_sd_rad:g} rad)")


def localise_trigger(cfg: BehaviourConfig, *, is_localised: bool, seen_streak: int,
                     frames_unseen: int, sure_stationary: bool, stationary: bool,
                     patrolling: bool, reached_region: bool,
                     since_scan_s: Optional[float]) -> tuple[int, str]:
    """The four trigger rules of §4.1.3 (checked 4, 1, 2, 3: rule 4 is rule 1 at the region). Returns (rule 1-4, reason)
    or (0, "") when none fires.

    1. not localised AND seen the ball for a while AND sure the ball is not moving
    2. not localised AND not seen the ball for a while AND 10 s since the last scan
    3. not localised AND not yet at its patrol region AND the ball is not moving
    4. not localised AND at its patrol region AND seen the ball for a while AND sure it is
       not moving (a special case of rule 1; checked first so the reason names it)

    "Seen for a while": `seen_streak >= seen_while_frames`; "not seen for a while":
    `frames_unseen >= not_seen_while_frames`; "sure not moving": stationary mode for
    `stationary_sure_frames` frames in a row; "not moving": stationary mode this frame.
    Rules 3 and 4 apply while patrolling (a region is designated only then)."""
    if is_localised:
        return 0, ""
    seen_long = seen_streak >= cfg.seen_while_frames
    unseen_long = frames_unseen >= cfg.not_seen_while_frames
    if patrolling and reached_region and seen_long and sure_stationary:
        return 4, (f"rule 4: not localised, at the patrol region, ball seen {seen_streak} >= "
                   f"{cfg.seen_while_frames} frames, stationary >= {cfg.stationary_sure_frames} frames")
    if seen_long and sure_stationary:
        return 1, (f"rule 1: not localised, ball seen {seen_streak} >= {cfg.seen_while_frames} frames, "
                   f"stationary >= {cfg.stationary_sure_frames} frames")
    if unseen_long and (since_scan_s is None or since_scan_s >= cfg.rescan_s):
        last = "never scanned" if since_scan_s is None else f"{since_scan_s:.1f} s >= {cfg.rescan_s:g} s since the last scan"
        return 2, (f"rule 2: not localised, ball unseen {frames_unseen} >= {cfg.not_seen_while_frames} frames, {last}")
    if patrolling and not reached_region and stationary:
        return 3, "rule 3: not localised, patrol region not reached, ball stationary"
    return 0, ""
