"""``offnao eval`` dispatch: run an experiment, print its table or one JSON object.

Library use: ``run_experiment(name, EvalOptions(...)) -> dict`` (the ``--json`` object,
plus plot data under ``_plot``, which ``--json`` leaves out).
"""

from __future__ import annotations

import itertools
import json
import sys
import time
from typing import Any, Callable

from .eval_exec import EvalOptions

# name -> (module, run function, table function)
_EXPERIMENTS = {
    "penalty": ("eval_games", "penalty", "penalty_table"),
    "patrol": ("eval_games", "patrol", "patrol_table"),
    "squat": ("eval_motion", "squat", "squat_table"),
    "teamball": ("eval_motion", "teamball", "teamball_table"),
    "modes": ("eval_modes", "modes", "modes_table"),
    "filters": ("eval_filters", "filters", "filters_table"),
}
ALL = tuple(_EXPERIMENTS)


def _fn(name: str, which: int) -> Callable:
    import importlib
    mod = importlib.import_module(f"offnao.{_EXPERIMENTS[name][0]}")
    return getattr(mod, _EXPERIMENTS[name][which])


def run_experiment(name: str, opts: EvalOptions) -> dict[str, Any]:
    t0 = time.perf_counter()
    d = _fn(name, 1)(opts)
    d["wall_seconds"] = round(time.perf_counter() - t0, 2)
    return d


def table(name: str, d: dict) -> str:
    return _fn(name, 2)(d) + f"\n({d.get('wall_seconds', 0):.1f} s wall)"


def public(d: Any) -> Any:
    """The JSON view: drop ``_plot`` keys (plot data for the report), recursively."""
    if isinstance(d, dict):
        return {k: public(v) for k, v in d.items() if not k.startswith("_")}
    if isinstance(d, list):
        return [public(v) for v in d]
    return d


def options(args) -> EvalOptions:
    from .cli import UserError
    from replay.config import load_config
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
    from .cli import UserError
    opts = options(args)
    if args.report and args.experiment != "all":
        raise UserError("--report goes with 'eval all'")
    if args.experiment == "sweep":
        from .eval_sweep import sweep, sweep_table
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
            from .report import write_report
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


def grid(overrides: list[str]) -> tuple[list[str], list[tuple[str, list[str]]]]:
    """Split ``--set`` values into fixed overrides and sweep axes (``KEY=A,B,C``)."""
    from replay.config import parse_override
    fixed, axes = [], []
    for text in overrides:
        k, v = parse_override(text)
        vals = [x.strip() for x in v.split(",")]
        if len(vals) > 1:
            axes.append((k, vals))
        else:
            fixed.append(f"{k}={v}")
    return fixed, axes


def combos(axes: list[tuple[str, list[str]]]) -> list[list[str]]:
    if not axes:
        return [[]]
    return [[f"{k}={v}" for (k, _), v in zip(axes, vals)] for vals in itertools.product(*(a[1] for a in axes))]
