"""The Tick: everything one robot's pipeline sees at one camera frame.

The simulator builds it online from the records it writes; the replayer rebuilds it from
a log (sample-and-hold of each input topic, at or before the vision message's log time).
The pipeline never knows which.
"""

from __future__ import annotations

from typing import Optional

import msgspec

from replay.core import records as r


class Tick(msgspec.Struct, frozen=True, kw_only=True):
    robot: int
    frame: int
    time_ns: int
    vision: r.VisionBall
    odometry: Optional[r.Odometry] = None
    head: Optional[r.HeadAngles] = None
    pose: Optional[r.RobotPose] = None
    motion: Optional[r.MotionState] = None
    info: Optional[r.RobotInfo] = None
    game: Optional[r.GameState] = None
    penalty: Optional[r.PenaltyState] = None
    team_rx: tuple[r.TeamPacket, ...] = ()  # packets received since the previous tick
    # robot detections received since the previous tick, each with its log time (its capture time)
    robots_rx: tuple[tuple[int, r.VisionRobots], ...] = ()

    @property
    def role(self) -> Optional[str]:
        return self.info.role if self.info else None
