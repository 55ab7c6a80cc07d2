"""``offnao step LOG --robot N``: an interactive (and scriptable) frame stepper.

Commands (one per line on stdin): n / p next or previous tick, N / P next or previous
decision change, g F go to frame F, b EXPR break when EXPR holds, d delete the break,
c continue to the break, s show everything about the tick, h help, q quit.

The first pass replays the whole log once, recording a light index of the robot's ticks
(frame, time, state, action) and the replayer's checkpoints. Moving anywhere restarts from
the nearest checkpoint, so stepping backwards costs at most one checkpoint interval.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterator, Optional

import msgspec

from offnao.errors import UserError
from offnao.inspect.expr import Expr, ExprError, namespace
from replay.core.outputs import TickResult
from replay.loop.replayer import Replayer

HELP = ("n/p: next/previous tick   N/P: next/previous decision change   g F: go to frame F\n"
        "b EXPR: break when EXPR holds (e.g. state == \"defend\", mode != prev.mode,\n"
        "        ball.distance_mm < 1000)   d: delete break   c: continue to break\n"
        "s: show the tick   h: help   q: quit")


@dataclass(frozen=True)
class IndexEntry:
    frame: int
    time_ns: int
    key: tuple  # (state, action) of the decision, or (mode,) without one


class Stepper:
    def __init__(self, replayer: Replayer, robot: int) -> None:
        self.rp = replayer
        self.robot = robot
        self.index: list[IndexEntry] = []
        for res in replayer.run():
            if res.robot == robot:
                d = res.outputs.decision
                key = (d.state, d.action) if d else (res.outputs.ball.mode,)
                self.index.append(IndexEntry(res.frame, res.time_ns, key))
        if not self.index:
            have = ", ".join(map(str, sorted(replayer.seen_robots))) or "none"
            raise UserError(f"{replayer.path}: robot {robot} has no ticks (robots with ticks: {have})")
        self.pos = 0
        self.current: Optional[TickResult] = None
        self.prev: Optional[TickResult] = None
        self._it: Optional[Iterator[TickResult]] = None
        self.breakpoint: Optional[Expr] = None

    # -- moving ------------------------------------------------------------------------
    def _robot_results(self, from_pos: int) -> Iterator[TickResult]:
        t = self.index[max(0, from_pos - 1)].time_ns
        for res in self.rp.from_time(t):
            if res.robot == self.robot:
                yield res

    def goto(self, pos: int) -> TickResult:
        pos = max(0, min(pos, len(self.index) - 1))
        if self._it is not None and self.current is not None and pos == self.pos + 1:
            self.prev, self.current = self.current, next(self._it)
        else:
            self._it = self._robot_results(pos)
            first = next(self._it)
            if pos > 0:
                self.prev, self.current = first, next(self._it)
            else:
                self.prev, self.current = None, first
        self.pos = pos
        assert self.current.time_ns == self.index[pos].time_ns
        return self.current

    def find_frame(self, frame: int) -> int:
        """The last tick at or before ``frame`` (the first tick for an earlier frame)."""
        best = 0
        for i, e in enumerate(self.index):
            if e.frame <= frame:
                best = i
        return best

    def find_time(self, seconds: float) -> int:
        t0 = self.index[0].time_ns
        for i, e in enumerate(self.index):       # in float seconds: --time 1e300 is past the end, not an overflow
            if (e.time_ns - t0) / 1e9 >= seconds:
                return i
        return len(self.index) - 1

    def is_change(self, i: int) -> bool:
        """Whether tick i's decision differs from tick i-1's (tick 0 is never a change)."""
        return i > 0 and self.index[i].key != self.index[i - 1].key

    def next_change(self, direction: int) -> Optional[int]:
        """The next (direction 1) or previous (-1) tick whose decision differs from the tick
        before it; None if there is none."""
        i = self.pos + direction
        while 0 < i < len(self.index):
            if self.is_change(i):
                return i
            i += direction
        return None

    def continue_to_break(self) -> Optional[TickResult]:
        """Run forward until the break holds; if it never does, stay where we were."""
        if self.breakpoint is None:
            return None
        start = self.pos
        while self.pos + 1 < len(self.index):
            res = self.goto(self.pos + 1)
            if self.breakpoint(namespace(res, self.prev)):
                return res
        self.goto(start)
        return None

    # -- showing -----------------------------------------------------------------------
    def line(self) -> str:
        res = self.current
        b, d = res.outputs.ball, res.outputs.decision
        head = (f"[{self.pos + 1}/{len(self.index)}] robot {res.robot} frame {res.frame} "
                f"t={(res.time_ns - self.index[0].time_ns) / 1e9:.3f}s mode={b.mode} w={b.weight:.4g}")
        if d:
            head += f" state={d.state} action={d.action} | {d.reason}"
        return head

    def show(self) -> str:
        res = self.current
        enc = msgspec.json.Encoder()
        parts = [self.line(), "inputs:"]
        for name in ("vision", "odometry", "head", "pose", "motion", "info", "game"):
            v = getattr(res.tick, name)
            parts.append(f"  {name}: {enc.encode(v).decode() if v is not None else '-'}")
        parts.append(f"  team_rx: {[msgspec.to_builtins(p) for p in res.tick.team_rx]}")
        parts.append("  robots_rx (robots seen: distance mm, heading rad): "
                     f"{[[(round(s.distance_mm, 1), round(s.heading_rad, 4)) for s in m.robots] for _, m in res.tick.robots_rx]}")
        b = res.outputs.ball
        parts.append(f"ball: mode={b.mode} w={b.weight:.6g} seen={b.seen} "
                     f"frames_since_seen={b.frames_since_seen}")
        parts.append(f"  moving:     x={b.moving.x} cov={b.moving.cov}")
        parts.append(f"  stationary: x={b.stationary.x} cov={b.stationary.cov}")
        parts.append(f"  field: ({b.field_x_mm:.1f}, {b.field_y_mm:.1f}) mm")
        tb = res.outputs.team_ball
        parts.append(f"team ball: ({tb.x_mm:.1f}, {tb.y_mm:.1f}) var={tb.var_mm2:.1f} "
                     f"contributors={tb.contributors}")
        if res.outputs.decision:
            parts.append(f"decision: {enc.encode(res.outputs.decision).decode()}")
            if res.outputs.decision.why_not:
                parts.append(f"why not: {res.outputs.decision.why_not}")
        if res.logged_decision and res.logged_decision != res.outputs.decision:
            parts.append(f"logged decision: {enc.encode(res.logged_decision).decode()}")
        if res.truth_ball:
            parts.append(f"truth ball: {enc.encode(res.truth_ball).decode()}")
        return "\n".join(parts)

    # -- the prompt --------------------------------------------------------------------
    def command(self, text: str) -> Optional[str]:
        """Run one command; returns what to print, or None to quit."""
        cmd, _, arg = text.strip().partition(" ")
        if cmd in ("q", "quit", "exit"):
            return None
        if cmd == "" or cmd == "n":
            if self.pos + 1 >= len(self.index):
                return "at the last tick"
            self.goto(self.pos + 1)
        elif cmd == "p":
            if self.pos == 0:
                return "at the first tick"
            self.goto(self.pos - 1)
        elif cmd in ("N", "P"):
            i = self.next_change(1 if cmd == "N" else -1)
            if i is None:
                return "no later decision change" if cmd == "N" else "no earlier decision change"
            self.goto(i)
        elif cmd == "g":
            try:
                frame = int(arg)
            except ValueError:
                return "usage: g FRAME"
            self.goto(self.find_frame(frame))
            if self.current.frame != frame:
                return f"no frame {frame} for robot {self.robot}; nearest earlier: " + self.line()
        elif cmd == "b":
            try:
                self.breakpoint = Expr(arg)
                self.breakpoint(namespace(self.current, self.prev))
            except ExprError as e:
                self.breakpoint = None
                return f"bad break expression: {e}"
            return f"break when {arg}"
        elif cmd == "d":
            self.breakpoint = None
            return "break deleted"
        elif cmd == "c":
            if self.breakpoint is None:
                return "no break set (b EXPR)"
            try:
                hit = self.continue_to_break()
            except ExprError as e:
                return f"bad break expression: {e}"
            if hit is None:
                return "break never held; still at " + self.line()
            return "break: " + self.line()
        elif cmd == "s":
            return self.show()
        elif cmd in ("h", "help", "?"):
            return HELP
        else:
            return f"unknown command {cmd!r}; h for help"
        return self.line()
