"""Rebuilding robot ticks from a log's message stream (sample-and-hold).

The rule (docs/log-format.md): a robot's tick is defined by its ``/robot/N/vision/ball``
message; its inputs are that robot's latest message of each input topic whose log time is
at or before the vision message's, and the team packets (and robot detections) received
since its previous tick.
Messages are grouped by log time; within a group every input is applied before any tick is
built, so an input written after the vision message at the same log time still counts.
"""

from __future__ import annotations

from typing import Optional

import msgspec

from replay.core import records as r
from replay.core.tick import Tick

MAX_HELD_PACKETS = 64  # received packets held for one robot between its ticks (newest kept)
MAX_HELD_IMAGES = 8    # camera images held for one robot between its ticks (newest kept)
MAX_HELD_SIGHTINGS = 8  # robot-detection messages held for one robot between its ticks (newest kept)
# what a robot receives between its ticks, buffered until its next tick: Held field, bound,
# whether each is held with its log time (a packet carries its own sent time; robot detections
# are aged from their capture time, which is their log time)
_BUFFERED = {r.TeamPacket: ("team_rx", MAX_HELD_PACKETS, False), r.CameraImage: ("images", MAX_HELD_IMAGES, False),
             r.VisionRobots: ("robots_rx", MAX_HELD_SIGHTINGS, True)}

_HELD = {
    "odometry": "odometry", "head": "head", "pose": "pose", "motion": "motion", "info": "info",
    "penalty": "penalty", "their/ball": "their_ball", "their/motion": "their_motion",
}


class Held(msgspec.Struct, frozen=True):
    """One robot's held inputs between ticks (immutable: a checkpoint is a reference)."""

    odometry: Optional[r.Odometry] = None
    head: Optional[r.HeadAngles] = None
    pose: Optional[r.RobotPose] = None
    motion: Optional[r.MotionState] = None
    info: Optional[r.RobotInfo] = None
    penalty: Optional[r.PenaltyState] = None
    team_rx: tuple[r.TeamPacket, ...] = ()
    robots_rx: tuple[tuple[int, r.VisionRobots], ...] = ()   # (log time, robot detections) since its previous tick
    images: tuple[r.CameraImage, ...] = ()            # received since the robot's previous tick
    their_ball: Optional[r.TheirBall] = None          # the robot's own software's outputs
    their_motion: Optional[r.TheirMotion] = None


class HeldWorld(msgspec.Struct, frozen=True):
    """Everything sample-and-held across robots: per-robot inputs, game state, truth."""

    robots: dict[int, Held] = msgspec.field(default_factory=dict)
    game: Optional[r.GameState] = None
    truth_ball: Optional[r.TruthBall] = None
    truth_robots: dict[int, r.TruthRobot] = msgspec.field(default_factory=dict)

    def apply(self, suffix: str, robot: Optional[int], record: r.Record, time_ns: int) -> "HeldWorld":
        """The world after one input, game or truth message at log time ``time_ns`` (a new
        object; self unchanged)."""
        return self.apply_all([(suffix, robot, record)], time_ns)

    def apply_all(self, items: list[tuple[str, Optional[int], r.Record]], time_ns: int) -> "HeldWorld":
        """The world after a group of messages, all at log time ``time_ns``, in order (one copy
        for the whole group)."""
        if not items:
            return self
        game, truth_ball = self.game, self.truth_ball
        truth_robots = None
        changed: dict[int, dict] = {}
        held_fields = _HELD
        for suffix, robot, record in items:
            name = held_fields.get(suffix)          # most messages: a sampled-and-held input
            if name is None or robot is None:
                kind = type(record)               # decoded records are of their exact type
                if kind in _BUFFERED:
                    if robot is None:
                        continue
                elif kind is r.TruthRobot:
                    if robot is not None:
                        truth_robots = dict(self.truth_robots) if truth_robots is None else truth_robots
                        truth_robots[robot] = record
                    continue
                else:
                    if kind is r.GameState:
                        game = record
                    elif kind is r.TruthBall:
                        truth_ball = record
                    continue
            fields = changed.get(robot)
            if fields is None:
                fields = changed[robot] = {}
            if name is not None:
                fields[name] = record
            else:
                buf, bound, timed = _BUFFERED[type(record)]
                held_buf = fields.get(buf)
                if held_buf is None:
                    held_buf = getattr(self.robots.get(robot, Held()), buf)
                # a robot that never ticks must not accumulate them without bound
                fields[buf] = (held_buf + ((time_ns, record) if timed else record,))[-bound:]
        robots = self.robots
        if changed:
            robots = dict(self.robots)
            for robot, fields in changed.items():                # each holds at least one field
                robots[robot] = msgspec.structs.replace(robots.get(robot, Held()), **fields)
        return HeldWorld(robots=robots, game=game, truth_ball=truth_ball,
                         truth_robots=self.truth_robots if truth_robots is None else truth_robots)

    def tick(self, robot: int, vision: r.VisionBall, time_ns: int) -> tuple["HeldWorld", Tick, Held]:
        """Build robot's tick and clear its received-packet and image buffers; also return
        what was held for it (images, the robot's own software's outputs) for the sinks."""
        held = self.robots.get(robot, Held())
        tick = Tick(robot=robot, frame=vision.frame, time_ns=time_ns, vision=vision,
                    odometry=held.odometry, head=held.head, pose=held.pose, motion=held.motion,
                    info=held.info, game=self.game, penalty=held.penalty, team_rx=held.team_rx,
                    robots_rx=held.robots_rx)
        if held.team_rx or held.images or held.robots_rx:
            cleared = msgspec.structs.replace(held, team_rx=(), images=(), robots_rx=())
            return msgspec.structs.replace(self, robots={**self.robots, robot: cleared}), tick, held
        return self, tick, held
