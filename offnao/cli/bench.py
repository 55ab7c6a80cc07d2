"""``offnao bench [--json] [--quick] [--out FILE]``: the performance figures, each beside its
target, written to ``bench/results.json`` (docs/performance.md)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from offnao.errors import UserError

DEFAULT_OUT = "bench/results.json"


def add_parser(sub) -> None:
    p = sub.add_parser("bench", help="measure replay, rendering, simulation and memory against their targets")
    p.add_argument("--quick", action="store_true", help="a tiny smoke run (seconds): every figure, on tiny logs")
    p.add_argument("--json", action="store_true", help="print the results as one JSON object")
    p.add_argument("--out", default=DEFAULT_OUT, metavar="FILE.json",
                   help=f"where to write the results (default {DEFAULT_OUT})")
    p.set_defaults(run=run)


def run(args) -> int:
    from offnao.bench.suite import lines, run_bench
    from replay.io.atomic import AtomicPath

    out = Path(args.out)
    if out.exists() and out.is_dir():
        raise UserError(f"{out}: is a directory (--out names the results file)")
    tty = sys.stderr.isatty()
    res = run_bench(args.quick, say=(lambda s: print(f"bench: {s} ...", file=sys.stderr, flush=True)) if tty
                    else (lambda _s: None))
    out.parent.mkdir(parents=True, exist_ok=True)
    with AtomicPath(out) as a:
        a.tmp.write_text(json.dumps(res, indent=2, sort_keys=True) + "\n")
    if args.json:
        print(json.dumps(res, sort_keys=True))
    else:
        print("\n".join(lines(res) + [f"wrote {out}"]))
    return 0
