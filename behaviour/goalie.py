"""The report's goalie state machine (§4.1, §4.3) as one pure step.

`goalie_step(memory, tick, ball, team, cfg) -> (memory, decision)`. Rules, in priority order
(docs/behaviour.md has the full table):

1. penalty shoot-out phase -> `penalty` (§4.3, behaviour/penalty.py)
2. game not playing: ready -> `reposition`; initial/set/finished/standby -> stand still
3. penalised (the GameController's penalty for this robot) -> stand; reposition when back (§4.1.6)
4. stance fallen/getup/dive: not ready, keep (`none`), reposition once up (§4.1.6)
5. a commanded block is held (dive until the motion takes it, squat for `squat_hold_s`)
6. intercept (§4.1.4): own ball moving within 2 m, 7 frames -> dive/squat (`defend`)
7. attack (§4.1.5): stationary ball within 800 mm or in x < -2000, |y| < 1500 -> striker
8. reposition (§4.1.6): out of the box or after a dive/getup -> walk to the goal centre
9. localise (§4.1.3): a running scan, or one of the four trigger rules
10. ball known: far half -> `track_ball` (tall); our half -> `patrol` / `defend` (sit)
11. otherwise `find_ball` (§4.1.1)
"""

from __future__ import annotations

import math
from typing import Any, Optional

from msgspec.structs import replace

from behaviour.common import (
    NOT_READY,
    POSTURES,
    GoalieMemory,
    View,
    apply_dwell,
    decision,
    pick_camera,
    track_head,
    walk_to,
)
from behaviour.config import BehaviourConfig
from behaviour.intercept import Confirmed, Intercept, confirm_block, intercept_field, intercept_robot
from behaviour.localise import localise_trigger
from behaviour.penalty import penalty_step
from behaviour.regions import ball_heading_deg, between_posts, classify_region, in_box, region_target
from behaviour.striker import striker_step
from behaviour.whynot import BlockRule, why_not
from replay.core.geometry import rotate, wrap
from replay.core.records import BallEstimate, GoalieDecision, HeadCommand, TeamBall, WalkCommand
from replay.core.tick import Tick

__all__ = ["GoalieMemory", "goalie_step"]

_CAP = 1_000_000
_FAR_WALK_MM = 1000.0  # reposition: further than this, turn towards the target while walking


def goalie_step(memory: Optional[GoalieMemory], tick: Tick, ball: BallEstimate, team: TeamBall,
                cfg: BehaviourConfig) -> tuple[GoalieMemory, GoalieDecision]:
    m = memory if memory is not None else GoalieMemory()
    v = View(tick, ball, team, cfg)
    upd: dict[str, Any] = {
        "seen_streak": min(m.seen_streak + 1, _CAP) if v.seen else 0,
        "stationary_streak": min(m.stationary_streak + 1, _CAP) if v.stationary else 0,
        "camera": pick_camera(cfg, m, v),
    }
    if v.source is not None:
        upd["lost_since_ns"] = None
        upd["osc_dir"] = 0
    g = tick.game
    if g is not None and g.phase == "penalty_shootout":
        return penalty_step(m, tick, v, cfg, upd)
    return _Step(m, tick, v, cfg, upd).run()


class _Step:
    __slots__ = ("m", "tick", "v", "cfg", "upd", "head", "now", "_poi", "note", "why_not")

    def __init__(self, m: GoalieMemory, tick: Tick, v: View, cfg: BehaviourConfig, upd: dict[str, Any]):
        self.m, self.tick, self.v, self.cfg, self.upd, self.now = m, tick, v, cfg, upd, v.now
        self._poi: Optional[Intercept] = None
        self.note = ""                          # an event of this tick the decision must mention
        self.why_not = ""                       # set where the block rule is considered
        if v.source is not None:
            self.head = track_head(cfg, v, upd["camera"])
        else:
            self.head = HeadCommand(mode="scan", camera="top")

    def out(self, state: str, action: str, reason: str, head: Optional[HeadCommand] = None,
            **kw: Any) -> tuple[GoalieMemory, GoalieDecision]:
        action, extra, posture, since = apply_dwell(self.cfg, self.m, action, self.now)
        mem = replace(self.m, state=state, posture=posture, posture_since_ns=since, **self.upd)
        note = f"; {self.note}" if self.note else ""
        kw.setdefault("why_not", self.why_not)
        return mem, decision(self.tick, state, action, reason + extra + note, head or self.head, **kw)

    def _reset_block(self) -> None:
        self.upd.update(confirm_action=None, confirm_count=0, block_action=None, block_ns=None)

    # ------------------------------------------------------------------ the rules
    def run(self) -> tuple[GoalieMemory, GoalieDecision]:
        m, v, cfg, upd, now = self.m, self.v, self.cfg, self.upd, self.now
        g = self.tick.game
        if g is not None and g.state != "playing":
            self._reset_block()
            upd.update(attacking=False, striker=None, localise_start_ns=None, localise_rule=0)
            if g.state == "ready":
                return self.reposition("game state ready", force=True)
            st = "track_ball" if v.source else "find_ball"
            return self.out(st, "stand", f"game state {g.state}: stand still"
                            + (f", track the {v.source} ball" if v.source else ", head scan"))
        pen = self.tick.penalty
        if pen is not None and pen.penalised:
            self._reset_block()
            upd.update(reposition=True, reposition_why="after a penalty", attacking=False, striker=None,
                       localise_start_ns=None, localise_rule=0)
            left = f", {pen.secs_remaining:.0f} s left" if pen.secs_remaining is not None else ""
            return self.out("penalised", "stand", f"penalised ({pen.reason}{left}): stand still; "
                            "reposition to the goal centre when back (§4.1.6)")
        if v.stance in NOT_READY:
            upd.update(reposition=True, reposition_why=f"after {v.stance}", attacking=False, striker=None,
                       localise_start_ns=None, localise_rule=0)
            self._reset_block()
            st = "defend" if v.stance.startswith("dive") else "reposition"
            return self.out(st, "none", f"stance {v.stance}: not ready, keep; reposition to the goal centre when up")
        if v.stance == "kick":
            return self.out("attack", "none", "kick in progress (stance kick): keep")
        if m.block_action is not None:
            a = m.block_action
            held = (now - (now if m.block_ns is None else m.block_ns)) * 1e-9
            hold = cfg.squat_hold_s if a == "squat" else cfg.dive_hold_s
            if held < hold:
                return self.out("defend", a, f"{a} commanded {held:.2f} s ago: hold ({held:.2f} s < {hold:g} s)",
                                confirm=m.confirm_count)
            self._reset_block()
            self.m = m = replace(m, confirm_action=None, confirm_count=0)   # a new block needs 7 new frames
            if a != "squat":
                upd.update(reposition=True, reposition_why=f"{a} not reported by the motion in {hold:g} s")
        c = self.intercept()
        if c.fire is not None:
            upd.update(block_action=c.fire, block_ns=now, attacking=False, striker=None,
                       localise_start_ns=None, localise_rule=0)
            return self.out("defend", c.fire, c.text, intercept=self._poi, confirm=c.count)
        attack = self.attack()
        if attack is not None:
            return attack
        if not upd.get("reposition", m.reposition) and v.pose_ok and not in_box(cfg, v.px, v.py, cfg.box_margin_mm):
            upd.update(reposition=True, reposition_why=f"pose ({v.px:.0f}, {v.py:.0f}) outside the goal box")
        if upd.get("reposition", m.reposition):
            r = self.reposition(upd.get("reposition_why", m.reposition_why))
            if r is not None:
                return r
        loc = self.localise()
        if loc is not None:
            return loc
        if v.source is not None:
            if v.fx >= cfg.far_half_x_mm:
                return self.out("track_ball", "tall",
                                f"track_ball: {v.source} ball field x {v.fx:.0f} mm >= {cfg.far_half_x_mm:g} mm "
                                f"(far half): stand tall and track", region=m.region)
            return self.patrol(c)
        return self.find_ball()

    def intercept(self) -> Confirmed:
        v, cfg, m = self.v, self.cfg, self.m
        self._poi = None
        ic: Optional[Intercept] = None
        if v.source != "own":
            c = Confirmed(None, None, 0, "no own ball: no intercept")
        elif not v.dist < cfg.defend_distance_mm:
            c = Confirmed(None, None, 0, f"ball {v.dist:.0f} mm >= {cfg.defend_distance_mm:g} mm: no intercept")
        elif cfg.intercept_requires_moving and not v.moving:
            c = Confirmed(None, None, 0, "ball stationary: no intercept")
        else:
            if cfg.intercept_frame == "field":
                ic = intercept_field(cfg, v.px, v.py, v.pth, v.rx, v.ry, v.vx, v.vy, cfg.min_approach_speed_mm_s)
            else:
                ic = intercept_robot(cfg, v.rx, v.ry, v.vx, v.vy, cfg.min_approach_speed_mm_s)
            self._poi = ic
            c = confirm_block(ic, m.confirm_action, m.confirm_count, cfg.confirm_frames,
                              cfg.dive_distance_mm, cfg.squat_distance_mm)
        self.upd.update(confirm_action=c.action, confirm_count=c.count)
        rule = BlockRule(cfg.confirm_frames, cfg.dive_distance_mm, cfg.squat_distance_mm, cfg.defend_distance_mm,
                         cfg.min_approach_speed_mm_s)
        self.why_not = why_not(cfg, rule, own=v.source == "own", frames_unseen=v.frames_unseen, distance_mm=v.dist,
                               moving=v.moving, ball_y_mm=v.ry if v.source else 0.0, ic=ic, c=c)
        return c

    def attack(self) -> Optional[tuple[GoalieMemory, GoalieDecision]]:
        v, cfg, m, upd = self.v, self.cfg, self.m, self.upd
        mg = cfg.attack_exit_margin_mm if m.attacking else 0.0
        near = v.dist < cfg.attack_distance_mm + mg
        box = v.fx < cfg.attack_box_x_mm + mg and abs(v.fy) < cfg.attack_box_abs_y_mm + mg
        if not (v.source == "own" and v.stationary and (near or box)):
            if m.attacking:
                upd.update(attacking=False, striker=None)
            return None
        if near:
            why = f"ball stationary, {v.dist:.0f} mm < {cfg.attack_distance_mm + mg:g} mm"
        else:
            why = (f"ball stationary at ({v.fx:.0f}, {v.fy:.0f}): x < {cfg.attack_box_x_mm + mg:g} mm "
                   f"and |y| < {cfg.attack_box_abs_y_mm + mg:g} mm")
        bp = between_posts(cfg, v.px, v.py)
        fvx, fvy = rotate(v.vx, v.vy, v.pth)
        sm, cmd = striker_step(m.striker, (v.px, v.py, v.pth), (v.fx, v.fy), (fvx, fvy),
                               (cfg.target_goal_x_mm, cfg.target_goal_y_mm), cfg, goalie=True,
                               between_posts=bp, pose_sd_mm=v.pos_sd)
        upd.update(attacking=True, striker=sm, localise_start_ns=None, localise_rule=0)
        target = (cmd.target_x_mm, cmd.target_y_mm, cmd.target_theta_rad)
        reason = f"attack: {why}; {cmd.reason}"
        if cmd.phase == "localise":
            head = HeadCommand(mode="localise_scan", camera="top", yaw_rad=float(self._side() * cfg.localise_side_yaw_rad))
            return self.out("localise", self._still(), reason, head, target=target)
        if cmd.kick is not None:
            upd["kicks"] = m.kicks + 1
            return self.out("attack", cmd.kick, reason, target=target, kick=cmd.kick)
        if cmd.phase == "cooldown":
            return self.out("attack", "stand", reason, target=target)
        return self.out("attack", "walk", reason, walk=cmd.walk, target=target)

    def reposition(self, why: str, force: bool = False) -> Optional[tuple[GoalieMemory, GoalieDecision]]:
        v, cfg, upd = self.v, self.cfg, self.upd
        tx, ty = cfg.centre_target_x_mm, cfg.centre_target_y_mm
        d = math.hypot(tx - v.px, ty - v.py)
        terr = wrap(0.0 - v.pth)
        tol = math.radians(cfg.reposition_theta_deg)
        if d < cfg.arrive_mm and abs(terr) < tol:
            if force:
                return self.out("reposition", "stand", f"reposition ({why}): at the goal centre, "
                                f"{d:.0f} mm < {cfg.arrive_mm:g} mm: stand", target=(tx, ty, 0.0))
            upd.update(reposition=False, reposition_why="", region="centre")
            return None
        turn = terr if d < _FAR_WALK_MM else wrap(math.atan2(ty - v.py, tx - v.px) - v.pth)
        return self.out("reposition", "walk",
                        f"reposition ({why}): walk to the goal centre ({tx:.0f}, {ty:.0f}), "
                        f"{d:.0f} mm / heading error {math.degrees(abs(terr)):.0f} deg "
                        f"(arrive < {cfg.arrive_mm:g} mm, < {cfg.reposition_theta_deg:g} deg)",
                        walk=walk_to(v, tx, ty, turn), target=(tx, ty, 0.0), region=self.m.region)

    def _side(self) -> float:
        r = self.m.region or self.m.ball_region
        if r == "left":
            return 1.0
        if r == "right":
            return -1.0
        return 1.0 if self.v.py >= 0.0 else -1.0

    def _still(self) -> str:
        """Keep a posture while scanning; stop walking."""
        return "none" if self.m.posture in POSTURES else "stand"

    def localise(self) -> Optional[tuple[GoalieMemory, GoalieDecision]]:
        v, cfg, m, upd, now = self.v, self.cfg, self.m, self.upd, self.now
        head = HeadCommand(mode="localise_scan", camera="top", yaw_rad=float(self._side() * cfg.localise_side_yaw_rad))
        side = "left" if self._side() > 0 else "right"
        if m.localise_start_ns is not None:
            el = (now - m.localise_start_ns) * 1e-9
            if v.loc:
                end = f"localise scan done after {el:.1f} s: {v.loc_why}"
            elif el >= cfg.localise_scan_s:
                end = f"localise scan timed out ({el:.1f} s >= {cfg.localise_scan_s:g} s)"
            elif v.source == "own" and v.moving and v.dist < cfg.defend_distance_mm:
                end = f"localise scan aborted: ball moving at {v.dist:.0f} mm < {cfg.defend_distance_mm:g} mm"
            else:
                return self.out("localise", self._still(),
                                f"localise (rule {m.localise_rule}): scan {el:.2f} s < {cfg.localise_scan_s:g} s, "
                                f"{side} post first; {v.loc_why}", head)
            upd.update(localise_start_ns=None, localise_rule=0)
            self.note = end                     # said by whichever rule decides this tick
            return None
        patrolling = v.source is not None and v.fx < cfg.far_half_x_mm
        reached = m.region is not None and m.region == m.ball_region
        since = None if m.last_scan_ns is None else (now - m.last_scan_ns) * 1e-9
        rule, why = localise_trigger(cfg, is_localised=v.loc, seen_streak=upd["seen_streak"],
                                     frames_unseen=v.frames_unseen,
                                     sure_stationary=upd["stationary_streak"] >= cfg.stationary_sure_frames,
                                     stationary=v.stationary, patrolling=patrolling,
                                     reached_region=reached, since_scan_s=since)
        if not rule:
            return None
        upd.update(localise_start_ns=now, last_scan_ns=now, localise_rule=rule)
        return self.out("localise", self._still(), f"localise {why}: start scan, {side} post first; {v.loc_why}", head)

    def patrol(self, c: Confirmed) -> tuple[GoalieMemory, GoalieDecision]:
        v, cfg, m, upd = self.v, self.cfg, self.m, self.upd
        reg, reg_why = classify_region(cfg, ball_heading_deg(cfg, v.fx, v.fy), m.ball_region)
        tx, ty = region_target(cfg, reg)
        d = math.hypot(tx - v.px, ty - v.py)
        region, note = m.region, ""
        if region == reg and cfg.patrol_readjust_mm > 0 and d > cfg.patrol_readjust_mm:
            region, note = None, f"; {d:.0f} mm > {cfg.patrol_readjust_mm:g} mm off target: readjust"
        if region != reg and d < cfg.arrive_mm:
            region, note = reg, f"; arrived {d:.0f} mm < {cfg.arrive_mm:g} mm: region {reg}"
        b = v.bearing
        deg = math.degrees(b)
        turning = m.facing_turn
        if not turning and abs(deg) > cfg.face_ball_deg:
            turning = True
        elif turning and abs(deg) < cfg.face_ball_done_deg:
            turning = False
        upd.update(ball_region=reg, region=region, facing_turn=turning)
        turn = b if turning else 0.0
        target = (tx, ty, v.pth + turn)
        face = (f"ball bearing {deg:.0f} deg, turning to face it (until < {cfg.face_ball_done_deg:g} deg)"
                if turning else f"facing the ball ({abs(deg):.0f} deg <= {cfg.face_ball_deg:g} deg)")
        if region != reg:
            return self.out("patrol", "walk", f"patrol: {reg_why}; walk to {reg} target ({tx:.0f}, {ty:.0f}), "
                            f"{d:.0f} mm >= {cfg.arrive_mm:g} mm; {face}{note}",
                            walk=walk_to(v, tx, ty, turn), target=target, region=reg)
        if turning:
            return self.out("patrol", "walk", f"patrol: at {reg} target; {face}{note}",
                            walk=WalkCommand(forward_mm=0.0, left_mm=0.0, turn_rad=float(b)),
                            target=target, region=reg)
        if v.dist < cfg.defend_distance_mm:
            return self.out("defend", "sit", f"defend: ball {v.dist:.0f} mm < {cfg.defend_distance_mm:g} mm, "
                            f"in position ({reg}), {face}: sit; {c.text}{note}",
                            region=reg, intercept=self._poi, confirm=c.count)
        return self.out("patrol", "stand", f"patrol: at {reg} target ({reg_why}); ball {v.dist:.0f} mm >= "
                        f"{cfg.defend_distance_mm:g} mm: stand{note}", region=reg)

    def find_ball(self) -> tuple[GoalieMemory, GoalieDecision]:
        v, cfg, m, upd, now = self.v, self.cfg, self.m, self.upd, self.now
        lost = m.lost_since_ns if m.lost_since_ns is not None else now
        upd["lost_since_ns"] = lost
        el = (now - lost) * 1e-9
        b_end = cfg.find_bottom_scan_s
        t_end = b_end + cfg.find_top_scan_s
        lead = f"find_ball: ball unseen {v.frames_unseen} frames, no team ball"
        if el < b_end:
            return self.out("find_ball", "stand", f"{lead}: head scan, bottom camera ({el:.1f} s < {b_end:g} s)",
                            HeadCommand(mode="scan", camera="bottom"))
        head = HeadCommand(mode="scan", camera="top")
        if el < t_end:
            return self.out("find_ball", "stand", f"{lead}: head scan, top camera ({el:.1f} s < {t_end:g} s)", head)
        if not v.pose_ok:
            return self.out("find_ball", "stand", f"{lead}: no pose, cannot oscillate by heading: head scan only", head)
        amp = math.radians(cfg.find_osc_amplitude_deg)
        h = v.pth
        d = m.osc_dir or (1 if h < 0 else -1)
        if d > 0 and h >= amp - cfg.find_osc_tolerance_rad:
            d = -1
        elif d < 0 and h <= -amp + cfg.find_osc_tolerance_rad:
            d = 1
        upd["osc_dir"] = d
        # Not wrapped: h is in (-pi, pi], so d * amp - h turns through the front of the field.
        # (Wrapped, a goalie facing its own goal at -144 deg "turned left towards +60" by
        # turning 156 deg right, through the back; within +-amp both agree, |turn| <= 2 amp.)
        turn = d * amp - wrap(h)
        return self.out("find_ball", "walk",
                        f"{lead}: head scans done ({el:.1f} s); oscillate by own heading {math.degrees(h):.0f} deg: "
                        f"turn {'left' if d > 0 else 'right'} towards {math.degrees(d * amp):+.0f} deg", head,
                        walk=WalkCommand(forward_mm=0.0, left_mm=0.0, turn_rad=float(turn)),
                        target=(v.px, v.py, d * amp))
