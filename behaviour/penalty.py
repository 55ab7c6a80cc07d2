"""§4.3 the penalty goalie: stay at the placed spot, bottom camera only, block by the §4.1.4
rule, and after the block never move again (the decision keeps the block action)."""

from __future__ import annotations

from typing import Any, Optional

from msgspec.structs import replace

from behaviour.common import NOT_READY, GoalieMemory, View, apply_dwell, decision, track_head
from behaviour.config import BehaviourConfig
from behaviour.intercept import Confirmed, Intercept, confirm_block, intercept_field, intercept_robot
from behaviour.whynot import BlockRule, why_not
from replay.core.records import GoalieDecision, HeadCommand
from replay.core.tick import Tick


def penalty_step(m: GoalieMemory, tick: Tick, v: View, cfg: BehaviourConfig,
                 upd: dict[str, Any]) -> tuple[GoalieMemory, GoalieDecision]:
    now = v.now
    upd["camera"] = "bottom"

    rule = BlockRule(cfg.penalty_confirm_frames, cfg.penalty_dive_distance_mm, cfg.penalty_squat_distance_mm, None,
                     max(cfg.min_approach_speed_mm_s, cfg.penalty_min_speed_mm_s))

    def explain(ic: Optional[Intercept] = None, c: Optional[Confirmed] = None) -> str:
        return why_not(cfg, rule, own=own, frames_unseen=v.frames_unseen, distance_mm=v.dist, moving=v.moving,
                       ball_y_mm=v.ry if v.source else 0.0, ic=ic, c=c)

    def out(action: str, reason: str, head: HeadCommand, **kw: Any) -> tuple[GoalieMemory, GoalieDecision]:
        action, extra, posture, since = apply_dwell(cfg, m, action, now)
        mem = replace(m, state="penalty", posture=posture, posture_since_ns=since, **upd)
        return mem, decision(tick, "penalty", action, reason + extra, head, **kw)

    # The ball sits on the spot in plain view: if the head points at the estimate and the
    # ball has not been seen for penalty_lost_frames, the estimate is wrong (a false
    # positive, or the previous shot's ball) and staring at it for the normal 2 s
    # (ball_lost_frames) can miss the whole shot: scan again.
    own = v.source == "own" and v.frames_unseen <= cfg.penalty_lost_frames
    head = (track_head(cfg, v, "bottom") if own
            else HeadCommand(mode="scan", camera="bottom", pitch_rad=float(cfg.penalty_scan_pitch_rad)))

    g = tick.game
    if m.penalty_block is not None and g is not None and g.state != "playing":
        # A new shot: the referee re-placed the ball and goalie (set/ready), so the block of
        # the previous shot no longer holds.
        upd.update(penalty_block=None, penalty_block_ns=None)
    elif m.penalty_block is not None:
        held = (now - (now if m.penalty_block_ns is None else m.penalty_block_ns)) * 1e-9
        upd.update(confirm_action=None, confirm_count=0)
        # The block action itself, every tick: the simulator keeps the robot down (no get-up).
        return out(m.penalty_block, f"penalty: blocked with {m.penalty_block} {held:.1f} s ago; "
                   "hold it, never move after the block (§4.3)", head)
    if g is not None and g.state != "playing":
        upd.update(confirm_action=None, confirm_count=0)
        return out("stand", f"penalty shoot-out, game {g.state}: wait at the placed spot", head)
    if v.stance in NOT_READY:
        return out("none", f"penalty: stance {v.stance}: not ready, keep", head)
    if not own:
        upd.update(confirm_action=None, confirm_count=0)
        return out("sit", f"penalty: ball not seen ({v.frames_unseen} frames): bottom-camera scan, "
                   f"pitch {cfg.penalty_scan_pitch_rad:g} rad; stay at the placed spot", head, why_not=explain())
    if not (v.moving or not cfg.intercept_requires_moving):
        upd.update(confirm_action=None, confirm_count=0)
        return out("sit", f"penalty: ball stationary at {v.dist:.0f} mm: stay at the placed spot, sit and "
                   "watch (bottom camera)", head, why_not=explain())
    min_speed = rule.min_speed_mm_s
    if cfg.intercept_frame == "field":
        ic = intercept_field(cfg, v.px, v.py, v.pth, v.rx, v.ry, v.vx, v.vy, min_speed)
    else:
        ic = intercept_robot(cfg, v.rx, v.ry, v.vx, v.vy, min_speed)
    c = confirm_block(ic, m.confirm_action, m.confirm_count, cfg.penalty_confirm_frames,
                      cfg.penalty_dive_distance_mm, cfg.penalty_squat_distance_mm)
    upd.update(confirm_action=c.action, confirm_count=c.count)
    if c.fire is not None:
        upd.update(penalty_block=c.fire, penalty_block_ns=now)
        return out(c.fire, f"penalty: {c.text}", head, intercept=ic, confirm=c.count)
    return out("sit", f"penalty: stay at the placed spot, sit; {c.text}", head,
               intercept=ic, confirm=c.count, why_not=explain(ic, c))
