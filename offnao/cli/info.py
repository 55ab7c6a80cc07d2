"""``offnao info LOG [--json]``: what a log holds."""

from __future__ import annotations

import json

from offnao.errors import printable, warn


def add_parser(sub) -> None:
    p = sub.add_parser("info", help="what a log (any MCAP file) or a ROS 2 bag holds")
    p.add_argument("log", help="an MCAP file, or a ROS 2 bag (directory, .db3, rosbag2 .mcap)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(run=run)


def run(args) -> int:
    from replay.io.formats import bag_kind
    if bag_kind(args.log) is not None:
        from offnao.inspect.bag_info import bag_info, format_bag_info
        d, text = bag_info(args.log), None
        text = format_bag_info(d)
    else:
        from offnao.inspect.info import format_info, log_info
        d = log_info(args.log)
        text = format_info(d)
    if args.json:
        print(json.dumps(d, sort_keys=True))  # JSON escapes every control character itself
        # stdout stays one JSON object; a person still sees each warning once, on stderr
        for line in d["warnings"]:
            warn(line)
    else:
        print("\n".join(printable(line) for line in text.split("\n")))
    return 0
