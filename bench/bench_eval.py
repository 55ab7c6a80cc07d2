"""Benchmark of ``offnao eval``: wall time of penalty/patrol trials on 1 and 2 local processes.

Each row: experiment, trials, workers, wall seconds, trials per second, and the outcome (so a
speed-up that changed results would show). Small sizes (12 shots, 12 patrol trials).
"""

from __future__ import annotations

import time


def run() -> list[str]:
    from offnao.eval.experiments import run_experiment
    from offnao.eval.runner import EvalOptions

    out = []
    for name, n, key in (("penalty", 12, "saved"), ("patrol", 12, "correct")):
        for workers in (1, 2):
            opts = EvalOptions(seed=2, shots=n, trials=n, workers=workers)
            t = time.perf_counter()
            d = run_experiment(name, opts)
            wall = time.perf_counter() - t
            out.append(f"{name:8} {n} trials, {workers} worker(s): {wall:5.2f} s ({n / wall:4.1f} trials/s), "
                       f"{key} {d[key]}/{n}")
    return out
