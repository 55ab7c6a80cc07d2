"""Benchmark of ``offnao eval``: wall time of penalty/patrol trials on 1 and 2 local processes.

Each row: experiment, trials, workers, wall seconds, trials per second, and the outcome (so a
speed-up that changed results would show). Small sizes (12 shots, 12 patrol trials).
"""

from __future__ import annotations

import time


def measure() -> dict[str, float]:
    """Wall seconds of 12 penalty shots and 12 patrol trials on 1 and 2 processes."""
    from offnao.eval.experiments import run_experiment
    from offnao.eval.runner import EvalOptions

    out = {}
    for name, n, key in (("penalty", 12, "saved"), ("patrol", 12, "correct")):
        for workers in (1, 2):
            opts = EvalOptions(seed=2, shots=n, trials=n, workers=workers)
            t = time.perf_counter()
            d = run_experiment(name, opts)
            wall = time.perf_counter() - t
            out[f"{name} x{n}, {workers} worker(s) ({key} {d[key]})"] = round(wall, 2)
    return out
