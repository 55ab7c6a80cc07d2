"""``eval sweep --set KEY=A,B,C [--set KEY2=X,Y] --experiment penalty|patrol|modes``.

Every ``--set`` whose value has commas is an axis; the others are fixed overrides. Each
setting is ``replay.config.load_config(preset, config, fixed + setting)``. penalty and patrol
re-simulate per setting (the behaviour drives the body); modes simulates its logs once and
replays them with every setting (only the ball model changes what it measures).
"""

from __future__ import annotations

import itertools
import time
from typing import Any

from offnao.eval.runner import EvalOptions
from offnao.pipeline.config import parse_override


def sweep(opts: EvalOptions, args) -> dict[str, Any]:
    from offnao.pipeline.config import load_config
    fixed, axes = grid(args.overrides)
    settings = combos(axes)
    exp = args.sweep_experiment
    cfgs = {" ".join(s) or "(defaults)": load_config(args.preset, args.config, fixed + s) for s in settings}
    rows = []
    t0 = time.perf_counter()
    if exp == "modes":
        from offnao.eval.modes import run_grid
        res, _ = run_grid(opts, cfgs)
        for label in cfgs:
            row: dict[str, Any] = {"setting": label}
            for key in ("no_bias", "bias"):
                m = res[key][label]
                row[key] = {"accuracy_pct": m["accuracy_pct"], "kick_delay_median_ms": m["kick_delay_ms"]["median"],
                            "missed_kicks": m["kick_delay_ms"]["missed"], "flicker": m["flicker"],
                            "stationary_v_p95": m["stationary_velocity_mm_s"]["p95"]}
            rows.append(row)
    else:
        from offnao.eval import games as eval_games
        for label, cfg in cfgs.items():
            o = EvalOptions(**{**vars(opts), "pipeline": cfg})
            d = getattr(eval_games, exp)(o)
            if exp == "penalty":
                rows.append({"setting": label, "shots": d["shots"], "saved": d["saved"],
                             **{f"saved_{k}": f"{v['saved']}/{v['kicks']}" for k, v in d["by_direction"].items()}})
            else:
                rows.append({"setting": label, "trials": d["trials"], "correct": d["correct"],
                             "out_of_position": d["out_of_position"], "incorrect_heading": d["incorrect_heading"],
                             "incorrect_both": d["incorrect_both"]})
    return {"experiment": "sweep", "sweep_experiment": exp, "seed": opts.seed, "fixed": fixed,
            "axes": {k: v for k, v in axes}, "rows": rows, "wall_seconds": round(time.perf_counter() - t0, 2)}


def sweep_table(d: dict) -> str:
    rows = d["rows"]
    if d["sweep_experiment"] == "modes":
        head = ["setting", "acc% off", "acc% on", "delay ms", "missed", "flicker off", "flicker on", "|v| p95"]
        body = [[r["setting"], r["no_bias"]["accuracy_pct"], r["bias"]["accuracy_pct"],
                 r["no_bias"]["kick_delay_median_ms"], r["no_bias"]["missed_kicks"], r["no_bias"]["flicker"],
                 r["bias"]["flicker"], r["no_bias"]["stationary_v_p95"]] for r in rows]
    else:
        head = [k for k in rows[0]] if rows else ["setting"]
        body = [[r[k] for k in head] for r in rows]
    cells = [head] + [["n/a" if c is None else str(c) for c in b] for b in body]
    widths = [max(len(str(r[i])) for r in cells) for i in range(len(head))]
    out = [f"sweep of {d['sweep_experiment']}, seed {d['seed']}" + (f", fixed {' '.join(d['fixed'])}" if d["fixed"] else "")]
    for r in cells:
        out.append("  ".join(str(c).ljust(w) if i == 0 else str(c).rjust(w) for i, (c, w) in enumerate(zip(r, widths))))
    out.append(f"({d['wall_seconds']:.1f} s wall)")
    return "\n".join(out)


def grid(overrides: list[str]) -> tuple[list[str], list[tuple[str, list[str]]]]:
    """Split ``--set`` values into fixed overrides and sweep axes (``KEY=A,B,C``)."""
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
