"""``offnao info LOG [--json]``."""

from __future__ import annotations

import json

from .info import format_info, log_info


def run_info(args) -> int:
    d = log_info(args.log)
    if args.json:
        print(json.dumps(d, sort_keys=True))
    else:
        print(format_info(d))
    return 0
