"""What one robot's pipeline produces per tick, what the replayer yields, and how two
records are compared (``--check``, ``--diff`` and the annotated export share the rule)."""

from __future__ import annotations

from typing import Any, Optional

import msgspec

from replay.core import records as r
from replay.core.tick import Tick


class Outputs(msgspec.Struct, frozen=True):
    """A pipeline step's outputs for one tick: the ball estimate, the team ball, the packet
    the robot broadcasts, and the goalie's decision (goalies only)."""

    ball: r.BallEstimate
    team_ball: r.TeamBall
    packet: r.TeamPacket
    decision: Optional[r.GoalieDecision] = None


# (topic suffix, Outputs field, TickResult field of the logged twin)
OUTPUT_PAIRS = (("ball", "ball", "logged_ball"), ("team_ball", "team_ball", "logged_team_ball"),
                ("behaviour", "decision", "logged_decision"))


class TickResult(msgspec.Struct, frozen=True):
    """One robot tick: its inputs, the recomputed outputs, the logged outputs (if the log
    had them for this tick) and the ground truth held at the tick's time (if any)."""

    tick: Tick
    outputs: Outputs
    logged_ball: Optional[r.BallEstimate] = None
    logged_team_ball: Optional[r.TeamBall] = None
    logged_decision: Optional[r.GoalieDecision] = None
    truth_ball: Optional[r.TruthBall] = None
    truth_robots: dict[int, r.TruthRobot] = msgspec.field(default_factory=dict)
    images: tuple[r.CameraImage, ...] = ()            # camera images since the previous tick
    their_ball: Optional[r.TheirBall] = None          # the robot's own software's ball, held
    their_motion: Optional[r.TheirMotion] = None      # ... and its motion command, held

    @property
    def robot(self) -> int:
        return self.tick.robot

    @property
    def frame(self) -> int:
        return self.tick.frame

    @property
    def time_ns(self) -> int:
        return self.tick.time_ns


def _plain(x: Any) -> Any:
    return msgspec.to_builtins(x) if isinstance(x, msgspec.Struct) else x


def first_difference(a: Any, b: Any, path: str = "") -> Optional[tuple[str, Any, Any]]:
    """The first field (dotted path) where two records differ, exactly; None if equal."""
    a, b = _plain(a), _plain(b)
    if isinstance(a, dict) and isinstance(b, dict):
        for k in list(a) + [k for k in b if k not in a]:
            d = first_difference(a.get(k), b.get(k), f"{path}.{k}" if path else k)
            if d:
                return d
        return None
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return (path or "(record)", a, b)
        for i, (x, y) in enumerate(zip(a, b)):
            d = first_difference(x, y, f"{path}[{i}]")
            if d:
                return d
        return None
    if type(a) is not type(b):
        return (path or "(record)", a, b)
    if isinstance(a, float):
        if a.hex() != b.hex():  # bit for bit: -0.0 differs from 0.0
            return (path or "(record)", a, b)
        return None
    if a != b:
        return (path or "(record)", a, b)
    return None
