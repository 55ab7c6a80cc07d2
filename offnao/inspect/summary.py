"""A replay's summary: ticks, decisions, modes and ball error against truth."""

from __future__ import annotations

import math
import sys
from collections import Counter
from dataclasses import dataclass, field
from itertools import chain
from typing import Iterable, Iterator, Optional

import numpy as np

from offnao.inspect.truth import truth_ball_rel
from replay.core.outputs import TickResult
from replay.io.reader import summary_counts

RECENT_FRAMES = 10  # the ball error counts ticks whose ball was seen this recently


def rel_error_mm(res: TickResult) -> Optional[float]:
    """Distance between the robot-relative ball estimate and the true ball in the robot's
    true frame (so localisation error does not count), or None without truth."""
    truth = truth_ball_rel(res)
    if truth is None:
        return None
    b = res.outputs.ball
    return math.hypot(b.x_mm - truth[0], b.y_mm - truth[1])


@dataclass
class ReplaySummary:
    ticks: int = 0
    robots: set[int] = field(default_factory=set)
    actions: Counter = field(default_factory=Counter)
    states: Counter = field(default_factory=Counter)
    decision_changes: int = 0
    modes: Counter = field(default_factory=Counter)
    # squared ball errors summed per robot, in that robot's tick order, and added over robots
    # in robot order: the same float whether the robots were replayed together or apart
    sq_err_by_robot: dict[int, float] = field(default_factory=dict)
    err_n: int = 0
    # covariance health (§6.1: the report saw negative variances): smallest eigenvalue of
    # either mode's covariance and smallest team-ball variance over every valid tick
    min_eig: float = math.inf
    min_team_var: float = math.inf
    not_positive: int = 0
    _last: dict[int, tuple[str, str]] = field(default_factory=dict)
    _covs: list = field(default_factory=list)      # (moving, stationary) covariances not yet checked

    _BATCH = 4096   # eigenvalues in batches: one LAPACK call per 4096 ticks, not two per tick

    def _flush(self) -> None:
        if not self._covs:
            return
        mov, sta = _stacked([c[0] for c in self._covs]), _stacked([c[1] for c in self._covs])
        self._covs.clear()
        e = np.minimum(_smallest_eigenvalues(mov), _smallest_eigenvalues(sta))
        self.min_eig = min(self.min_eig, float(e.min()))
        self.not_positive += int(np.count_nonzero(~(e > 0.0)))

    def add(self, res: TickResult) -> None:
        self.ticks += 1
        self.robots.add(res.robot)
        ball = res.outputs.ball
        if ball.valid:
            self.modes[ball.mode] += 1
            self._covs.append((ball.moving.cov, ball.stationary.cov))
            if len(self._covs) >= self._BATCH:
                self._flush()
        tb = res.outputs.team_ball
        if tb.valid:
            self.min_team_var = min(self.min_team_var, tb.var_mm2)
            self.not_positive += tb.var_mm2 <= 0.0
            err = rel_error_mm(res)
            if err is not None and ball.frames_since_seen <= RECENT_FRAMES:
                self.sq_err_by_robot[res.robot] = self.sq_err_by_robot.get(res.robot, 0.0) + err * err
                self.err_n += 1
        d = res.outputs.decision
        if d is not None:
            self.actions[d.action] += 1
            self.states[d.state] += 1
            key = (d.state, d.action)
            if self._last.get(res.robot, key) != key:
                self.decision_changes += 1
            self._last[res.robot] = key

    def merge(self, other: "ReplaySummary") -> None:
        """Add another replay's figures (other robots of the same log, replayed apart)."""
        self._flush()
        other._flush()
        self.ticks += other.ticks
        self.robots |= other.robots
        self.actions.update(other.actions)
        self.states.update(other.states)
        self.modes.update(other.modes)
        self.decision_changes += other.decision_changes
        for robot, sq in other.sq_err_by_robot.items():
            self.sq_err_by_robot[robot] = self.sq_err_by_robot.get(robot, 0.0) + sq
        self.err_n += other.err_n
        self.min_eig = min(self.min_eig, other.min_eig)
        self.min_team_var = min(self.min_team_var, other.min_team_var)
        self.not_positive += other.not_positive

    @property
    def rmse_mm(self) -> Optional[float]:
        if not self.err_n:
            return None
        return math.sqrt(sum(self.sq_err_by_robot[r] for r in sorted(self.sq_err_by_robot)) / self.err_n)

    def to_dict(self) -> dict:
        self._flush()
        return {"ticks": self.ticks, "robots": sorted(self.robots), "actions": dict(self.actions),
                "states": dict(self.states), "decision_changes": self.decision_changes,
                "modes": dict(self.modes), "ball_rmse_mm": self.rmse_mm,
                "covariance": {"min_eigenvalue_mm2": _finite(self.min_eig),
                               "min_team_var_mm2": _finite(self.min_team_var),
                               "not_positive": self.not_positive}}

    def line(self) -> str:
        self._flush()
        rmse = (f", ball RMSE {self.rmse_mm:.0f} mm vs truth (robot frame, over {self.err_n} ticks with "
                f"the ball seen in the last {RECENT_FRAMES} frames)") if self.rmse_mm is not None else ""
        acts = ", ".join(f"{k} {v}" for k, v in self.actions.most_common(6))
        cov = ""
        if math.isfinite(self.min_eig):
            cov = (f"; covariances positive definite on every tick (smallest eigenvalue "
                   f"{self.min_eig:.3g} mm²)" if self.not_positive == 0 else
                   f"; {self.not_positive} ticks with a non-positive variance")
        return (f"replayed {self.ticks} ticks of robots {sorted(self.robots)}; "
                f"{self.decision_changes} decision changes ({acts}){rmse}{cov}")


def _stacked(matrices: list) -> np.ndarray:
    """Square matrices given as lists of rows, as one (n, k, k) float array: flattened through
    ``np.fromiter`` when they are all k x k (2.6 against 6.3 ms for 4,096 of the IMM's pairs,
    docs/performance.md, "Tenth pass"), else as ``np.asarray`` reads them."""
    k = len(matrices[0])
    if all(len(m) == k and all(len(row) == k for row in m) for m in matrices):
        flat = chain.from_iterable(chain.from_iterable(matrices))
        return np.fromiter(flat, dtype=float, count=len(matrices) * k * k).reshape(len(matrices), k, k)
    return np.asarray(matrices, dtype=float)


def _smallest_eigenvalues(covs: np.ndarray) -> np.ndarray:
    """Each symmetric matrix's smallest eigenvalue; NaN for one LAPACK cannot take."""
    finite = np.isfinite(covs).all(axis=(1, 2))
    out = np.full(len(covs), np.nan)
    if finite.any():
        out[finite] = np.linalg.eigvalsh(covs[finite])[:, 0]
    return out


def _finite(x: float) -> Optional[float]:
    return x if math.isfinite(x) else None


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
