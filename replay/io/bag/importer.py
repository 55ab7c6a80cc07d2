"""Importing bags: one bag per robot, merged onto one timeline, written as an offnao log.

    report = import_bags(["nao1/", "nao2.db3"], "match.mcap", profile="runswift-2025")

Each bag is read through its profile (given, or the best match of its topics) by
``convert.RobotBag``; the robots' records are merged by receive time (the robots' own clocks:
a team's robots keep them in sync) and written with the tick rule of docs/log-format.md
(inputs first, the vision message last at equal times). The GameController's state is one
``/game`` topic: a change seen by any robot's bag is written once. The log's metadata names
the source, the profile and the field (the profile's), so a replay plays on it.
"""

from __future__ import annotations

import heapq
import json
import os
from dataclasses import dataclass, field
from typing import Iterator, Optional, Sequence

from replay.core import records as r
from replay.core import topics as tp
from replay.core.errors import LogError
from replay.io.bag.convert import ImportStats, RobotBag
from replay.io.bag.profile import Match, Profile, best_match, load_profile, match
from replay.io.bag.source import BagSource
from replay.io.writer import LogWriter

# vision last among a robot's records of one time (the writers' rule); everything else first
_ORDER = {"vision/ball": 2}


@dataclass
class ImportReport:
    out: str
    profile: str
    field: str
    robots: list[ImportStats] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    messages_in: int = 0
    records_out: int = 0

    def lines(self) -> list[str]:
        out = []
        for s in self.robots:
            out.append(f"robot {s.player}: {s.ticks} ticks ({s.ball_ticks} with a ball, {s.synthetic_ticks} "
                       f"synthesised), {s.detections_dropped} detections below the confidence threshold, "
                       f"odometry {s.odometry_distance_mm / 1000:.2f} m walked and {s.odometry_turn_rad:.2f} rad "
                       f"turned ({s.odometry_resets} resets), {s.team_packets} team packets, {s.images} images"
                       + (f", {s.robot_detections} robots seen" if s.robot_detections else "")
                       + (f" ({s.robots_dropped} obstacles without a usable position, dropped)" if s.robots_dropped else ""))
        return out


def resolve_profile(src: BagSource, profile: Optional[str]) -> tuple[Profile, Match]:
    """The profile to read a bag with: the one named, or the best match of its topics.
    LogError (one line: which inputs each profile misses) when none fits."""
    if profile is not None:
        prof = load_profile(profile)
        m = match(prof, src.topics)
        if not m.matches:
            raise LogError(f"{src.path}: does not fit profile {prof.name}: {describe_misfit(m, prof)}")
        return prof, m
    prof, fits = best_match(src.topics)
    if prof is None:
        why = "; ".join(f"{m.profile}: {describe_misfit(m, load_profile(m.profile))}" for m in fits)
        raise LogError(f"{src.path}: no profile fits this bag ({why}); name one with --profile")
    return prof, next(m for m in fits if m.profile == prof.name)


def describe_misfit(m: Match, prof: Profile) -> str:
    topics = prof.topic_types()
    parts = []
    if "odometry" not in m.present:
        t = topics.get("odometry", ("(none)", None))[0]
        parts.append(f"no odometry ({t}), which every tick needs")
    parts += m.wrong_type
    if m.missing:
        parts.append("missing " + ", ".join(f"{n} ({topics[n][0]})" for n in m.missing if n != "odometry"))
    return "; ".join(p for p in parts if p) or "fits"


def _robot_stream(rb: RobotBag, seq: int) -> Iterator[tuple[int, int, int, int, str, r.Record]]:
    n = 0
    for t, suffix, rec in rb.records():
        n += 1
        yield t, _ORDER.get(suffix, 1), seq, n, suffix, rec


def import_bags(paths: Sequence[str | os.PathLike], out: str | os.PathLike, *, profile: Optional[str] = None,
                players: Optional[Sequence[Optional[int]]] = None) -> ImportReport:
    """Convert bags (one per robot) into one offnao log at ``out`` (written atomically)."""
    if not paths:
        raise LogError("no bag to import")
    players = list(players or [])
    sources, robots, profs = [], [], []
    try:
        for i, p in enumerate(paths):
            src = BagSource(p)
            sources.append(src)
            prof, _ = resolve_profile(src, profile)
            profs.append(prof)
            robots.append(RobotBag(src, prof, players[i] if i < len(players) else None))
        names = {p.name for p in profs}
        if len(names) > 1:
            raise LogError(f"the bags fit different profiles ({', '.join(sorted(names))}); name one with --profile")
        nums = [rb.player for rb in robots]
        if len(set(nums)) != len(nums):
            dup = next(n for n in nums if nums.count(n) > 1)
            which = [os.fspath(p) for p, n in zip(paths, nums) if n == dup]
            raise LogError(f"two bags are the same player {dup} ({', '.join(which)}); give each its --player")
        prof = profs[0]
        meta = {"source": "rosbag2", "profile": prof.name, "field": prof.field,
                "bags": json.dumps([os.fspath(p) for p in paths])}
        report = ImportReport(str(out), prof.name, prof.field)
        last_game = None
        with LogWriter(out, metadata=meta) as w:
            streams = [_robot_stream(rb, i) for i, rb in enumerate(robots)]
            for t, _, seq, _, suffix, rec in heapq.merge(*streams, key=lambda e: e[:4]):
                if suffix == "game":
                    if (rec.state, rec.phase) == last_game:    # every robot's bag sees the same GameController
                        continue
                    last_game = (rec.state, rec.phase)
                    w.write(tp.GAME, rec, t)
                else:
                    w.write(tp.robot_topic(robots[seq].player, suffix), rec, t)
                report.records_out += 1
        for src, rb in zip(sources, robots):
            report.robots.append(rb.stats)
            report.messages_in += src.stats.messages
            report.warnings += [f"{src.path}: {n}" for n in rb.stats.notes] + src.stats.warnings(src.path)
        return report
    finally:
        for s in sources:
            s.close()
