"""Topic names of the offnao log format and the record type each carries."""

from __future__ import annotations

import functools
import re
from typing import NamedTuple, Optional

from replay.core import records as r

# per-robot suffix -> record type; N in /robot/N/<suffix> is the player number
ROBOT_TOPICS: dict[str, type[r.Record]] = {
    "vision/ball": r.VisionBall,
    "vision/robots": r.VisionRobots,
    "odometry": r.Odometry,
    "head": r.HeadAngles,
    "pose": r.RobotPose,
    "motion": r.MotionState,
    "team/rx": r.TeamPacket,
    "info": r.RobotInfo,
    "penalty": r.PenaltyState,
    "camera/top": r.CameraImage,
    "camera/bottom": r.CameraImage,
    "their/ball": r.TheirBall,
    "their/motion": r.TheirMotion,
    "ball": r.BallEstimate,
    "team_ball": r.TeamBall,
    "behaviour": r.GoalieDecision,
}
INPUT_SUFFIXES = ("vision/ball", "odometry", "head", "pose", "motion", "team/rx", "info", "penalty",
                  "vision/robots")
IMAGE_SUFFIXES = ("camera/top", "camera/bottom")
THEIR_SUFFIXES = ("their/ball", "their/motion")   # the robot's own software's outputs, kept to compare
OUTPUT_SUFFIXES = ("ball", "team_ball", "behaviour")
GAME = "/game"
TRUTH_BALL = "/truth/ball"
LOGGED_PREFIX = "/logged"

# ASCII digits only, no leading zeros, nothing after the name (not even a newline): a topic
# names one robot in one way, or it is not an offnao topic
_NUMBER = r"(0|[1-9][0-9]{0,8})"
_ROBOT_RE = re.compile(rf"/robot/{_NUMBER}/([a-z_/]+)\Z")
_TRUTH_ROBOT_RE = re.compile(rf"/truth/robot/{_NUMBER}\Z")


class TopicInfo(NamedTuple):
    """What a topic name means: its record type, the robot (or None) and its kind."""

    record_type: type[r.Record]
    robot: Optional[int]
    kind: str  # "input", "image", "their", "output", "truth", "game" ("logged" under /logged)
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
        kind = ("output" if suffix in OUTPUT_SUFFIXES else "image" if suffix in IMAGE_SUFFIXES
                else "their" if suffix in THEIR_SUFFIXES else "input")
        return TopicInfo(ROBOT_TOPICS[suffix], int(m.group(1)), kind, suffix)
    if topic.startswith(LOGGED_PREFIX + "/"):
        inner = parse(topic[len(LOGGED_PREFIX):])
        if inner is not None:
            return TopicInfo(inner.record_type, inner.robot, "logged", inner.suffix)
    return None
