"""``offnao sim SCENARIO --seed N --out LOG.mcap``: record a log from the 2D simulation."""

from __future__ import annotations

import sys

from .cli import UserError


def run_sim(args) -> int:
    from sim2d.run import run_scenario
    params = {k: getattr(args, k) for k in ("shots", "trials", "minutes", "variant")
              if getattr(args, k) is not None}
    try:
        result = run_scenario(args.scenario, seed=args.seed, out=args.out, progress=sys.stderr.isatty(),
                              preset=args.preset, field=args.field, **params)
    except ValueError as e:  # a parameter the scenario does not take
        raise UserError(str(e)) from None
    print(result.summary_line())
    print(f"wrote {args.out}")
    if getattr(result, "interrupted", False):
        print(f"offnao: interrupted; {args.out} holds everything simulated before it", file=sys.stderr)
        return 130
    return 0
