"""A replay's summary: ticks, decisions, modes and ball error against truth."""

from __future__ import annotations

import math
import sys
from collections import Counter
from dataclasses import dataclass, field
from typing import Iterable, Iterator, Optional

from replay.frames import TickResult
from replay.log import summary_counts


@dataclass
class ReplaySummary:
    ticks: int = 0
    robots: set[int] = field(default_factory=set)
    actions: Counter = field(default_factory=Counter)
    states: Counter = field(default_factory=Counter)
    decision_changes: int = 0
    modes: Counter = field(default_factory=Counter)
    sq_err_mm2: float = 0.0
    err_n: int = 0
    _last: dict[int, tuple[str, str]] = field(default_factory=dict)

    def add(self, res: TickResult) -> None:
        self.ticks += 1
        self.robots.add(res.robot)
        ball = res.outputs.ball
        if ball.valid:
            self.modes[ball.mode] += 1
            if res.truth_ball is not None:
                self.sq_err_mm2 += (ball.field_x_mm - res.truth_ball.x_mm) ** 2 + \
                                   (ball.field_y_mm - res.truth_ball.y_mm) ** 2
                self.err_n += 1
        d = res.outputs.decision
        if d is not None:
            self.actions[d.action] += 1
            self.states[d.state] += 1
            key = (d.state, d.action)
            if self._last.get(res.robot, key) != key:
                self.decision_changes += 1
            self._last[res.robot] = key

    @property
    def rmse_mm(self) -> Optional[float]:
        return math.sqrt(self.sq_err_mm2 / self.err_n) if self.err_n else None

    def to_dict(self) -> dict:
        return {"ticks": self.ticks, "robots": sorted(self.robots), "actions": dict(self.actions),
                "states": dict(self.states), "decision_changes": self.decision_changes,
                "modes": dict(self.modes), "ball_rmse_mm": self.rmse_mm}

    def line(self) -> str:
        rmse = f", ball RMSE {self.rmse_mm:.0f} mm vs truth" if self.rmse_mm is not None else ""
        acts = ", ".join(f"{k} {v}" for k, v in self.actions.most_common(6))
        return (f"replayed {self.ticks} ticks of robots {sorted(self.robots)}; "
                f"{self.decision_changes} decision changes ({acts}){rmse}")


def progress(results: Iterable[TickResult], path: str, desc: str) -> Iterator[TickResult]:
    """Wrap results in a progress bar on a terminal; pass them through untouched otherwise."""
    if not sys.stderr.isatty():
        yield from results
        return
    from tqdm import tqdm
    counts = summary_counts(path) or {}
    total = sum(v for k, v in counts.items() if k.endswith("/vision/ball")) or None
    with tqdm(total=total, desc=desc, unit="tick", file=sys.stderr, leave=False) as bar:
        for res in results:
            bar.update(1)
            yield res
