"""``offnao sim SCENARIO --seed N --out LOG.mcap``: record a log from the 2D simulation."""

from __future__ import annotations

import sys

from offnao.cli.args import positive_finite, positive_int
from offnao.errors import UserError


def add_parser(sub) -> None:
    p = sub.add_parser("sim", help="record a log from the 2D field simulation")
    p.add_argument("scenario", choices=("penalty", "patrol", "squat", "teamball", "match"))
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", required=True, metavar="LOG.mcap")
    p.add_argument("--shots", type=positive_int, help="penalty: number of shots (default 10)")
    p.add_argument("--trials", type=positive_int, help="patrol: number of trials (default 12)")
    p.add_argument("--minutes", type=positive_finite, help="match: length in minutes (default 1)")
    p.add_argument("--variant", choices=("both", "naive", "foot_forward"), help="squat: transition")
    p.add_argument("--field", choices=("spl2011", "spl2020"), default="spl2011")
    p.add_argument("--preset", choices=("physical", "seed"), default="physical")
    p.set_defaults(run=run)


def run(args) -> int:
    from offnao.pipeline.simulate import simulate
    params = {k: getattr(args, k) for k in ("shots", "trials", "minutes", "variant")
              if getattr(args, k) is not None}
    try:
        result = simulate(args.scenario, seed=args.seed, out=args.out, progress=sys.stderr.isatty(),
                          preset=args.preset, field=args.field, **params)
    except ValueError as e:  # a parameter the scenario does not take
        raise UserError(str(e)) from None
    print(result.summary_line())
    print(f"wrote {args.out}")
    if result.interrupted:
        print(f"offnao: interrupted; {args.out} holds everything simulated before it", file=sys.stderr)
        return 130
    return 0
