"""``offnao replay LOG``: re-run, check, diff, render and export."""

from __future__ import annotations

import json
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

from replay.annotate import AnnotatedWriter
from replay.compare import CheckReport, check, decision_diffs
from replay.config import load_config
from replay.replayer import Replayer

from .cli import UserError, warn
from .summary import ReplaySummary, progress


def make_replayer(args) -> Replayer:
    cfg = load_config(args.preset, args.config, args.overrides)
    robots = getattr(args, "robot", None)
    robots = set(robots) if isinstance(robots, list) else None  # `step --robot N` replays all
    return Replayer(args.log, cfg, robots=robots, team=getattr(args, "team", "logged"))


def _same_file(a: str, b: str) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        return Path(a).resolve() == Path(b).resolve()


def _check_outputs(args) -> None:
    for opt in ("mcap", "rrd", "video"):
        out = getattr(args, opt)
        if out and _same_file(out, args.log):
            raise UserError(f"{out}: --{opt} would overwrite the log being replayed")


@dataclass
class Pass:
    """One replay of a log: the check against the logged outputs, the summary, and (when
    asked for) the results kept for the renderers and the decision diffs."""

    check: CheckReport
    summary: ReplaySummary
    results: list = field(default_factory=list)
    diffs: list = field(default_factory=list)


def replay_pass(rp: Replayer, *, label: str, annotated: Optional[AnnotatedWriter] = None,
                keep: bool = False, diff: bool = False) -> Pass:
    """Replay once, feeding the annotated export (closed at the end) as it goes."""
    summary, results, diffs = ReplaySummary(), [], []

    def feed():
        for res in progress(rp.run(tap=annotated.group if annotated else None), rp.path, label):
            summary.add(res)
            if annotated:
                annotated.results([res])
            if keep:
                results.append(res)
            if diff:
                diffs.extend(decision_diffs([res]))
            yield res

    try:
        rep = check(feed())
    finally:
        if annotated:
            annotated.close()
    return Pass(rep, summary, results, diffs)


def run_replay(args) -> int:
    _check_outputs(args)
    rp = make_replayer(args)
    annotated = AnnotatedWriter(args.mcap, source=args.log, replayed=rp.robots) if args.mcap else None
    keep = bool(args.rrd or args.spawn or args.serve or args.video)
    done = replay_pass(rp, label="replay", annotated=annotated, keep=keep, diff=args.diff)
    rep, summary, results, diffs = done.check, done.summary, done.results, done.diffs
    for line in rp.warnings.lines(args.log):
        warn(line)
    if args.robot:
        missing = sorted(set(args.robot) - summary.robots)
        if missing:
            have = ", ".join(map(str, sorted(rp.seen_robots))) or "none"
            raise UserError(f"{args.log}: no ticks for robot {', '.join(map(str, missing))} "
                            f"(robots with ticks: {have})")
    if summary.ticks == 0:
        warn(f"{args.log}: no robot ticks (/robot/N/vision/ball messages) to replay")
    status = 1 if args.check and not rep.passed else 0

    out: dict = {"summary": summary.to_dict()}
    if args.check or args.diff:
        out["check"] = {"ok": rep.passed, "mismatches": rep.mismatches, "compared": rep.compared,
                        "not_compared": rep.missing_logged,
                        "first": rep.first.line() if rep.first else None,
                        "summary": rep.summary()}
    if args.diff:
        out["diff"] = {"differing_frames": len(diffs), "decisions": rep.compared["behaviour"],
                       "frames": [d.__dict__ for d in diffs]}
    lines: list[str] = []
    if args.diff:
        lines += [d.line() for d in diffs]
        starts = _run_starts(diffs)
        first = f"; they start at frames {', '.join(f'{r}:{f}' for r, f in starts[:8])}" if starts else ""
        more = f" and {len(starts) - 8} more" if len(starts) > 8 else ""
        lines.append(f"diff: {len(diffs)} of {rep.compared['behaviour']} decisions differ from the logged ones, "
                     f"in {len(starts)} runs{first}{more} (robot:frame)")
        out["diff"]["runs"] = [{"robot": r, "frame": f} for r, f in starts]
    if args.check:
        lines.append(rep.summary())
    lines.append(summary.line())
    lines += _file_sinks(args, results, rp.config)
    if args.json:
        out["outputs"] = [l for l in lines if l.startswith("wrote ")]
    if args.spawn or args.serve:
        url = _live(args, results, rp.config)
        lines.append(f"serving the Rerun web viewer at {url} (Ctrl-C to stop)" if args.serve
                     else f"streaming to the native viewer at {url}")
        out["viewer"] = str(url)
    if args.json:
        print(json.dumps(out, sort_keys=True, default=str), flush=True)
    else:
        print("\n".join(lines), flush=True)
    if args.serve:
        _wait_until_stopped()
    return status


def _run_starts(diffs) -> list[tuple[int, int]]:
    """(robot, frame) where each run of consecutive differing ticks begins: the points where
    a what-if first diverges (the ticks after it follow a world that did not respond to the
    new decision, since replay is open loop)."""
    starts, last = [], {}
    for d in diffs:
        if last.get(d.robot) != d.frame - 1:
            starts.append((d.robot, d.frame))
        last[d.robot] = d.frame
    return starts


def _file_sinks(args, results: list, config=None) -> list[str]:
    lines = []
    if args.mcap:
        lines.append(f"wrote {args.mcap} (annotated log)")
    if args.rrd:
        from . import render
        s = render.write_rrd(results, args.rrd, recording_name=args.log, config=config)
        lines.append(f"wrote {args.rrd} ({s})")
    if args.video:
        from .video import write_mp4
        robot: Optional[int] = args.robot[0] if args.robot else None
        s = write_mp4(results, args.video, robot=robot)
        lines.append(f"wrote {args.video} ({s.frames} frames, {s.width}x{s.height}, H.264, robot {s.robot})")
    return lines


def _live(args, results: list, config=None):
    from . import render
    try:
        return render.stream(results, spawn=args.spawn, serve=args.serve, port=args.port,
                             recording_name=args.log, config=config)
    except RuntimeError as e:  # a port in use, or rerun --serve-web failed to start
        raise UserError(str(e)) from None


def _wait_until_stopped() -> None:
    """Serve until Ctrl-C, SIGTERM or SIGHUP. The `rerun` server runs in its own process
    group and is stopped at interpreter exit (atexit), which a default SIGTERM would skip,
    leaving it running; so SIGTERM and SIGHUP end the wait like Ctrl-C."""
    import signal
    import time

    def _stop(signum, frame):
        raise KeyboardInterrupt

    for sig in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, _stop)
    try:
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        print("stopped serving", file=sys.stderr)
