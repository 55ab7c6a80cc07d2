"""Comparing recomputed outputs with logged ones: ``--check`` (exact) and ``--diff`` (decisions)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Iterable, Iterator, Optional

import msgspec

from replay.core.outputs import OUTPUT_PAIRS as PAIRS
from replay.core.outputs import TickResult, first_difference


@dataclass(frozen=True)
class Mismatch:
    robot: int
    frame: int
    time_ns: int
    topic: str
    field: str
    logged: Any
    recomputed: Any

    def line(self) -> str:
        return (f"mismatch at robot {self.robot} frame {self.frame} ({self.time_ns / 1e9:.3f} s): "
                f"/robot/{self.robot}/{self.topic} {self.field}: logged {self.logged!r}, "
                f"recomputed {self.recomputed!r}")


@dataclass
class CheckReport:
    ticks: int = 0
    compared: dict[str, int] = field(default_factory=lambda: {p[0]: 0 for p in PAIRS})
    missing_logged: dict[str, int] = field(default_factory=lambda: {p[0]: 0 for p in PAIRS})
    mismatches: int = 0
    first: Optional[Mismatch] = None

    @property
    def ok(self) -> bool:
        return self.mismatches == 0

    def merge(self, other: "CheckReport") -> None:
        """Add another check of other robots of the same log: the first mismatch is the earlier."""
        self.ticks += other.ticks
        for k, v in other.compared.items():
            self.compared[k] = self.compared.get(k, 0) + v
        for k, v in other.missing_logged.items():
            self.missing_logged[k] = self.missing_logged.get(k, 0) + v
        self.mismatches += other.mismatches
        firsts = [m for m in (self.first, other.first) if m is not None]
        self.first = min(firsts, key=lambda m: (m.time_ns, m.robot)) if firsts else None

    @property
    def nothing_compared(self) -> bool:
        return sum(self.compared.values()) == 0

    @property
    def passed(self) -> bool:
        """What ``--check`` exits 0 on: something was compared and nothing differed."""
        return self.ok and not self.nothing_compared

    def summary(self) -> str:
        if self.nothing_compared:
            return f"check: no logged outputs to compare (0 of {self.ticks} ticks have any)"
        cmp = ", ".join(f"{k} {v}" for k, v in self.compared.items())
        missing = "; ".join(f"{v} ticks had no logged {k}" for k, v in self.missing_logged.items() if v)
        missing = f"; not compared: {missing}" if missing else ""
        if self.ok:
            return (f"check: {self.ticks} ticks, every compared output equals the logged one "
                    f"({cmp}){missing}")
        return (f"check: {self.mismatches} mismatching outputs in {self.ticks} ticks{missing}; "
                f"first {self.first.line()}")


_ENCODE = msgspec.json.Encoder().encode


def same_encoding(logged: Any, ours: Any) -> bool:
    """Whether a recomputed record would be logged as exactly the bytes the logged one was:
    the fast test (one C call per record); `first_difference` walks the fields only when it
    fails. Finite floats encode in their shortest round-trip form, so equal bytes mean equal
    bits (-0.0 and 0.0 differ); NaN and infinities are all logged as ``null``, so a value the
    log cannot tell apart is not a mismatch."""
    try:
        return type(logged) is type(ours) and _ENCODE(logged) == _ENCODE(ours)
    except (TypeError, ValueError, OverflowError):      # a value JSON cannot hold: walk the fields
        return False


def encodes_as(ours: Any, data: bytes) -> bool:
    """Whether a recomputed record would be logged as exactly ``data``, a logged message's
    bytes. With finite numbers that message, decoded, equals ``ours`` field by field, and the
    replayer takes ``ours`` for it (``Replayer._logged``, which decodes bytes holding a null:
    a NaN encodes as null too; docs/performance.md, "Eighth pass")."""
    try:
        return _ENCODE(ours) == data
    except (TypeError, ValueError, OverflowError):
        return False


def check(results: Iterable[TickResult]) -> CheckReport:
    rep = CheckReport()
    for res in results:
        rep.ticks += 1
        for topic, out_name, logged_name in PAIRS:
            ours = getattr(res.outputs, out_name)
            logged = getattr(res, logged_name)
            if logged is None:
                if ours is not None:
                    rep.missing_logged[topic] += 1
                continue
            rep.compared[topic] += 1
            if logged is ours or same_encoding(logged, ours):   # "is": the replayer matched the bytes
                continue
            d = first_difference(logged, ours)
            if d:
                rep.mismatches += 1
                if rep.first is None:
                    rep.first = Mismatch(res.robot, res.frame, res.time_ns, topic, d[0], d[1], d[2])
    return rep


@dataclass(frozen=True)
class DecisionDiff:
    robot: int
    frame: int
    time_ns: int
    logged_action: str
    logged_state: str
    logged_reason: str
    action: str
    state: str
    reason: str

    def line(self) -> str:
        return (f"robot {self.robot} frame {self.frame:6d} {self.time_ns / 1e9:8.3f}s | "
                f"logged {self.logged_state}/{self.logged_action}: {self.logged_reason} | "
                f"now {self.state}/{self.action}: {self.reason}")


DIFF_AGAINST = ("logged", "their")


def decision_differs(now: Any, logged: Any) -> bool:
    """--diff's rule: a recomputed decision differs from the logged one when its state or its
    action does (the reason may change freely)."""
    return logged.action != now.action or logged.state != now.state


def decision_diffs(results: Iterable[TickResult], against: str = "logged") -> Iterator[DecisionDiff]:
    """Ticks whose recomputed decision differs from the logged one (state or action), or with
    ``against="their"`` from the robot's own behaviour's motion command (its action_type
    mapped by the import profile to an offnao action; ticks where it maps to none are not
    compared)."""
    for res in results:
        b = res.outputs.decision
        if b is None:
            continue
        if against == "their":
            th = res.their_motion
            if th is None or th.action is None:
                continue
            if th.action != b.action:
                yield DecisionDiff(res.robot, res.frame, res.time_ns, th.action, "their", th.action_type,
                                   b.action, b.state, b.reason)
            continue
        a = res.logged_decision
        if a is None:
            continue
        if decision_differs(b, a):
            yield DecisionDiff(res.robot, res.frame, res.time_ns, a.action, a.state, a.reason,
                               b.action, b.state, b.reason)
