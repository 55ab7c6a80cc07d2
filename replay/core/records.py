"""The offnao log records, format version 1 (docs/log-format.md).

One definition per message, shared by the reader, the writer, the simulator, the
pipeline and the renderers. Units: millimetres, radians, seconds, mm/s. Field frame:
origin at the centre spot, x towards the opponent goal, y left. Robot frame: x forward,
y left, angles counter-clockwise positive.

Every record is a frozen ``msgspec.Struct``; the JSON Schema shipped for each is
generated from it (``replay.schemas``). Decoding ignores extra fields and rejects a
missing or mistyped required field.
"""

from __future__ import annotations

from typing import Annotated, Literal, Optional

import msgspec

# Every integer a log carries fits in 64 bits signed, as MCAP's and Rerun's times do: a larger
# one makes the message invalid (counted and reported), not an overflow in a sink.
Int64 = Annotated[int, msgspec.Meta(ge=-(2 ** 63), le=2 ** 63 - 1)]

FORMAT_VERSION = "2"   # v2: the intercept point named by frame, penalties, images, logs of other teams' filters

Camera = Literal["top", "bottom"]
Stance = Literal[
    "stand", "walk", "sit", "tall", "squat", "dive_left", "dive_right", "fallen", "getup", "kick"
]
Role = Literal["goalie", "striker", "supporter", "defender"]
Game = Literal["initial", "ready", "set", "playing", "finished", "standby"]
Phase = Literal["normal", "penalty_shootout", "overtime", "timeout"]
Mode = Literal["moving", "stationary"]
Action = Literal[
    "stand", "walk", "sit", "tall", "squat", "dive_left", "dive_right",
    "kick_forward", "kick_side", "none",
]
HeadMode = Literal["track", "scan", "localise_scan", "fixed"]

Matrix = list[list[float]]


class Record(msgspec.Struct, frozen=True, kw_only=True, omit_defaults=False):
    """Base of every logged record."""


# ---------------------------------------------------------------- inputs


class VisionBall(Record, frozen=True):
    """One camera frame's ball detection; it defines the robot's tick."""

    frame: Int64
    seen: bool
    distance_mm: Optional[float] = None
    heading_rad: Optional[float] = None
    camera: Optional[Camera] = None
    # where the detection is in its camera's image (px, x right, y down), when the log says
    pixel_x: Optional[float] = None
    pixel_y: Optional[float] = None
    pixel_radius: Optional[float] = None


class RobotSighting(Record, frozen=True):
    """One robot seen in a camera frame (either team: the detector does not tell), where its
    feet meet the ground, robot frame."""

    distance_mm: float
    heading_rad: float


class VisionRobots(Record, frozen=True):
    """One camera image's robot detections (ours; rUNSWift publishes ``VisionObstacles``),
    ``robots`` empty when the image showed none. The log time is the image's capture time (in a
    log imported from a bag, as every bag message's: its receive time)."""

    robots: list[RobotSighting] = []


class Odometry(Record, frozen=True):
    """Cumulative odometry since the robot started (robot frame integrals)."""

    forward_mm: float
    left_mm: float
    turn_rad: float


class HeadAngles(Record, frozen=True):
    yaw_rad: float
    pitch_rad: float


class RobotPose(Record, frozen=True):
    """Localisation's field-frame pose and its 3x3 covariance (x, y, theta)."""

    x_mm: float
    y_mm: float
    theta_rad: float
    cov: Matrix

    def __post_init__(self) -> None:
        # decoding a log turns this into an invalid message (counted, reported), not a crash
        # or a silent 0 in the team ball's variance further on
        c = self.cov          # every row, written out: a generator here was ~1 us of every tick's read
        if len(c) != 3 or len(c[0]) != 3 or len(c[1]) != 3 or len(c[2]) != 3:
            raise ValueError(f"cov must be 3x3, not {len(self.cov)} rows of {[len(row) for row in self.cov][:4]}")


class MotionState(Record, frozen=True):
    stance: Stance


class TeamPacket(Record, frozen=True):
    """A teammate's broadcast ball, as received (field frame), and where the sender was (its
    own pose estimate when it sent: rUNSWift's ``robot_pos_x``/``robot_pos_y``; absent in logs
    from before it was recorded)."""

    sender: Int64
    ball_x_mm: float
    ball_y_mm: float
    ball_var_mm2: float
    sent_ns: Int64
    sender_x_mm: Optional[float] = None
    sender_y_mm: Optional[float] = None


class RobotInfo(Record, frozen=True):
    player: Int64
    team: Int64
    role: Role


class GameState(Record, frozen=True):
    state: Game
    phase: Phase = "normal"
    secondary_time_s: Optional[float] = None   # the GameController's secondary clock, if logged


class PenaltyState(Record, frozen=True):
    """The robot's own penalty, as the GameController reports it (an input: a penalised
    goalie stands still and repositions once it returns, §4.1.6)."""

    penalised: bool
    reason: str = "none"
    secs_remaining: Optional[float] = None


class CameraImage(Record, frozen=True):
    """One camera image, compressed (``encoding`` "jpeg"); the log time is its capture time."""

    camera: Camera
    width: Int64
    height: Int64
    encoding: str
    data: bytes


# ---------------------------------------------------------------- another team's outputs
# Logged by the robot's own software (e.g. rUNSWift's filter and motion), kept to compare
# with offnao's recomputed outputs: never an input of the pipeline.


class TheirBall(Record, frozen=True):
    """The robot's own ball filter's best hypothesis, field frame."""

    x_mm: float
    y_mm: float
    vx_mm_s: float
    vy_mm_s: float
    confidence: float
    hypotheses: Int64 = 1


class TheirMotion(Record, frozen=True):
    """The robot's own behaviour's motion command (``action_type``, e.g. goalie_dive_left),
    and the offnao action it corresponds to (None when there is none)."""

    action_type: str
    action: Optional[Action] = None


# ---------------------------------------------------------------- ground truth


class TruthBall(Record, frozen=True):
    x_mm: float
    y_mm: float
    vx_mm_s: float
    vy_mm_s: float


class TruthRobot(Record, frozen=True):
    x_mm: float
    y_mm: float
    theta_rad: float
    stance: Optional[Stance] = None
    team: Optional[Int64] = None  # 0 ours, 1 the opponents


# ---------------------------------------------------------------- outputs


class ModeEstimate(Record, frozen=True):
    """One filter mode's state vector and covariance, robot frame.

    moving: x = [x_mm, y_mm, vx_mm_s, vy_mm_s]; stationary: x = [x_mm, y_mm].
    """

    x: list[float]
    cov: Matrix


class BallEstimate(Record, frozen=True):
    frame: Int64
    mode: Mode
    weight: float
    x_mm: float
    y_mm: float
    vx_mm_s: float
    vy_mm_s: float
    cov: Matrix
    moving: ModeEstimate
    stationary: ModeEstimate
    seen: bool
    frames_since_seen: Int64
    field_x_mm: float
    field_y_mm: float
    valid: bool = True
    mode_probability: Optional[float] = None   # P(moving), for a filter that has one (the IMM)


class TeamBall(Record, frozen=True):
    frame: Int64
    x_mm: float
    y_mm: float
    var_mm2: float
    contributors: list[Int64]
    valid: bool = True


class WalkCommand(Record, frozen=True):
    """Robot-frame walk request: the relative offset to walk towards (the report's
    move_x, move_y of §4.1.2, and a turn). The walk engine moves towards it at its own
    maximum speeds; a new command each tick replaces the last."""

    forward_mm: float
    left_mm: float
    turn_rad: float


class HeadCommand(Record, frozen=True):
    mode: HeadMode
    camera: Camera = "top"
    yaw_rad: Optional[float] = None
    pitch_rad: Optional[float] = None


class GoalieDecision(Record, frozen=True):
    frame: Int64
    state: str
    action: Action
    reason: str
    head: HeadCommand
    walk: Optional[WalkCommand] = None
    target_x_mm: Optional[float] = None
    target_y_mm: Optional[float] = None
    target_theta_rad: Optional[float] = None
    region: Optional[str] = None
    # §4.1.4's crossing point, in the frame of the rule that computed it: the robot rule's
    # y on the robot's own line (x = 0), or the field rule's point on our goal line
    rel_intercept_y_mm: Optional[float] = None
    field_intercept_x_mm: Optional[float] = None
    field_intercept_y_mm: Optional[float] = None
    confirm_frames: Int64 = 0
    kick: Optional[str] = None
    # for the nearest block that did not happen, each condition of §4.1.4 with ✓/✗ (ours;
    # behaviour/whynot.py); "" when a block was taken or none was considered
    why_not: str = ""


INPUT_TYPES: tuple[type[Record], ...] = (
    VisionBall, Odometry, HeadAngles, RobotPose, MotionState, TeamPacket, RobotInfo, GameState,
    PenaltyState, CameraImage, VisionRobots,
)
TRUTH_TYPES: tuple[type[Record], ...] = (TruthBall, TruthRobot)
THEIR_TYPES: tuple[type[Record], ...] = (TheirBall, TheirMotion)
OUTPUT_TYPES: tuple[type[Record], ...] = (BallEstimate, TeamBall, GoalieDecision)
ALL_TYPES: tuple[type[Record], ...] = INPUT_TYPES + TRUTH_TYPES + THEIR_TYPES + OUTPUT_TYPES

SCHEMA_PREFIX = "offnao."
BY_SCHEMA_NAME: dict[str, type[Record]] = {SCHEMA_PREFIX + t.__name__: t for t in ALL_TYPES}


def schema_name(record_type: type[Record]) -> str:
    return SCHEMA_PREFIX + record_type.__name__
