"""``offnao eval`` dispatch: run an experiment, print its table or one JSON object."""

from __future__ import annotations

import json
import sys
import time
from typing import Any

from offnao.eval.experiments import ALL, public, run_experiment, table
from offnao.eval.runner import EvalOptions


def options(args) -> EvalOptions:
    from offnao.errors import UserError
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
    return EvalOptions(seed=args.seed, workers=args.workers, dask=args.dask, preset=args.preset or "physical",
                       pipeline=pipeline, overrides=args.overrides, progress=True, chain=args.chain,
                       keep_logs=args.keep_logs, shots=args.shots, trials=args.trials, seconds=args.seconds,
                       runs=args.runs, logs=args.logs)


def _print_json(d: Any) -> None:
    print(json.dumps(public(d), sort_keys=False, default=float))


def run(args) -> int:
    from offnao.errors import UserError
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
