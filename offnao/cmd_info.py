"""``offnao info LOG [--json]``."""

from __future__ import annotations

import json

from .info import format_info, log_info


def run_info(args) -> int:
    d = log_info(args.log)
    if args.json:
        print(json.dumps(d, sort_keys=True))
        # stdout stays one JSON object; a person still sees each warning once, on stderr
        from .cli import warn
        for line in d["warnings"]:
            warn(line)
    else:
        print(format_info(d))  # the report's "warning:" lines carry them
    return 0
