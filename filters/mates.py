"""Where the other robots are, for the IMM's transition model (ours; docs/filters.md, "Robots at
the ball"): the teammates from their packets, and any robot the camera sees.

A teammate's team packet carries its pose estimate (``TeamPacket.sender_x_mm``/``sender_y_mm``,
as rUNSWift's robots broadcast ``robot_pos_x``/``robot_pos_y``). The IMM holds each teammate's
last position (``held_mates``) and, while the ball is at one's feet (``ball_at_a_mate``), uses
``imm_near_kick_rate_per_s`` as the chain's kick rate: a ball at a robot's feet is the one
about to be kicked or pushed. Positions are (sender, field x mm, field y mm, sent_ns) tuples,
so that the IMM's state stays a plain, comparable record. A robot the camera sees
(``VisionRobots``, either team) counts while its detection is younger than
``imm_seen_robot_age_s`` (``held_sightings``, ``ball_at_a_seen_robot``), in the robot frame it
was seen in.
"""

from __future__ import annotations

import math
from typing import Optional

from filters.config import FilterConfig
from replay.core import records as r
from replay.core.geometry import polar_to_xy, to_field
from replay.core.tick import Tick

Mate = tuple[int, float, float, int]


def held_mates(held: tuple[Mate, ...], tick: Tick, cfg: FilterConfig) -> tuple[Mate, ...]:
    """Each teammate's last known position (field frame): the held ones updated by this tick's
    packets that carry one (not the robot's own echo, finite, not older than the one held),
    sorted by sender, and dropped once older than ``imm_mate_age_s``. A packet's time is
    ``min(sent_ns, now)``, as for the team ball (``filters.team``): one stamped in the future
    (a sender's clock ahead, or a hostile log) would otherwise never expire and hold its
    position against every later packet of that sender."""
    rx = tick.team_rx
    now = tick.time_ns
    oldest = now - round(cfg.imm_mate_age_s * 1e9)
    if not rx:                                   # most ticks: only the expiry
        if not held or min(m[3] for m in held) >= oldest:
            return held
        return tuple(m for m in held if m[3] >= oldest)
    latest = {m[0]: m for m in held}
    for p in rx:
        x, y = p.sender_x_mm, p.sender_y_mm
        if x is not None and y is not None and p.sender != tick.robot and math.isfinite(x) and math.isfinite(y):
            sent = min(p.sent_ns, now)
            old = latest.get(p.sender)
            if old is None or sent >= old[3]:
                latest[p.sender] = (p.sender, float(x), float(y), sent)
    return tuple(sorted(m for m in latest.values() if m[3] >= oldest))


def ball_at_a_mate(ball: tuple[float, float], mates: tuple[Mate, ...], pose: Optional[r.RobotPose],
                   cfg: FilterConfig) -> bool:
    """Whether the ball (robot frame, put into the field frame through this robot's pose
    estimate) is within ``imm_near_reach_mm`` of a teammate's last known position. The robot's
    own feet are not a case: its kicks have their own rate, and a ball merely near it measured
    nothing (docs/filters.md)."""
    if not mates or pose is None:
        return False
    fx, fy = to_field(ball[0], ball[1], pose.x_mm, pose.y_mm, pose.theta_rad)
    reach = cfg.imm_near_reach_mm
    return any(math.hypot(mx - fx, my - fy) < reach for _, mx, my, _ in mates)


Sighted = tuple[tuple[float, float], ...]


def held_sightings(held: Sighted, held_ns: int, tick: Tick) -> tuple[Sighted, int]:
    """The robots of the newest robot detections (robot frame x, y mm) and their capture time:
    this tick's newest message if it has one (an empty one clears them; a sighting that is not
    finite is left out), else the held ones. The time is at most the tick's: a message can not
    be fresher than the tick that holds it."""
    if not tick.robots_rx:
        return held, held_ns
    t_ns, last = tick.robots_rx[-1]
    pts = []
    for s in last.robots:
        d, h = s.distance_mm, s.heading_rad
        if math.isfinite(d) and math.isfinite(h):
            pts.append(polar_to_xy(d, h))
    return tuple(pts), min(t_ns, tick.time_ns)


def ball_at_a_seen_robot(ball: tuple[float, float], sighted: Sighted, age_ns: int, cfg: FilterConfig) -> bool:
    """Whether the ball (robot frame) is within ``imm_near_reach_mm`` of a robot the camera saw,
    while that detection is younger than ``imm_seen_robot_age_s`` (``age_ns``; 0 s switches the
    rule off; not negative: after the log's time went back, detections from its future are not
    used)."""
    if not sighted or not 0 <= age_ns < cfg.imm_seen_robot_age_s * 1e9:
        return False
    bx, by = ball
    reach = cfg.imm_near_reach_mm
    return any(math.hypot(x - bx, y - by) < reach for x, y in sighted)


def ball_at_a_robot(ball: tuple[float, float], mates: tuple[Mate, ...], pose: Optional[r.RobotPose],
                    sighted: Sighted, age_ns: int, cfg: FilterConfig) -> bool:
    """The IMM's test: the ball at a teammate's feet or at a robot the camera sees."""
    return ball_at_a_mate(ball, mates, pose, cfg) or ball_at_a_seen_robot(ball, sighted, age_ns, cfg)
