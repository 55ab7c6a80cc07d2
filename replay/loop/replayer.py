"""The frame loop: walk robot ticks in log time and re-run a step from logged inputs.

    for res in Replayer("match.mcap", step, config):
        print(res.robot, res.frame, res.outputs.ball.mode, res.outputs.decision)

The replayer is the only place that orders time, and it is handed the step: any function
``step(state, tick, config) -> (state, Outputs)`` (``offnao.pipeline.step`` composes the
filters and the goalie). It never imports a step, so a log can feed any module that reads
a Tick and provides Outputs.

Logged outputs are read only to compare (``--check``, ``--diff``); the pipeline never sees
them. Checkpoints (every ``checkpoint_every`` group of ticks) hold every robot's step state
and held inputs, so a seek restarts from the nearest one instead of the start of the log.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterator, Optional

import msgspec

from replay.core import records as r
from replay.core import topics as tp
from replay.core.outputs import OUTPUT_PAIRS, Outputs, TickResult
from replay.core.tick import Tick
from replay.io.reader import LogMessage, LogReader, PathLike, ReadStats
from replay.loop.compare import encodes_as
from replay.loop.held import HeldWorld

TEAM_MODES = ("logged", "recomputed")
TRUTH_MODES = ("all", "own")
_OUT_FIELDS = {"ball": "logged_ball", "team_ball": "logged_team_ball", "behaviour": "logged_decision"}
_OUR_FIELDS = {logged: ours for _, ours, logged in OUTPUT_PAIRS}    # logged_ball -> ball, ...
_TYPES = {_OUT_FIELDS[suffix]: tp.ROBOT_TOPICS[suffix] for suffix in _OUT_FIELDS}   # logged_ball -> BallEstimate
# what the replayer does with a topic's messages (Replayer._route)
_SKIP, _INPUT, _VISION, _OUTPUT = "skip", "input", "vision", "output"


@dataclass(frozen=True)
class Checkpoint:
    """The replay's whole state after the group of messages at ``time_ns``."""

    time_ns: int
    world: HeldWorld
    states: dict[int, Any]                   # each robot's opaque step state
    packets: dict[int, tuple[tuple[int, r.TeamPacket], ...]]
    ticks: int  # ticks replayed before this checkpoint


@dataclass
class ReplayWarnings:
    backwards: int = 0
    read: Optional[ReadStats] = None

    def lines(self, path: str) -> list[str]:
        out = list(self.read.warnings(path)) if self.read else []
        if self.backwards:
            out.append(f"{path}: {self.backwards} messages older than an earlier tick ignored")
        return out


StepFn = Callable[[Any, Tick, Any], "tuple[Any, Outputs]"]


class Replayer:
    """Re-runs ``step`` over a log with ``config``. Iterate it for ``TickResult``s.

    ``team="logged"`` fuses the team packets as received; ``"recomputed"`` replaces each
    received packet's content by the sender's recomputed packet at its ``sent_ns``.
    ``truth="own"`` with ``robots`` holds only the selected robots' ground truth (and the
    ball's): what a replay that draws nothing needs; ``"all"`` (default) every robot's, which
    the renderers draw with each tick.
    """

    def __init__(self, path: PathLike, step: StepFn, config: Any, *,
                 robots: Optional[set[int]] = None, team: str = "logged", truth: str = "all",
                 checkpoint_every: int = 300) -> None:
        if team not in TEAM_MODES:
            raise ValueError(f"team must be one of {TEAM_MODES}")
        if truth not in TRUTH_MODES:
            raise ValueError(f"truth must be one of {TRUTH_MODES}")
        self.path = str(path)
        self.step = step
        self.config = config
        self.robots = robots
        self.team = team
        self.truth = truth
        self.checkpoint_every = checkpoint_every
        self.checkpoints: list[Checkpoint] = []
        self.warnings = ReplayWarnings()
        self.seen_robots: set[int] = set()  # robots with a tick in the log, replayed or not
        self._infos: dict[str, Optional[tp.TopicInfo]] = {}
        self._routes: dict[str, tuple[str, Optional[str]]] = {}   # topic -> Replayer._route
        LogReader(self.path)  # fail early (LogError) on a file that is not MCAP

    def __iter__(self) -> Iterator[TickResult]:
        return self.run()

    def run(self, start: Optional[Checkpoint] = None, record_checkpoints: bool = True,
            tap: Optional[Callable[[list[LogMessage]], None]] = None) -> Iterator[TickResult]:
        """Results from the start (or from a checkpoint). ``tap`` sees every message group
        (all messages of one log time, unknown and invalid ones included) before its ticks."""
        cp = start or Checkpoint(time_ns=-1, world=HeldWorld(), states={}, packets={}, ticks=0)
        if start is None and record_checkpoints:  # a fresh full run: its checkpoints replace any
            self.checkpoints = []
            self.warnings = ReplayWarnings()
        # the reader drops what no stepped robot needs and hands over the logged outputs
        # undecoded (most equal the recomputed ones byte for byte: ``_logged``), unless a tap
        # sees every message
        reader = LogReader(self.path, start_ns=cp.time_ns + 1 if start else None,
                           select=self._reads if tap is None and not self._steps_all() else None,
                           deferred=self._is_output if tap is None else None)
        self.warnings.read = reader.stats
        world, states = cp.world, dict(cp.states)
        history = {k: deque(v, maxlen=64) for k, v in cp.packets.items()}
        ticks = cp.ticks
        last_time = cp.time_ns
        since_cp = 0
        for group in self._grouped(reader):
            t = group[0].log_time_ns
            if t < last_time:
                self.warnings.backwards += len(group)
                for m in group:          # dropped, but a logged output that does not decode still counts
                    if m.status == "ok":
                        reader.decoded(m)
                continue
            if tap is not None:
                tap(group)
            world, results = self._process(group, world, states, history, reader)
            last_time = t
            for res in results:
                ticks += 1
                since_cp += 1
                yield res
            if record_checkpoints and since_cp >= self.checkpoint_every and start is None:
                since_cp = 0
                self.checkpoints.append(Checkpoint(
                    t, world, dict(states), {k: tuple(v) for k, v in history.items()}, ticks))
        # robots whose messages the reader dropped still count as in the log
        self.seen_robots.update(info.robot for info in map(self._info, reader.topics_seen)
                                if info is not None and info.suffix == "vision/ball" and info.kind == "input")

    @staticmethod
    def _grouped(reader: LogReader) -> Iterator[list[LogMessage]]:
        """The messages in runs of equal log times, one list per run (one generator step per
        run, not per message: docs/performance.md, "Ninth pass")."""
        group: list[LogMessage] = []
        current = None
        for msg in reader:
            t = msg.log_time_ns
            if t == current:
                group.append(msg)
                continue
            if group:
                yield group
            group, current = [msg], t
        if group:
            yield group

    def _process(self, group: list[LogMessage], world: HeldWorld, states: dict[int, Any],
                 history: dict[int, deque], reader: LogReader) -> tuple[HeldWorld, list[TickResult]]:
        visions: list[LogMessage] = []
        outputs: list[tuple[LogMessage, str]] = []
        inputs: list = []
        routes = self._routes
        for msg in group:
            if msg.status != "ok":
                continue
            try:
                how, arg = routes[msg.topic]
            except KeyError:
                how, arg = routes[msg.topic] = self._route(msg.topic)
            if how is _SKIP:
                continue
            if how is _INPUT:
                inputs.append((arg, msg.robot, msg.record))
            elif how is _VISION:
                self.seen_robots.add(msg.robot)
                visions.append(msg)
            else:
                outputs.append((msg, arg))
        world = world.apply_all(inputs, group[0].log_time_ns)       # a group is one log time
        stepped: list[tuple[Tick, Outputs, Any]] = []
        by_robot: dict[int, list[int]] = {}
        for msg in visions:
            robot = msg.robot
            world, tick, held = world.tick(robot, msg.record, msg.log_time_ns)
            if self.team == "recomputed" and tick.team_rx:
                tick = msgspec.structs.replace(tick, team_rx=tuple(self._recomputed(p, history) for p in tick.team_rx))
            state, out = self.step(states.get(robot), tick, self.config)
            states[robot] = state
            sent = history.get(robot)
            if sent is None:                            # (setdefault would build a deque every tick)
                sent = history[robot] = deque(maxlen=64)
            sent.append((tick.time_ns, out.packet))
            slots = by_robot.get(robot)
            if slots is None:
                slots = by_robot[robot] = []
            slots.append(len(stepped))
            stepped.append((tick, out, held))
        # the k-th logged output of a kind for a robot belongs to that robot's k-th tick here
        logged: dict[int, dict[str, Any]] = {}
        used: dict[tuple[int, str], int] = {}
        for msg, name in outputs:
            k = used.get((msg.robot, name), 0)
            slots = by_robot.get(msg.robot, [])
            record = self._logged(msg, name, stepped[slots[k]][1] if k < len(slots) else None, reader)
            if record is not None and k < len(slots):
                used[(msg.robot, name)] = k + 1
                logged.setdefault(slots[k], {})[name] = record
        keep = self.robots
        truth_ball, truth_robots = world.truth_ball, world.truth_robots
        return world, [TickResult(tick=tick, outputs=out, truth_ball=truth_ball, truth_robots=truth_robots,
                                  images=held.images, their_ball=held.their_ball, their_motion=held.their_motion,
                                  **logged.get(i, {}))
                       for i, (tick, out, held) in enumerate(stepped) if keep is None or tick.robot in keep]

    @staticmethod
    def _logged(msg: LogMessage, name: str, out: Optional[Outputs], reader: LogReader) -> Optional[Any]:
        """A logged output's record. One the reader handed over undecoded (``deferred``) is
        the recomputed output itself when its bytes are that output's encoding, hold no null
        and the output is of the topic's type (so ``check`` finds it equal without a walk);
        otherwise it is decoded now, and one that fails counts in the read statistics and is
        not there, as if it had failed while read (counted later than a read failure would
        have been: its example may be listed after those of messages read after it)."""
        if msg.record is not None:
            return msg.record
        ours = getattr(out, _OUR_FIELDS[name]) if out is not None else None
        # bytes holding a null are decoded: a NaN of ours encodes as null too, and the log's
        # null in a number field is an invalid message, not an equal one
        if (ours is not None and b"null" not in msg.data and type(ours) is _TYPES[name]
                and encodes_as(ours, msg.data)):
            return ours
        return reader.decoded(msg)

    def _is_output(self, topic: str) -> bool:
        info = self._info(topic)
        return info is not None and info.kind == "output"

    def _route(self, topic: str) -> tuple[str, Optional[str]]:
        """What ``_process`` does with a topic's messages, decided once per topic: skip them,
        hold them as inputs (with their suffix), tick on them, keep them as logged outputs
        (with the TickResult field). A robot that is not stepped still counts as in the log:
        ``run`` adds every robot whose vision topic the reader saw."""
        info = self._info(topic)
        if info is None or info.kind == "logged":
            return _SKIP, None
        if not self._steps(info.robot) and info.kind != "truth":
            return _SKIP, None
        if info.suffix == "vision/ball":
            return _VISION, None
        if info.kind == "output":
            return _OUTPUT, _OUT_FIELDS[info.suffix]
        return _INPUT, info.suffix

    def _info(self, topic: str) -> Optional[tp.TopicInfo]:
        """``topics.parse``, once per topic name."""
        try:
            return self._infos[topic]
        except KeyError:
            info = self._infos[topic] = tp.parse(topic)
            return info

    def _reads(self, topic: str) -> bool:
        """The reader's channel filter when only some robots are stepped: their topics, the
        robot-less topics, and every robot's ground truth unless ``truth="own"``."""
        info = self._info(topic)
        return (info is None or info.robot is None or info.robot in self.robots
                or (info.kind == "truth" and self.truth == "all"))

    def _steps_all(self) -> bool:
        return self.robots is None or self.team == "recomputed"

    def _steps(self, robot: Optional[int]) -> bool:
        """Whether this robot's messages are stepped: all with --team recomputed (teammates'
        recomputed packets are needed), else only the selected robots."""
        return robot is None or self._steps_all() or robot in self.robots

    @staticmethod
    def _recomputed(packet: r.TeamPacket, history: dict[int, deque]) -> r.TeamPacket:
        """The sender's recomputed packet at or before the logged send time (else as logged)."""
        best = None
        for t, p in history.get(packet.sender, ()):
            if t <= packet.sent_ns:
                best = p
        if best is None:
            return packet
        return msgspec.structs.replace(best, sender=packet.sender, sent_ns=packet.sent_ns)

    # -- seeking ----------------------------------------------------------------------
    def nearest_checkpoint(self, time_ns: int) -> Optional[Checkpoint]:
        best = None
        for cp in self.checkpoints:
            if cp.time_ns < time_ns:
                best = cp
        return best

    def from_time(self, time_ns: int) -> Iterator[TickResult]:
        """Results from ``time_ns`` on, restarting at the nearest earlier checkpoint."""
        cp = self.nearest_checkpoint(time_ns)
        for res in self.run(start=cp, record_checkpoints=False):
            if res.time_ns >= time_ns:
                yield res


def replay_file(path: PathLike, step: StepFn, config: Any, **kw) -> list[TickResult]:
    """Every result of a (small) log, in a list. For notebooks and tests."""
    return list(Replayer(Path(path), step, config, **kw))
