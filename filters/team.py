"""The team ball (report §3.2.5): inverse-variance fusion of every robot's field-frame ball.

Each contributor i gives a field-frame position x_i and a scalar variance sigma_i^2:

    mean = sum(x_i / sigma_i^2) / sum(1 / sigma_i^2),    var = 1 / sum(1 / sigma_i^2)

* The own robot's sigma^2 is the mean eigenvalue (trace / 2) of its ball covariance (robot
  frame; the trace is rotation invariant), plus the pose's position variance (trace / 2 of
  the pose covariance's x-y block), plus the pose heading variance times the ball distance
  squared (a heading error swings the ball sideways), plus ``team_age_var_mm2_s`` per second
  since the own ball was last seen. Without that last term a ball lost 5 s ago kept 69-86 %
  of the weight against a teammate that sees it, and was broadcast as if it were fresh: the
  stationary mode's variance barely grows while unseen (ours; docs/filters.md).
* A teammate's packet is kept until it is older than ``team_max_age_s``; its variance grows
  by ``team_age_var_mm2_s`` per second of age. Its age runs from its *effective* send time,
  ``min(sent_ns, received)``: a packet cannot have been sent after it arrived, so a sender
  whose clock runs ahead cannot lock its slot with a packet "from the future" (it used to
  hold a stale ball for 5 s while every fresh packet was ignored as older).
* Every sigma_i^2 is clipped to [team_min_var_mm2, team_invalid_var_mm2) and contributors
  with a non-finite position or variance are dropped (as are non-positive variances: a negative
  variance is a corrupt packet, not a certain one), so var > 0 by construction.
"""

from __future__ import annotations

import math
from typing import Optional

import msgspec

from filters.config import FilterConfig
from replay.core import records as r
from replay.core.tick import Tick


class Held(msgspec.Struct, frozen=True):
    """A teammate's newest packet and its effective send time (never after its arrival)."""

    packet: r.TeamPacket
    sent_ns: int


class TeamState(msgspec.Struct, frozen=True):
    held: tuple[Held, ...] = ()                 # newest packet per sender, sorted by sender
    own_seen_ns: Optional[int] = None           # when the own ball was last seen

    @property
    def packets(self) -> tuple[r.TeamPacket, ...]:
        return tuple(h.packet for h in self.held)


def own_variance(tick: Tick, own: r.BallEstimate) -> float:
    """Field-frame scalar variance of the own ball (mm^2), pose uncertainty included."""
    c = own.cov
    var = 0.5 * (c[0][0] + c[1][1])
    pose = tick.pose
    if pose is not None:
        pc = pose.cov
        try:
            var += 0.5 * (pc[0][0] + pc[1][1]) + pc[2][2] * (own.x_mm ** 2 + own.y_mm ** 2)
        except (IndexError, TypeError):        # a malformed pose covariance: no pose term
            return math.inf
    return var


_MAX_ABS_MM = 1.0e9      # positions beyond a million metres are garbage, not a ball


def _usable(x: float, y: float, var: float, cfg: FilterConfig) -> bool:
    """Finite, plausible position and a positive variance below the 'no ball' value."""
    return (abs(x) < _MAX_ABS_MM and abs(y) < _MAX_ABS_MM
            and 0.0 < var < cfg.team_invalid_var_mm2)


def _own_seen_ns(state: Optional[TeamState], tick: Tick, own: r.BallEstimate) -> Optional[int]:
    if own.valid and own.seen:
        return tick.time_ns
    return state.own_seen_ns if state is not None else None


def own_term(tick: Tick, own: r.BallEstimate, seen_ns: Optional[int], cfg: FilterConfig) -> float:
    """The own ball's field-frame variance as the team ball weighs it: its filter variance and
    pose terms, plus the time since it was last seen at ``team_age_var_mm2_s``."""
    var = own_variance(tick, own)
    if seen_ns is not None:
        var += cfg.team_age_var_mm2_s * max(tick.time_ns - seen_ns, 0) * 1e-9
    return var


def team_packet(tick: Tick, own: r.BallEstimate, state: Optional[TeamState],
                cfg: FilterConfig) -> r.TeamPacket:
    """What this robot broadcasts: its field-frame ball and variance (``own_term``, so a ball
    not seen for a while goes out with the uncertainty it has), and where it is (its pose
    estimate: a teammate's IMM knows from it when a ball is at this robot's feet), sent now.
    ``state`` is the team state after this tick's ``team_step``."""
    seen_ns = state.own_seen_ns if state is not None else None
    var = own_term(tick, own, seen_ns, cfg) if own.valid else cfg.team_invalid_var_mm2
    x, y = float(own.field_x_mm), float(own.field_y_mm)
    if not _usable(x, y, var, cfg):
        x, y, var = 0.0, 0.0, cfg.team_invalid_var_mm2
    pose = tick.pose
    known = pose is not None and math.isfinite(pose.x_mm) and math.isfinite(pose.y_mm)
    return r.TeamPacket(sender=tick.robot, ball_x_mm=x, ball_y_mm=y,
                        ball_var_mm2=float(max(var, cfg.team_min_var_mm2)), sent_ns=tick.time_ns,
                        sender_x_mm=float(pose.x_mm) if known else None,
                        sender_y_mm=float(pose.y_mm) if known else None)


def team_step(state: Optional[TeamState], tick: Tick, own: r.BallEstimate,
              cfg: FilterConfig) -> tuple[TeamState, r.TeamBall]:
    now = tick.time_ns
    held = state.held if state is not None else ()
    if tick.team_rx:
        latest = {h.packet.sender: h for h in held}
        for p in tick.team_rx:                  # arrival order; each arrived by this tick
            if p.sender == tick.robot:
                continue
            sent = min(p.sent_ns, now)
            old = latest.get(p.sender)
            if old is None or sent >= old.sent_ns:
                latest[p.sender] = Held(p, sent)
        held = tuple(latest[s] for s in sorted(latest))
    max_age = cfg.team_max_age_s
    kept = held                                 # held is by sender; a new tuple only when one expires:
    for k, h in enumerate(held):                # the ones before the first expired one, then the rest
        if not (now - h.sent_ns) * 1e-9 <= max_age:     # that are not
            kept = held[:k] + tuple(g for g in held[k + 1:] if (now - g.sent_ns) * 1e-9 <= max_age)
            break
    seen_ns = _own_seen_ns(state, tick, own)

    # inverse-variance sums, the own ball first, then the packets by sender (one pass, no term
    # list: this runs every tick, docs/performance.md "Ninth pass")
    sw = swx = swy = 0.0
    contributors: list[int] = []
    floor = cfg.team_min_var_mm2
    if own.valid:
        x, y, var = float(own.field_x_mm), float(own.field_y_mm), own_term(tick, own, seen_ns, cfg)
        if _usable(x, y, var, cfg):
            inv = 1.0 / max(var, floor)
            sw += inv                           # added to 0.0, not assigned: 0.0 + -0.0 is 0.0
            swx += inv * x
            swy += inv * y
            contributors.append(tick.robot)
    age_var = cfg.team_age_var_mm2_s
    for h in kept:
        p = h.packet
        x, y, var = float(p.ball_x_mm), float(p.ball_y_mm), float(p.ball_var_mm2) + age_var * ((now - h.sent_ns) * 1e-9)
        if not _usable(x, y, var, cfg):
            continue
        inv = 1.0 / max(var, floor)
        sw += inv
        swx += inv * x
        swy += inv * y
        contributors.append(p.sender)
    new_state = TeamState(kept, seen_ns)
    if not contributors:
        return new_state, r.TeamBall(frame=tick.frame, x_mm=0.0, y_mm=0.0,
                                     var_mm2=float(cfg.team_invalid_var_mm2), contributors=[], valid=False)
    return new_state, r.TeamBall(frame=tick.frame, x_mm=swx / sw, y_mm=swy / sw, var_mm2=1.0 / sw,
                                 contributors=sorted(contributors), valid=True)
