"""The experiments ``offnao eval`` knows: name -> (module, run function, table function).

Library use: ``run_experiment(name, EvalOptions(...)) -> dict`` (the ``--json`` object,
plus plot data under ``_plot``, which ``--json`` leaves out).
"""

from __future__ import annotations

import importlib
import time
from typing import Any, Callable

from offnao.eval.runner import EvalOptions

# name -> (module, run function, table function)
_EXPERIMENTS = {
    "penalty": ("games", "penalty", "penalty_table"),
    "patrol": ("games", "patrol", "patrol_table"),
    "squat": ("motion", "squat", "squat_table"),
    "teamball": ("motion", "teamball", "teamball_table"),
    "modes": ("modes", "modes", "modes_table"),
    "filters": ("filter_accuracy", "filters", "filters_table"),
    "match": ("match", "match", "match_table"),
}
ALL = tuple(_EXPERIMENTS)


def _fn(name: str, which: int) -> Callable:
    mod = importlib.import_module(f"offnao.eval.{_EXPERIMENTS[name][0]}")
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
