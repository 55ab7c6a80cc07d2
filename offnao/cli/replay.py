"""``offnao replay LOG``: re-run, check, diff, render and export."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path
from typing import Optional

from offnao.cli.args import bag_args, config_args, port, positive_int, replayer_from_args, robot_number
from offnao.cli.season import check_dict, diff_line, replay_split, run_season, run_starts
from offnao.errors import UserError, printable, warn
from offnao.inspect.replay_pass import replay_pass
from replay.loop.compare import DIFF_AGAINST


def _same_file(a: str, b: str) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        return Path(a).resolve() == Path(b).resolve()


def _check_outputs(args) -> None:
    """Every output option names a distinct file in an existing directory, not the log, and
    a native viewer can be spawned: checked before anything is read or written."""
    if args.spawn and not args.serve:
        from offnao.sinks.rerun.live import spawn_problem
        if spawn_problem():
            raise UserError(spawn_problem())
    given = [(opt, getattr(args, opt)) for opt in ("mcap", "rrd", "video") if getattr(args, opt) is not None]
    for i, (opt, out) in enumerate(given):
        if not out:
            raise UserError(f"--{opt} needs a file name")
        if Path(out).is_dir() or out.endswith(("/", os.sep)):
            raise UserError(f"{out}: --{opt} names a directory, not a file")
        parent = Path(out).parent
        if not parent.is_dir():
            raise UserError(f"{out}: --{opt}: no such directory {str(parent)!r}")
        if _same_file(out, args.log):
            raise UserError(f"{out}: --{opt} would overwrite the log being replayed")
        for other, o in given[:i]:
            if _same_file(out, o):
                raise UserError(f"{out}: --{opt} and --{other} name the same file")


def add_parser(sub) -> None:
    p = sub.add_parser("replay", help="re-run filters and behaviour over a log; check, diff, render, export")
    p.add_argument("logs", nargs="+", metavar="LOG",
                   help="an offnao log, or a ROS 2 bag (imported on the fly); several: a season, replayed "
                        "one task per log (summary, --check, --diff, --json only)")
    config_args(p)
    bag_args(p)
    p.add_argument("--check", action="store_true", help="exit 1 unless every recomputed output equals the logged one")
    p.add_argument("--diff", action="store_true", help="list frames whose decision differs from the logged one")
    p.add_argument("--against", choices=DIFF_AGAINST, default="logged",
                   help="--diff against offnao's logged decisions (default) or the robot's own motion "
                        "commands ('their': a bag's /motion_status, docs/bags.md)")
    p.add_argument("--team", choices=("logged", "recomputed"), default="logged",
                   help="team ball from the logged packets (default) or from teammates' recomputed estimates")
    p.add_argument("--robot", type=robot_number, action="append", metavar="N",
                   help="only these robots (repeatable); the first is the one --video follows")
    p.add_argument("--rrd", metavar="OUT.rrd", help="write a Rerun recording")
    p.add_argument("--spawn", action="store_true", help="open the native Rerun viewer")
    p.add_argument("--serve", action="store_true", help="serve the Rerun web viewer on 127.0.0.1")
    p.add_argument("--port", type=port, default=9090, help="web viewer port for --serve (1-65535)")
    p.add_argument("--mcap", metavar="OUT.mcap", help="write an annotated log (inputs + recomputed outputs)")
    p.add_argument("--video", metavar="OUT.mp4",
                   help="write a top-down H.264 video, one frame per tick of the first --robot "
                        "(default: the goalie)")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.add_argument("--jobs", type=positive_int, default=1, metavar="N",
                   help="replay on N processes: the logs, or one log's robots (with --team logged, no exports)")
    p.add_argument("--dask", metavar="ADDRESS|local",
                   help="replay the logs on a Dask cluster (a scheduler address, or 'local' for a LocalCluster "
                        "of --jobs workers, at least 2), one task per log")
    p.set_defaults(run=run)


_EXPORTS = ("mcap", "rrd", "video", "spawn", "serve")


def _check_parallel(args) -> None:
    """Several logs, --jobs or --dask: only what merges (summary, --check, --diff)."""
    several = len(args.logs) > 1
    if not (several or args.jobs > 1 or args.dask):
        return
    why = "several logs" if several else ("--dask" if args.dask else "--jobs")
    used = [f"--{o}" for o in _EXPORTS if getattr(args, o)]
    if used:
        raise UserError(f"{why}: {', '.join(used)} needs one log replayed in one process")
    if args.team != "logged" and not several:
        raise UserError(f"{why}: --team recomputed needs every robot in one process")
    if args.against != "logged" and several:
        raise UserError("several logs: --diff --against their is for one log")


def run(args) -> int:
    args.log = args.logs[0]
    _check_parallel(args)
    if len(args.logs) > 1 or args.dask:
        return run_season(args)
    _check_outputs(args)
    rp = replayer_from_args(args)
    annotated = None
    try:                                # a signal once the export is open still removes it
        if args.mcap:                   # imported only to write: mcap's writer is ~0.05 s of start-up
            from replay.io.annotate import AnnotatedWriter
            annotated = AnnotatedWriter(args.mcap, replayed_from=args.log, replayed=rp.robots, source_log=rp.path)
        status, out, lines = _replay(args, rp, annotated)
    except BaseException:
        if annotated:
            annotated.abort()      # a failed replay leaves no export behind, nor replaces one
        raise
    if args.json:
        print(json.dumps(out, sort_keys=True, default=str), flush=True)
    else:
        print("\n".join(printable(line) for line in lines), flush=True)
    if args.serve:
        _wait_until_stopped()
    return status


def _replay(args, rp, annotated) -> tuple[int, dict, list[str]]:
    keep = bool(args.rrd or args.spawn or args.serve or args.video)
    if args.jobs > 1:
        done, warnings, seen = replay_split(args, rp)
    else:
        done = replay_pass(rp, label="replay", annotated=annotated, keep=keep, diff=args.diff, against=args.against)
        warnings, seen = rp.warnings.lines(args.log), rp.seen_robots
    rep, summary, results, diffs = done.check, done.summary, done.results, done.diffs
    for line in warnings:
        warn(line)
    if args.robot:
        missing = sorted(set(args.robot) - summary.robots)
        if missing:
            have = ", ".join(map(str, sorted(seen))) or "none"
            raise UserError(f"{args.log}: no ticks for robot {', '.join(map(str, missing))} "
                            f"(robots with ticks: {have})")
    if summary.ticks == 0:
        warn(f"{args.log}: no robot ticks (/robot/N/vision/ball messages) to replay")
    status = 1 if args.check and not rep.passed else 0

    out: dict = {"summary": summary.to_dict()}
    if args.check or args.diff:
        out["check"] = check_dict(rep)
    if args.diff:
        out["diff"] = {"differing_frames": len(diffs), "decisions": rep.compared["behaviour"],
                       "frames": [d.__dict__ for d in diffs]}
    lines: list[str] = []
    if args.imported is not None:
        lines += [f"imported {args.log} with profile {args.imported.profile} (field {args.imported.field})"]
        lines += args.imported.lines()
    if args.diff:
        lines += [d.line() for d in diffs]
        starts = run_starts(diffs)
        total = rep.compared["behaviour"] if args.against == "logged" else done.their_compared
        whose = "the logged ones" if args.against == "logged" else "the robot's own motion commands"
        lines.append(diff_line(len(diffs), total, starts, whose))
        out["diff"]["runs"] = [{"robot": r, "frame": f} for r, f in starts]
    if args.check:
        lines.append(rep.summary())
    lines.append(summary.line())
    render = _render_opts(args, rp)
    lines += _file_sinks(args, results, rp.config, render)
    if annotated:
        annotated.close()
        lines.append(f"wrote {args.mcap} (annotated log)")
    if args.json:
        out["outputs"] = [line for line in lines if line.startswith("wrote ")]
    if args.spawn or args.serve:
        url = _live(args, results, rp.config, render)
        lines.append(f"serving the Rerun web viewer at {url} (Ctrl-C to stop)" if args.serve
                     else f"streaming to the native viewer at {url}")
        out["viewer"] = str(url)
    return status, out, lines


def _render_opts(args, rp) -> dict:
    """For the Rerun sinks: the logged outputs beside the recomputed ones when the config was
    changed (what-if), and the log's scenario and the --robot followed (the field view's start)."""
    from replay.io.reader import read_metadata
    return {"whatif": bool(args.overrides or args.config or args.preset),
            "scenario": read_metadata(rp.path).get("offnao", {}).get("scenario"),
            "follow": args.robot[0] if args.robot else None}


def _file_sinks(args, results: list, config=None, render: Optional[dict] = None) -> list[str]:
    lines = []
    if args.rrd:
        from offnao.sinks.rerun.rrd import write_rrd
        s = write_rrd(results, args.rrd, recording_name=args.log, config=config, field=config.behaviour.geometry,
                      **(render or {}))
        lines.append(f"wrote {args.rrd} ({s})")
    if args.video:
        from offnao.sinks.video import NothingToDraw, write_mp4
        robot: Optional[int] = args.robot[0] if args.robot else None
        try:
            s = write_mp4(results, args.video, robot=robot, field=config.behaviour.geometry)
        except NothingToDraw as e:
            warn(f"{args.video} not written: {e}")
        else:
            lines.append(f"wrote {args.video} ({s.frames} frames, {s.width}x{s.height}, H.264, robot {s.robot})")
    return lines


def _live(args, results: list, config=None, render: Optional[dict] = None):
    from offnao.sinks.rerun.live import stream
    try:
        return stream(results, spawn=args.spawn, serve=args.serve, port=args.port,
                      field=config.behaviour.geometry, recording_name=args.log, config=config, **(render or {}))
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
