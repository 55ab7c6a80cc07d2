"""``offnao import BAG... --out LOG.mcap``: ROS 2 bags (one per robot) into one offnao log."""

from __future__ import annotations

from offnao.cli.args import bag_args
from offnao.errors import UserError, warn


def add_parser(sub) -> None:
    p = sub.add_parser("import", help="convert ROS 2 bags (one per robot) into one offnao log",
                       description="Convert rosbag2 bags (directories, .db3 or .mcap; one per robot) "
                                   "into one offnao log with every robot on one timeline (docs/bags.md).")
    p.add_argument("bags", nargs="+", metavar="BAG")
    p.add_argument("--out", required=True, metavar="LOG.mcap")
    bag_args(p)
    p.set_defaults(run=run)


def run(args) -> int:
    from pathlib import Path

    from replay.io.bag.importer import import_bags
    if not args.out:
        raise UserError("--out needs a file name")
    if not Path(args.out).parent.is_dir():
        raise UserError(f"{args.out}: --out: no such directory {str(Path(args.out).parent)!r}")
    if args.player and len(args.player) != len(args.bags):
        raise UserError(f"--player given {len(args.player)} times for {len(args.bags)} bags: once per bag, in order")
    if any(Path(b).resolve() == Path(args.out).resolve() for b in args.bags):
        raise UserError(f"{args.out}: --out would overwrite a bag being imported")
    rep = import_bags(args.bags, args.out, profile=args.profile, players=args.player)
    for line in rep.warnings:
        warn(line)
    from offnao.errors import printable
    print(f"imported {len(args.bags)} bag(s) with profile {rep.profile} (field {rep.field})")
    for line in rep.lines():
        print(printable(line))
    print(f"wrote {args.out} ({rep.records_out} records)")
    return 0
