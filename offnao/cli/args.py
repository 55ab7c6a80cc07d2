"""Argument types and option groups shared by the sub-commands."""

from __future__ import annotations

import argparse
import math
from typing import Optional

from offnao.errors import warn
from offnao.pipeline import load_config, open_replay
from replay.core.field import FIELDS
from replay.io.reader import read_metadata
from replay.loop.replayer import Replayer


def finite(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"must be finite: {text!r}")
    return v


def positive_finite(text: str) -> float:
    v = finite(text)
    if v <= 0:
        raise argparse.ArgumentTypeError(f"must be positive: {text!r}")
    return v


def whole(text: str, lo: int, hi: int | None = None) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
    if v < lo or (hi is not None and v > hi):
        raise argparse.ArgumentTypeError(
            f"must be at least {lo}: {text!r}" if hi is None else f"must be {lo} to {hi}: {text!r}")
    return v


def positive_int(text: str) -> int:
    return whole(text, 1)


def port(text: str) -> int:
    return whole(text, 1, 65535)


def config_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--preset", choices=("physical", "seed"), default=None,
                   help="parameter preset (default physical, or the TOML file's)")
    p.add_argument("--config", metavar="FILE.toml", help="[filters] and [behaviour] tables of overrides")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override one parameter, e.g. filters.mode_threshold=0.01 (repeatable)")


def replayer_from_args(args) -> Replayer:
    """The replayer an invocation asks for: its log, config (--preset, --config, --set),
    robots (--robot, for replay) and --team."""
    cfg = load_config(args.preset, args.config, args.overrides, log_field=log_field(args.log))
    robots = getattr(args, "robot", None)
    robots = set(robots) if isinstance(robots, list) else None  # `step --robot N` replays all
    return open_replay(args.log, cfg, robots=robots, team=getattr(args, "team", "logged"))


def log_field(path: str) -> Optional[str]:
    """The field preset a log names in its ``offnao`` metadata (None: the default, spl2011).
    An unknown name is reported once and ignored."""
    name = read_metadata(path).get("offnao", {}).get("field")
    if name is None:
        return None
    if name not in FIELDS:
        warn(f"{path}: unknown field {name!r} in the metadata (known: {', '.join(FIELDS)}); using spl2011")
        return None
    return name
