"""The ``offnao`` command line. Each sub-command lives in its own module; this file parses.

Exit status: 0 success (warnings go to stderr, one line each), 1 a ``--check`` mismatch,
2 a user's mistake or unreadable input (one line naming the file and the problem).
"""

from __future__ import annotations

import argparse
import sys
from typing import Optional, Sequence

from replay.errors import ConfigError, LogError


class UserError(Exception):
    """A mistake on the command line: printed as one line, exit status 2."""


def warn(text: str) -> None:
    print(f"offnao: warning: {text}", file=sys.stderr)


def _finite(text: str) -> float:
    import math
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"must be finite: {text!r}")
    return v


def _positive_finite(text: str) -> float:
    v = _finite(text)
    if v <= 0:
        raise argparse.ArgumentTypeError(f"must be positive: {text!r}")
    return v


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1: {text!r}")
    return v


STEP_HELP = """commands, one per line on stdin:
  n / p      next / previous tick         N / P   next / previous decision change
  g F        go to frame F                b EXPR  break when EXPR holds, e.g.
  c          continue to the break                state == "defend", mode != prev.mode,
  d          delete the break                     ball.distance_mm < 1000
  s          show everything about the tick
  h          help                         q       quit
For a robot without goalie decisions, N / P move between ball-mode changes."""


def _config_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--preset", choices=("physical", "seed"), default=None,
                   help="parameter preset (default physical, or the TOML file's)")
    p.add_argument("--config", metavar="FILE.toml", help="[filters] and [behaviour] tables of overrides")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override one parameter, e.g. filters.mode_threshold=0.01 (repeatable)")


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="offnao", description=(
        "Replay robot-soccer logs: re-run the ball model and the goalie frame by frame, "
        "explain every decision, render and export."))
    sub = ap.add_subparsers(dest="command", required=True)

    p = sub.add_parser("info", help="what a log (any MCAP file) holds")
    p.add_argument("log")
    p.add_argument("--json", action="store_true", help="print one JSON object")

    p = sub.add_parser("sim", help="record a log from the 2D field simulation")
    p.add_argument("scenario", choices=("penalty", "patrol", "squat", "teamball", "match"))
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", required=True, metavar="LOG.mcap")
    p.add_argument("--shots", type=_positive_int, help="penalty: number of shots (default 10)")
    p.add_argument("--trials", type=_positive_int, help="patrol: number of trials (default 12)")
    p.add_argument("--minutes", type=_positive_finite, help="match: length in minutes (default 1)")
    p.add_argument("--variant", choices=("both", "naive", "foot_forward"), help="squat: transition")
    p.add_argument("--field", choices=("spl2011", "spl2020"), default="spl2011")
    p.add_argument("--preset", choices=("physical", "seed"), default="physical")

    p = sub.add_parser("replay", help="re-run filters and behaviour over a log; check, diff, render, export")
    p.add_argument("log")
    _config_args(p)
    p.add_argument("--check", action="store_true", help="exit 1 unless every recomputed output equals the logged one")
    p.add_argument("--diff", action="store_true", help="list frames whose decision differs from the logged one")
    p.add_argument("--team", choices=("logged", "recomputed"), default="logged",
                   help="team ball from the logged packets (default) or from teammates' recomputed estimates")
    p.add_argument("--robot", type=_positive_int, action="append", metavar="N",
                   help="only these robots (repeatable); the first is the one --video follows")
    p.add_argument("--rrd", metavar="OUT.rrd", help="write a Rerun recording")
    p.add_argument("--spawn", action="store_true", help="open the native Rerun viewer")
    p.add_argument("--serve", action="store_true", help="serve the Rerun web viewer on 127.0.0.1")
    p.add_argument("--port", type=int, default=9090, help="web viewer port for --serve")
    p.add_argument("--mcap", metavar="OUT.mcap", help="write an annotated log (inputs + recomputed outputs)")
    p.add_argument("--video", metavar="OUT.mp4",
                   help="write a top-down H.264 video, one frame per tick of the first --robot "
                        "(default: the goalie)")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")

    p = sub.add_parser("step", help="step through one robot's ticks interactively (commands on stdin)",
                       epilog=STEP_HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("log")
    p.add_argument("--robot", type=_positive_int, required=True, metavar="N", help="the robot to follow")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--frame", type=int, help="start at this frame")
    g.add_argument("--time", type=_finite, help="start at this log time (seconds from the first tick)")
    _config_args(p)

    from .eval_cli import add_eval_parser
    add_eval_parser(sub, _config_args)

    p = sub.add_parser("demo", help="simulate, replay, render and export the built-in demo into out/")
    p.add_argument("--out", default="out")
    p.add_argument("--seed", type=int, default=1)
    return ap


def main(argv: Optional[Sequence[str]] = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if args.command == "info":
            from .cmd_info import run_info
            return run_info(args)
        if args.command == "sim":
            from .cmd_sim import run_sim
            return run_sim(args)
        if args.command == "replay":
            from .cmd_replay import run_replay
            return run_replay(args)
        if args.command == "step":
            from .stepper import run_step
            return run_step(args)
        if args.command == "eval":
            from .eval_cli import run_eval
            return run_eval(args)
        if args.command == "demo":
            from .demo import run_demo
            return run_demo(args)
    except (LogError, ConfigError, UserError) as e:
        print(f"offnao: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("offnao: interrupted", file=sys.stderr)
        return 130
    except (FileNotFoundError, IsADirectoryError, NotADirectoryError, PermissionError, FileExistsError) as e:
        where = e.filename or "output"
        print(f"offnao: error: {where}: {e.strerror or e}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        return 0
    return 2


if __name__ == "__main__":
    sys.exit(main())
