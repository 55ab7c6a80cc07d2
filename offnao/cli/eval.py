"""``offnao eval``: re-stage the report's experiments (issue 7; see docs/eval.md)."""

from __future__ import annotations

import json
import sys
import time
from typing import Any

from offnao.cli.args import bounded, config_args, positive_finite, positive_int, seed
from offnao.errors import UserError
from offnao.eval.experiments import ALL, public, run_experiment, table
from offnao.eval.runner import EvalOptions
from offnao.pipeline.config import DEFAULT_PRESET

EXPERIMENTS = ("penalty", "patrol", "squat", "teamball", "modes", "filters", "match", "all", "sweep")


def add_parser(sub) -> None:
    p = sub.add_parser("eval", help="re-stage the report's experiments and measure",
                       description="Re-stage chapter 5 of the report in sim2d and measure (docs/eval.md).")
    p.add_argument("experiment", choices=EXPERIMENTS)
    p.add_argument("--seed", type=seed, default=0, help="base seed; trial k uses trial_seed(seed, k)")
    p.add_argument("--shots", type=positive_int, default=40, help="penalty: shots (default 40)")
    p.add_argument("--trials", type=positive_int, default=36, help="patrol: trials (default 36)")
    p.add_argument("--runs", type=positive_int, default=3, help="teamball: runs (default 3)")
    p.add_argument("--seconds", type=lambda t: bounded(t, 0.0, 3600.0), default=20.0,
                   help="teamball: seconds per run, > 0 and <= 3600 (default 20)")
    p.add_argument("--logs", type=positive_int, default=6,
                   help="modes/filters: penalty shots and patrol trials simulated (each, default 6)")
    p.add_argument("--matches", type=positive_int, default=3, help="match: simulated matches (default 3)")
    p.add_argument("--minutes", type=positive_finite, default=1.0, help="match: minutes each (default 1)")
    p.add_argument("--chain", action="store_true",
                   help="penalty/patrol: all shots in one sim2d run (state carried over; no parallelism)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--report", metavar="DIR", help="all: write DIR/report.md, report.html and PNG plots")
    p.add_argument("--experiment", dest="sweep_experiment", choices=("penalty", "patrol", "modes"),
                   default="penalty", help="sweep: the experiment run per setting")
    p.add_argument("--workers", type=positive_int, default=1, help="local processes (default 1)")
    p.add_argument("--dask", metavar="ADDRESS", help="run trials on this Dask distributed scheduler")
    p.add_argument("--keep-logs", metavar="DIR", help="keep every trial's log in DIR")
    config_args(p)
    p.set_defaults(run=run)


def run(args) -> int:
    return _run(args)


def options(args) -> EvalOptions:
    from offnao.pipeline.config import load_config
    if args.workers < 1:
        raise UserError("--workers must be at least 1")
    for name in ("shots", "trials", "runs", "logs"):
        if getattr(args, name) < 1:
            raise UserError(f"--{name} must be at least 1")
    if args.dask and args.workers > 1:
        raise UserError("use either --workers or --dask")
    pipeline = None
    if args.experiment != "sweep":
        pipeline = load_config(args.preset, args.config, args.overrides)
    return EvalOptions(seed=args.seed, workers=args.workers, dask=args.dask, preset=args.preset or DEFAULT_PRESET,
                       pipeline=pipeline, overrides=args.overrides, progress=True, chain=args.chain,
                       keep_logs=args.keep_logs, shots=args.shots, trials=args.trials, seconds=args.seconds,
                       runs=args.runs, logs=args.logs, matches=args.matches,
                       minutes=args.minutes)


def _print_json(d: Any) -> None:
    print(json.dumps(public(d), sort_keys=False, default=float))


def _run(args) -> int:
    opts = options(args)
    if args.report and args.experiment != "all":
        raise UserError("--report goes with 'eval all'")
    if args.experiment == "sweep":
        from offnao.eval.sweep import sweep, sweep_table
        d = sweep(opts, args)
        if args.json:
            _print_json(d)
        else:
            print(sweep_table(d))
        return 0
    if args.experiment == "all":
        t0 = time.perf_counter()
        results = {}
        for name in ALL:
            results[name] = run_experiment(name, opts)
            if not args.json:
                print(table(name, results[name]) + "\n", flush=True)
        d = {"experiment": "all", "seed": opts.seed, "results": results,
             "wall_seconds": round(time.perf_counter() - t0, 2)}
        if args.report:
            from offnao.eval.report import write_report
            paths = write_report(results, args.report, command=" ".join(["offnao"] + sys.argv[1:]))
            d["report"] = {k: str(v) for k, v in paths.items()}
            if not args.json:
                print(f"report: {paths['md']}, {paths['html']} ({len(paths) - 2} plots)")
        if args.json:
            _print_json(d)
        return 0
    d = run_experiment(args.experiment, opts)
    if args.json:
        _print_json(d)
    else:
        print(table(args.experiment, d))
    return 0

