"""Replay speed (ticks per second) and reader memory on a simulated log."""

from __future__ import annotations

import tempfile
import time
import tracemalloc
from pathlib import Path


def run() -> list[str]:
    from offnao.pipeline import open_replay
    from offnao.pipeline.simulate import simulate
    from replay.io.reader import LogReader

    with tempfile.TemporaryDirectory() as d:
        log = Path(d) / "match.mcap"
        t0 = time.perf_counter()
        res = simulate("match", seed=1, out=log, minutes=1.0)
        sim_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        n = sum(1 for _ in open_replay(log))
        rep_s = time.perf_counter() - t0
        tracemalloc.start()
        msgs = sum(1 for _ in LogReader(log))
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        size = log.stat().st_size
    return [
        f"sim match 1 min: {sim_s:.1f} s wall ({res.summary_line()})",
        f"replay: {n} ticks in {rep_s:.2f} s = {n / rep_s:.0f} ticks/s ({1e6 * rep_s / n:.0f} us/tick, all steps)",
        f"reader: {msgs} messages from a {size / 1e6:.1f} MB log, peak Python memory {peak / 1e6:.1f} MB",
    ]
