"""Running independent eval trials: in this process, on local processes, or on Dask.

A *unit* is one picklable spec (a plain dict) and a top-level function ``fn(spec) -> dict``
that stages one scenario run with the spec's own seed, writes its own temporary log in the
worker, measures it and returns plain data. Results come back in spec order whatever ran
them, so aggregates are identical for ``--workers 1``, ``--workers N`` and ``--dask``.
"""

from __future__ import annotations

import os
import sys
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Callable, Iterator, Optional, Sequence

import numpy as np

from offnao.pipeline.config import DEFAULT_PRESET


def trial_seed(seed: int, k: int) -> int:
    """The seed of trial ``k`` of a run seeded ``seed``: a 32-bit draw of
    ``SeedSequence([seed, k])``, independent of how many trials there are."""
    return int(np.random.SeedSequence([int(seed) & 0xFFFFFFFF, int(k)]).generate_state(1)[0])


@contextmanager
def unit_log(spec: dict, name: str) -> Iterator[str]:
    """A log path for this unit: under ``spec['keep_logs']`` (kept) or a temp dir (removed)."""
    keep = spec.get("keep_logs")
    if keep:
        Path(keep).mkdir(parents=True, exist_ok=True)
        yield str(Path(keep) / f"{name}.mcap")
        return
    with tempfile.TemporaryDirectory(prefix="offnao-eval-") as d:
        yield os.path.join(d, f"{name}.mcap")


def _bar(total: int, desc: str, enabled: bool):
    if not enabled or not sys.stderr.isatty():
        return None
    from tqdm import tqdm
    return tqdm(total=total, desc=desc, unit="trial", leave=False)


def _dask_client(dask: Any):
    from offnao.errors import UserError
    try:
        from distributed import Client
    except ImportError:
        raise UserError("--dask needs dask distributed: pip install 'dask[distributed]'") from None
    if isinstance(dask, Client):
        return dask, False
    try:
        return Client(dask, timeout="10s"), True
    except (OSError, TimeoutError, ValueError) as e:
        raise UserError(f"--dask {dask}: cannot connect to the scheduler ({e})") from None


def run_units(fn: Callable[[dict], dict], specs: Sequence[dict], *, workers: int = 1,
              dask: Any = None, desc: str = "trials", progress: bool = False) -> list[dict]:
    """``[fn(s) for s in specs]``, on ``workers`` local processes or a Dask cluster
    (``dask``: a scheduler address or a ``distributed.Client``). Order is the specs' order."""
    specs = list(specs)
    bar = _bar(len(specs), desc, progress)
    try:
        if dask is not None:
            client, own = _dask_client(dask)
            try:
                futures = client.map(fn, specs, pure=False)
                if bar is not None:
                    from distributed import as_completed
                    for _ in as_completed(futures):
                        bar.update(1)
                return client.gather(futures)
            finally:
                if own:
                    client.close()
        if workers > 1 and len(specs) > 1:
            from concurrent.futures import ProcessPoolExecutor, as_completed
            out: list[Optional[dict]] = [None] * len(specs)
            with ProcessPoolExecutor(max_workers=min(workers, len(specs))) as pool:
                futs = {pool.submit(fn, s): i for i, s in enumerate(specs)}
                for f in as_completed(futs):
                    out[futs[f]] = f.result()
                    if bar is not None:
                        bar.update(1)
            return out  # type: ignore[return-value]
        res = []
        for s in specs:
            res.append(fn(s))
            if bar is not None:
                bar.update(1)
        return res
    finally:
        if bar is not None:
            bar.close()


class EvalOptions:
    """What every experiment reads: seeds, sizes, the pipeline config, and how to run."""

    def __init__(self, *, seed: int = 0, workers: int = 1, dask: Any = None, preset: str = DEFAULT_PRESET,
                 pipeline=None, overrides: Sequence[str] = (), progress: bool = False,
                 chain: bool = False, keep_logs: Optional[str] = None, shots: int = 40,
                 trials: int = 36, seconds: float = 20.0, runs: int = 3, logs: int = 6,
                 matches: int = 3, minutes: float = 1.0) -> None:
        self.seed, self.workers, self.dask = seed, workers, dask
        self.preset, self.pipeline, self.overrides = preset, pipeline, tuple(overrides)
        self.progress, self.chain, self.keep_logs = progress, chain, keep_logs
        self.shots, self.trials, self.seconds, self.runs, self.logs = shots, trials, seconds, runs, logs
        self.matches, self.minutes = matches, minutes

    def map(self, fn: Callable[[dict], dict], specs: Sequence[dict], desc: str) -> list[dict]:
        if self.keep_logs:
            specs = [{**s, "keep_logs": self.keep_logs} for s in specs]
        return run_units(fn, specs, workers=self.workers, dask=self.dask, desc=desc, progress=self.progress)
