"""``offnao info BAG``: what a ROS 2 bag holds, and which import profile fits it."""

from __future__ import annotations

from typing import Any

from replay.io.bag.convert import CumulativeOdometry
from replay.io.bag.importer import describe_misfit
from replay.io.bag.profile import best_match, load_profile
from replay.io.bag.source import BagSource, duration_s


def bag_info(path: str) -> dict[str, Any]:
    with BagSource(path) as src:
        stats = src.topic_stats()
        prof, fits = best_match(src.topics)
        first = [s.first_ns for s in stats if s.first_ns is not None]
        last = [s.last_ns for s in stats if s.last_ns is not None]
        odo = None
        if prof is not None and prof.topics.odometry in src.topics:
            odo = _odometry_path(src, prof)
        return {
            "file": path,
            "format": f"ROS 2 bag ({'directory' if src.kind == 'directory' else src.kind})",
            "storage": src.kind,
            "ros_distro": src.distro,
            "messages": sum(s.count for s in stats),
            "start_ns": min(first) if first else None,
            "end_ns": max(last) if last else None,
            "duration_s": duration_s(stats),
            "topics": [{"topic": s.topic, "type": s.msgtype, "messages": s.count, "rate_hz": s.rate_hz,
                        "decoded": s.topic not in src.stats.undefined} for s in stats],
            "profile": prof.name if prof is not None else None,
            "profiles": [{"profile": m.profile, "fits": m.matches, "present": m.present, "missing": m.missing,
                          "wrong_type": m.wrong_type,
                          "why": "fits" if m.matches else describe_misfit(m, load_profile(m.profile))} for m in fits],
            "odometry_path_mm": odo,
            "warnings": src.stats.warnings(path),
        }


def _odometry_path(src: BagSource, prof) -> float:
    """Path length of the odometry (mm), resets excluded: the import's rule."""
    odo = CumulativeOdometry(prof.odometry)
    for topic, typ, _, data in src.messages([prof.topics.odometry]):
        m = src.decode(topic, typ, data)
        if m is not None:
            odo.add(float(m.forward), float(m.left), float(m.turn))
    return odo.distance_mm


def format_bag_info(d: dict[str, Any]) -> str:
    lines = [f"file:        {d['file']}", f"format:      {d['format']}" + (f", ROS {d['ros_distro']}" if d["ros_distro"] else ""),
             f"messages:    {d['messages']}", f"duration:    {d['duration_s']:.3f} s"]
    if d["topics"]:
        lines.append("topics:")
        w = max(len(t["topic"]) for t in d["topics"])
        for t in d["topics"]:
            rate = f"{t['rate_hz']:7.2f} Hz" if t["rate_hz"] else "        - "
            mark = "" if t["decoded"] else "  (no definition)"
            lines.append(f"  {t['topic']:<{w}}  {t['messages']:8d}  {rate}  {t['type']}{mark}")
    if d["profile"]:
        lines.append(f"profile:     {d['profile']} fits (offnao import / replay read it with it)")
    else:
        lines.append("profile:     none fits: offnao cannot replay this bag without a profile (--profile FILE.toml)")
    for p in d["profiles"]:
        if p["profile"] != d["profile"]:
            lines.append(f"             {p['profile']}: {p['why']}")
    if d["odometry_path_mm"] is not None:
        lines.append(f"odometry:    {d['odometry_path_mm'] / 1000:.2f} m walked (path length, resets excluded)")
    for wl in d["warnings"]:
        lines.append(f"warning:     {wl}")
    return "\n".join(lines)
