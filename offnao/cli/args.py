"""Argument types and option groups shared by the sub-commands."""

from __future__ import annotations

import argparse
import math
import os
from typing import TYPE_CHECKING, Optional

from offnao.errors import warn
from offnao.pipeline import load_config, open_replay
from replay.core.field import FIELDS
from replay.io.formats import bag_kind
from replay.io.reader import read_metadata
from replay.loop.replayer import Replayer

if TYPE_CHECKING:                       # the importer (0.1 s to import) only when a bag is given
    from replay.io.bag.importer import ImportReport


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


def bounded(text: str, above: float, at_most: float) -> float:
    """A finite number in (above, at_most]."""
    v = finite(text)
    if not above < v <= at_most:
        raise argparse.ArgumentTypeError(f"must be > {above:g} and <= {at_most:g}: {text!r}")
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


def check_output_file(opt: str, out: str) -> None:
    """An output option names a file in an existing directory (checked before any work)."""
    from offnao.errors import UserError
    if not out:
        raise UserError(f"{opt} needs a file name")
    if os.path.isdir(out) or out.endswith(("/", os.sep)):
        raise UserError(f"{out}: {opt} names a directory, not a file")
    parent = os.path.dirname(out) or "."
    if not os.path.isdir(parent):
        raise UserError(f"{out}: {opt}: no such directory {parent!r}")


def robot_number(text: str) -> int:
    """A robot (player) number: 0 is allowed, topics /robot/0/... exist."""
    return whole(text, 0)


def seed(text: str) -> int:
    """A simulation seed: numpy's generators take a non-negative whole number."""
    return whole(text, 0)


def port(text: str) -> int:
    return whole(text, 1, 65535)


def config_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--preset", choices=("physical", "seed", "imm"), default=None,
                   help="parameter preset (default imm: the IMM ball model and the physical goalie; or the "
                        "TOML file's)")
    p.add_argument("--config", metavar="FILE.toml", help="[filters] and [behaviour] tables of overrides")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override one parameter, e.g. filters.mode_threshold=0.01 (repeatable)")


def bag_args(p: argparse.ArgumentParser) -> None:
    """For a ROS 2 bag given where a log is expected (it is imported on the fly)."""
    p.add_argument("--profile", metavar="NAME|FILE.toml",
                   help="bag import profile (default: the one whose topics fit; see docs/bags.md)")
    p.add_argument("--player", type=lambda t: whole(t, 0), action="append", metavar="N",
                   help="the bag's player number (default: its /robot_info); repeat per bag for import")


_IMPORTED: list = []   # temporary directories of bags imported on the fly (removed at exit)


def log_to_replay(args) -> tuple[str, Optional[ImportReport]]:
    """The offnao log to replay for ``args.log``: the log itself, or a bag imported into a
    temporary log (removed when the process ends, and by the caller's cleanup)."""
    if bag_kind(args.log) is None:
        return args.log, None
    import tempfile
    tmp = tempfile.TemporaryDirectory(prefix="offnao-bag-")
    _IMPORTED.append(tmp)
    out = os.path.join(tmp.name, "imported.mcap")
    from replay.io.bag.importer import import_bags
    rep = import_bags([args.log], out, profile=getattr(args, "profile", None), players=getattr(args, "player", None))
    for line in rep.warnings:
        warn(line)
    return out, rep


def cleanup_imported() -> None:
    while _IMPORTED:
        _IMPORTED.pop().cleanup()


def replayer_from_args(args) -> Replayer:
    """The replayer an invocation asks for: its log (or bag), config (--preset, --config,
    --set), robots (--robot, for replay) and --team."""
    path, rep = log_to_replay(args)
    args.imported = rep
    cfg = load_config(args.preset, args.config, args.overrides, log_field=log_field(path))
    robots = getattr(args, "robot", None)
    robots = set(robots) if isinstance(robots, list) else None  # `step --robot N` replays all
    # the other robots' ground truth is only drawn: a replay that draws nothing skips it
    draws = any(getattr(args, k, None) for k in ("rrd", "video", "spawn", "serve"))
    return open_replay(path, cfg, robots=robots, team=getattr(args, "team", "logged"),
                       truth="all" if draws else "own")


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
