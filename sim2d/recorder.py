"""Writing the simulated log, and building each Tick from exactly what was written.

Per robot per camera frame, all at the frame's log time, in this order (docs/sim2d.md):
``/robot/N/info`` (at the start and on change), ``/robot/N/odometry``, ``/head``, ``/pose``,
``/motion``, every ``/robot/N/team/rx`` packet collected since the robot's previous tick,
``/robot/N/vision/robots`` (the frame's robot detections, every frame), and ``/robot/N/vision/ball`` last.
``/game`` is written before the robots' inputs at the start and when it changes. The Tick fed
to the pipeline is built from the *decoded* records (each record is JSON-encoded once, the
bytes are written and decoded again), so replay sees bit for bit
what the online pipeline saw. Outputs follow at the same log time, truth after them.
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional, Union

import msgspec

from replay.core import records as r
from replay.core import topics as tp
from replay.core.schemas import schema_bytes
from replay.core.tick import Tick
from replay.io.background import BackgroundLogWriter, BackgroundUnavailable
from replay.io.writer import LogWriter

_ENC = msgspec.json.Encoder()
_DECODERS: dict[type, msgspec.json.Decoder] = {}


def roundtrip(record: r.Record) -> tuple[r.Record, bytes]:
    """The record as a reader will decode it, and its bytes."""
    t = type(record)
    data = _ENC.encode(record)
    dec = _DECODERS.get(t)
    if dec is None:
        dec = _DECODERS[t] = msgspec.json.Decoder(t)
    return dec.decode(data), data


def _background_or_inline(path, metadata) -> Union[LogWriter, BackgroundLogWriter]:
    try:
        return BackgroundLogWriter(path, metadata=metadata)
    except BackgroundUnavailable:      # no second process to be had: in-process, the same log
        return LogWriter(path, metadata=metadata)


class Recorder:
    """``background=True`` writes the log in a second process (``replay.io.background``: the
    same bytes, the simulation and mcap's writer overlapping on two cores)."""

    def __init__(self, path: Union[str, Path], metadata: Optional[dict[str, str]] = None,
                 background: bool = False) -> None:
        self.writer: Union[LogWriter, BackgroundLogWriter] = LogWriter(path, metadata=metadata) \
            if not background else _background_or_inline(path, metadata)
        self.path = str(path)
        self._info: dict[int, r.RobotInfo] = {}
        self._game: Optional[r.GameState] = None
        self.game: Optional[r.GameState] = None
        self.messages = 0

    def write(self, topic: str, record: r.Record, t_ns: int) -> r.Record:
        rec, data = roundtrip(record)
        t = type(record)
        self.writer.write_raw(topic, r.schema_name(t), schema_bytes(t), data, t_ns)
        self.messages += 1
        return rec

    def set_game(self, game: r.GameState, t_ns: int) -> None:
        if game != self._game:
            self.game = self.write(tp.GAME, game, t_ns)  # type: ignore[assignment]
            self._game = game

    def robot_tick(self, robot: int, frame: int, t_ns: int, *, info: r.RobotInfo,
                   odometry: r.Odometry, head: r.HeadAngles, pose: r.RobotPose,
                   motion: r.MotionState, team_rx: list[r.TeamPacket],
                   robots: r.VisionRobots, vision: r.VisionBall) -> Tick:
        w = self.write
        if self._info.get(robot) != info:
            self._info[robot] = w(tp.robot_topic(robot, "info"), info, t_ns)  # type: ignore[assignment]
        od = w(tp.robot_topic(robot, "odometry"), odometry, t_ns)
        hd = w(tp.robot_topic(robot, "head"), head, t_ns)
        ps = w(tp.robot_topic(robot, "pose"), pose, t_ns)
        mo = w(tp.robot_topic(robot, "motion"), motion, t_ns)
        rx = tuple(w(tp.robot_topic(robot, "team/rx"), p, t_ns) for p in team_rx)
        ro = ((t_ns, w(tp.robot_topic(robot, "vision/robots"), robots, t_ns)),)
        vi = w(tp.robot_topic(robot, "vision/ball"), vision, t_ns)
        return Tick(robot=robot, frame=frame, time_ns=t_ns, vision=vi, odometry=od, head=hd,
                    pose=ps, motion=mo, info=self._info[robot], game=self.game, team_rx=rx,  # type: ignore[arg-type]
                    robots_rx=ro)

    def outputs(self, robot: int, t_ns: int, outputs) -> None:
        """Write the pipeline's outputs exactly as produced."""
        self.write(tp.robot_topic(robot, "ball"), outputs.ball, t_ns)
        self.write(tp.robot_topic(robot, "team_ball"), outputs.team_ball, t_ns)
        if outputs.decision is not None:
            self.write(tp.robot_topic(robot, "behaviour"), outputs.decision, t_ns)

    def truth(self, t_ns: int, ball: r.TruthBall, robots: dict[int, r.TruthRobot]) -> None:
        self.write(tp.TRUTH_BALL, ball, t_ns)
        for n, rec in robots.items():
            self.write(tp.truth_robot_topic(n), rec, t_ns)

    def close(self) -> None:
        self.writer.close()

    def abort(self) -> None:
        """Throw the log away (a simulation that failed): the file at the path stays as it was."""
        self.writer.abort()

    def __enter__(self) -> "Recorder":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
