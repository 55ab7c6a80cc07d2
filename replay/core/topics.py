"""Topic names of the offnao log format and the record type each carries."""

from __future__ import annotations

import functools
import re
from typing import NamedTuple, Optional

from replay.core import records as r

# per-robot suffix -> record type; N in /robot/N/<suffix> is the player number
ROBOT_TOPICS: dict[str, type[r.Record]] = {
    "vision/ball": r.VisionBall,
    "odometry": r.Odometry,
    "head": r.HeadAngles,
    "pose": r.RobotPose,
    "motion": r.MotionState,
    "team/rx": r.TeamPacket,
    "info": r.RobotInfo,
    "ball": r.BallEstimate,
    "team_ball": r.TeamBall,
    "behaviour": r.GoalieDecision,
}
INPUT_SUFFIXES = ("vision/ball", "odometry", "head", "pose", "motion", "team/rx", "info")
OUTPUT_SUFFIXES = ("ball", "team_ball", "behaviour")
GAME = "/game"
TRUTH_BALL = "/truth/ball"
LOGGED_PREFIX = "/logged"

_ROBOT_RE = re.compile(r"^/robot/(\d+)/(.+)$")
_TRUTH_ROBOT_RE = re.compile(r"^/truth/robot/(\d+)$")


class TopicInfo(NamedTuple):
    """What a topic name means: its record type, the robot (or None) and its kind."""

    record_type: type[r.Record]
    robot: Optional[int]
    kind: str  # "input", "output", "truth", "game"
    suffix: str


def robot_topic(robot: int, suffix: str) -> str:
    return f"/robot/{robot}/{suffix}"


def truth_robot_topic(robot: int) -> str:
    return f"/truth/robot/{robot}"


@functools.lru_cache(maxsize=4096)
def parse(topic: str) -> Optional[TopicInfo]:
    """Classify an offnao topic; None for a topic the format does not define."""
    if topic == GAME:
        return TopicInfo(r.GameState, None, "game", "game")
    if topic == TRUTH_BALL:
        return TopicInfo(r.TruthBall, None, "truth", "truth/ball")
    m = _TRUTH_ROBOT_RE.match(topic)
    if m:
        return TopicInfo(r.TruthRobot, int(m.group(1)), "truth", "truth/robot")
    m = _ROBOT_RE.match(topic)
    if m and m.group(2) in ROBOT_TOPICS:
        suffix = m.group(2)
        kind = "output" if suffix in OUTPUT_SUFFIXES else "input"
        return TopicInfo(ROBOT_TOPICS[suffix], int(m.group(1)), kind, suffix)
    if topic.startswith(LOGGED_PREFIX + "/"):
        inner = parse(topic[len(LOGGED_PREFIX):])
        if inner is not None:
            return TopicInfo(inner.record_type, inner.robot, "logged", inner.suffix)
    return None
