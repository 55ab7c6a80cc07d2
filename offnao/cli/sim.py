"""``offnao sim SCENARIO --seed N --out LOG.mcap``: record a log from the 2D simulation.

``--format runswift-2025`` writes what rUNSWift's robots would have recorded instead: ``--out``
is a directory that receives one ROS 2 bag per robot of ours (``robotN``, ``--storage``
sqlite3 or mcap; replay/io/bag/export.py). The offnao log it is made from goes to a temporary
directory that is removed. The field defaults to the profile's (the importer plays a bag on it).
"""

from __future__ import annotations

import sys
import tempfile
from dataclasses import replace
from pathlib import Path

from offnao.cli.args import check_output_file, positive_finite, positive_int, seed
from offnao.errors import UserError, warn
from offnao.pipeline.config import DEFAULT_PRESET

FORMATS = ("offnao", "runswift-2025")


def add_parser(sub) -> None:
    p = sub.add_parser("sim", help="record a log (or a team's ROS 2 bags) from the 2D field simulation")
    p.add_argument("scenario", choices=("penalty", "patrol", "squat", "teamball", "match"))
    p.add_argument("--seed", type=seed, default=0, help="a whole number >= 0 (same seed, same log)")
    p.add_argument("--out", required=True, metavar="LOG.mcap|DIR",
                   help="the log; with --format runswift-2025 a directory for one bag per robot")
    p.add_argument("--shots", type=positive_int, help="penalty: number of shots (default 10)")
    p.add_argument("--trials", type=positive_int, help="patrol: number of trials (default 12)")
    p.add_argument("--minutes", type=positive_finite, help="match: length in minutes (default 1)")
    p.add_argument("--players", type=int, choices=range(2, 6), metavar="{2..5}",
                   help="match: our robots, the goalie included (default 3)")
    p.add_argument("--variant", choices=("both", "naive", "foot_forward"), help="squat: transition")
    p.add_argument("--field", choices=("spl2011", "spl2020"),
                   help="the field (default spl2011; with --format runswift-2025 the profile's, spl2020)")
    p.add_argument("--preset", choices=("physical", "seed", "imm"), default=DEFAULT_PRESET,
                   help=f"the pipeline our robots run (default {DEFAULT_PRESET})")
    p.add_argument("--format", choices=FORMATS, default="offnao",
                   help="offnao: one offnao log; runswift-2025: one rosbag2 bag per robot, as rUNSWift records")
    p.add_argument("--storage", choices=("sqlite3", "mcap"),
                   help="with --format runswift-2025: the bags' storage (default sqlite3)")
    p.set_defaults(run=run)


def run(args) -> int:
    from offnao.pipeline.simulate import simulate
    from replay.io.background import background_possible
    params = {k: getattr(args, k) for k in ("shots", "trials", "minutes", "players", "variant")
              if getattr(args, k) is not None}
    bags = args.format != "offnao"
    if args.storage is not None and not bags:
        raise UserError("--storage is for --format runswift-2025 (an offnao log is MCAP)")
    field = args.field
    if bags:
        from replay.io.bag.profile import load_profile
        profile_field = load_profile(args.format).field
        if field is None:
            field = profile_field
        elif field != profile_field:
            warn(f"--field {field}: {args.format} bags are imported on {profile_field} (the profile's field), "
                 f"so a replay of them plays on another field than this simulation")
        if Path(args.out).exists() and not Path(args.out).is_dir():
            raise UserError(f"--out {args.out}: exists and is not a directory (--format {args.format} writes "
                            f"one bag per robot into a directory)")
    else:
        check_output_file("--out", args.out)
    field = field or "spl2011"
    tmp = tempfile.TemporaryDirectory(prefix="offnao-sim-") if bags else None
    log = str(Path(tmp.name) / "sim.mcap") if tmp else args.out
    try:
        try:
            # with a second core the log is written beside the simulation (replay.io.background)
            result = simulate(args.scenario, seed=args.seed, out=log, progress=sys.stderr.isatty(),
                              preset=args.preset, field=field, background_writer=background_possible(), **params)
        except ValueError as e:  # a parameter the scenario does not take
            raise UserError(str(e)) from None
        if not bags:
            print(result.summary_line())
            print(f"wrote {args.out}")
        else:
            from replay.io.bag.export import BagExport
            outs = BagExport(log, args.out, storage=args.storage or "sqlite3", profile=args.format).run()
            print(replace(result, log=args.out).summary_line())
            for o in outs:
                print(f"wrote {o.path} ({args.format}, {args.storage or 'sqlite3'}): {o.line()}")
            if not outs:
                print(f"wrote no bag: the simulation has no robot of ours ({args.out})")
    finally:
        if tmp is not None:
            tmp.cleanup()
    if result.interrupted:
        print(f"offnao: interrupted; {args.out} holds everything simulated before it", file=sys.stderr)
        return 128 + (result.signum or 2)
    return 0
