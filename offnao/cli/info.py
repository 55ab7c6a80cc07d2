"""``offnao info LOG [--json]``: what a log holds."""

from __future__ import annotations

import json

from offnao.errors import printable, warn


def add_parser(sub) -> None:
    p = sub.add_parser("info", help="what a log (any MCAP file) holds")
    p.add_argument("log")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(run=run)


def run(args) -> int:
    from offnao.inspect.info import format_info, log_info
    d = log_info(args.log)
    if args.json:
        print(json.dumps(d, sort_keys=True))  # JSON escapes every control character itself
        # stdout stays one JSON object; a person still sees each warning once, on stderr
        for line in d["warnings"]:
            warn(line)
    else:
        print("\n".join(printable(line) for line in format_info(d).splitlines()))
    return 0
