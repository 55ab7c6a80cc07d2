"""``offnao replay LOG``: re-run, check, diff, render and export."""

from __future__ import annotations

import json
import sys
from typing import Optional

from replay.annotate import AnnotatedWriter
from replay.compare import check, decision_diffs
from replay.config import load_config
from replay.replayer import Replayer

from .cli import UserError, warn
from .summary import ReplaySummary, progress


def make_replayer(args) -> Replayer:
    cfg = load_config(args.preset, args.config, args.overrides)
    robots = getattr(args, "robot", None)
    robots = set(robots) if isinstance(robots, list) else None  # `step --robot N` replays all
    return Replayer(args.log, cfg, robots=robots, team=getattr(args, "team", "logged"))


def run_replay(args) -> int:
    rp = make_replayer(args)
    summary = ReplaySummary()
    annotated = AnnotatedWriter(args.mcap, source=args.log) if args.mcap else None
    results = []
    diffs = []

    def first_pass():
        for res in progress(rp.run(tap=annotated.group if annotated else None), args.log, "replay"):
            summary.add(res)
            if annotated:
                annotated.results([res])
            yield res

    try:
        rep = check(_collect(first_pass(), results, diffs, args.diff))
    finally:
        if annotated:
            annotated.close()
    for line in rp.warnings.lines(args.log):
        warn(line)
    if summary.ticks == 0:
        warn(f"{args.log}: no robot ticks (/robot/N/vision/ball messages) to replay")

    out: dict = {"summary": summary.to_dict()}
    if args.check or args.diff:
        out["check"] = {"ok": rep.ok, "mismatches": rep.mismatches, "compared": rep.compared,
                        "first": rep.first.line() if rep.first else None}
    if args.diff:
        out["diff"] = {"differing_frames": len(diffs), "decisions": rep.compared["behaviour"]}
    sink_lines = _sinks(args, rp, results)
    if args.json:
        out["outputs"] = sink_lines
        if args.diff:
            out["diff"]["frames"] = [d.__dict__ for d in diffs]
        print(json.dumps(out, sort_keys=True, default=str))
    else:
        if args.diff:
            for d in diffs:
                print(d.line())
            print(f"diff: {len(diffs)} of {rep.compared['behaviour']} decisions differ from the logged ones")
        if args.check:
            print(rep.summary())
        print(summary.line())
        for line in sink_lines:
            print(line)
    if args.check and (not rep.ok or sum(rep.compared.values()) == 0):
        if sum(rep.compared.values()) == 0:
            print(f"check: {args.log} has no logged outputs to compare", file=sys.stderr)
        return 1
    return 0


def _collect(results, keep: list, diffs: list, want_diff: bool):
    """Pass results through, keeping them for the render sinks and the decision diffs."""
    for res in results:
        keep.append(res)
        if want_diff:
            diffs.extend(decision_diffs([res]))
        yield res


def _sinks(args, rp: Replayer, results: list) -> list[str]:
    lines = []
    if args.mcap:
        lines.append(f"wrote {args.mcap} (annotated log)")
    if args.rrd or args.spawn or args.serve:
        from . import render
        if args.rrd:
            s = render.write_rrd(results, args.rrd, recording_name=args.log)
            lines.append(f"wrote {args.rrd} ({s})")
        if args.spawn or args.serve:
            try:
                url = render.stream(results, spawn=args.spawn, serve=args.serve, port=args.port,
                                    recording_name=args.log)
            except RuntimeError as e:  # a port in use, or rerun --serve-web failed to start
                raise UserError(str(e)) from None
            if args.serve:
                lines.append(f"serving the Rerun web viewer at {url} (Ctrl-C to stop)")
                _print_now(lines)
                lines = []
                _wait_forever()
    if args.video:
        from .video import write_mp4
        robot: Optional[int] = args.robot[0] if args.robot else None
        s = write_mp4(results, args.video, robot=robot)
        lines.append(f"wrote {args.video} ({s.frames} frames, {s.width}x{s.height}, H.264)")
    return lines


def _print_now(lines: list[str]) -> None:
    for line in lines:
        print(line, flush=True)


def _wait_forever() -> None:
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
        raise UserError("stopped serving") from None
