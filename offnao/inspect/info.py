"""``offnao info``: what a log holds, for people (and ``--json`` for scripts)."""

from __future__ import annotations

from collections import defaultdict
from typing import Any

from offnao.errors import printable
from replay.core import records as r
from replay.core import topics as tp
from replay.io.reader import LogReader


def log_info(path: str) -> dict[str, Any]:
    reader = LogReader(path)
    counts: dict[str, int] = defaultdict(int)
    first_t: dict[str, int] = {}
    last_t: dict[str, int] = {}
    schema_of: dict[str, str] = {}
    roles: dict[int, dict[str, Any]] = {}
    robots: set[int] = set()
    t0 = t1 = None
    for msg in reader:
        counts[msg.topic] += 1
        first_t.setdefault(msg.topic, msg.log_time_ns)
        last_t[msg.topic] = msg.log_time_ns
        schema_of.setdefault(msg.topic, msg.schema_name)
        t0 = msg.log_time_ns if t0 is None else min(t0, msg.log_time_ns)
        t1 = msg.log_time_ns if t1 is None else max(t1, msg.log_time_ns)
        if msg.robot is not None and not msg.topic.startswith("/truth"):
            robots.add(msg.robot)
        if isinstance(msg.record, r.RobotInfo):
            roles[msg.robot] = {"player": msg.record.player, "team": msg.record.team, "role": msg.record.role}
    st = reader.stats
    duration = (t1 - t0) / 1e9 if t0 is not None else 0.0
    topics = []
    for topic in sorted(counts):
        n = counts[topic]
        span = (last_t[topic] - first_t[topic]) / 1e9
        rate = (n - 1) / span if n > 1 and span > 0 else None
        info = tp.parse(topic)
        topics.append({"topic": topic, "messages": n, "rate_hz": rate, "schema": schema_of[topic],
                       "known": info is not None and schema_of[topic] in r.BY_SCHEMA_NAME})
    meta = st.metadata.get("offnao", {})
    return {
        "file": path,
        "format_version": meta.get("format_version"),
        "offnao_log": bool(meta) or any(t["known"] for t in topics),
        "messages": st.messages,
        "start_ns": t0,
        "end_ns": t1,
        "duration_s": duration,
        "robots": [{"robot": n, **roles.get(n, {})} for n in sorted(robots)],
        "ground_truth": any(t.startswith("/truth/") for t in counts),
        "topics": topics,
        "schemas": dict(sorted(st.schemas.items())),
        "metadata": st.metadata,
        "attachments": st.attachments,
        "invalid_messages": st.invalid,
        "truncated": st.truncated,
        "warnings": st.warnings(path),
    }


_NAME = 100   # characters of a topic or schema name shown in a row (the rest is counted)


def format_info(d: dict[str, Any]) -> str:
    """The text report; every text taken from the log is escaped (one line per row)."""
    lines = [f"file:        {printable(d['file'])}"]
    fv = d["format_version"]
    lines.append(f"format:      offnao log v{fv}" if fv else
                 f"format:      MCAP{' (offnao topics, no format metadata)' if d['offnao_log'] else ' (not an offnao log)'}")
    lines.append(f"messages:    {d['messages']}")
    lines.append(f"duration:    {d['duration_s']:.3f} s")
    if d["robots"]:
        rob = ", ".join(f"{x['robot']}" + (f" ({x['role']}, team {x['team']})" if "role" in x else "")
                        for x in d["robots"])
        lines.append(f"robots:      {rob}")
    lines.append(f"truth:       {'yes' if d['ground_truth'] else 'no'}")
    if d["topics"]:
        lines.append("topics:")
        # names from the log are escaped here (a newline in a topic must not start a row) and
        # shortened, so one long name cannot push every row's figures off the line
        names = {t["topic"]: printable(t["topic"], _NAME) for t in d["topics"]}
        w = max(len(n) for n in names.values())
        for t in d["topics"]:
            rate = f"{t['rate_hz']:7.2f} Hz" if t["rate_hz"] else "        - "
            mark = "" if t["known"] else "  (unknown, kept)"
            schema = printable(t["schema"], _NAME) if t["schema"] else "(no schema)"
            lines.append(f"  {names[t['topic']]:<{w}}  {t['messages']:8d}  {rate}  {schema}{mark}")
    if d["schemas"]:
        lines.append("schemas:     " + ", ".join(f"{printable(k, _NAME) if k else '(unnamed)'} [{printable(v, _NAME)}]"
                                               for k, v in d["schemas"].items()))
    if d["attachments"]:
        lines.append(f"attachments: {d['attachments']}")
    for wl in d["warnings"]:
        lines.append(f"warning:     {printable(wl)}")
    return "\n".join(lines)
