"""What the replayer yields per robot tick, and what every sink consumes."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

from . import records as r
from .pipeline import Outputs
from .tick import Tick


@dataclass(frozen=True)
class TickResult:
    """One robot tick: its inputs, the recomputed outputs, the logged outputs (if the log
    had them for this tick) and the ground truth held at the tick's time (if any)."""

    tick: Tick
    outputs: Outputs
    logged_ball: Optional[r.BallEstimate] = None
    logged_team_ball: Optional[r.TeamBall] = None
    logged_decision: Optional[r.GoalieDecision] = None
    truth_ball: Optional[r.TruthBall] = None
    truth_robots: dict[int, r.TruthRobot] = field(default_factory=dict)

    @property
    def robot(self) -> int:
        return self.tick.robot

    @property
    def frame(self) -> int:
        return self.tick.frame

    @property
    def time_ns(self) -> int:
        return self.tick.time_ns
