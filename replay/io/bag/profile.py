"""Bag import profiles: which topics a team's robot records and how offnao reads them.

A profile is a TOML file (``replay/io/bag/profiles/NAME.toml``, or any path), validated
into ``Profile`` (msgspec: a wrong type or an unknown key is an error naming it). A profile
may name a ``base`` profile; its tables are merged over the base's, key by key. The rules
each field drives are in docs/bags.md.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Annotated, Literal, Optional

import msgspec

from replay.core.errors import ConfigError
from replay.core.field import FIELDS

PROFILE_DIR = Path(__file__).with_name("profiles")
Stance = Literal["stand", "walk", "sit", "tall", "squat", "dive_left", "dive_right", "fallen", "getup", "kick"]
Action = Literal["stand", "walk", "sit", "tall", "squat", "dive_left", "dive_right", "kick_forward", "kick_side"]


class _Table(msgspec.Struct, forbid_unknown_fields=True, frozen=True):
    pass


class Topics(_Table, frozen=True):
    vision_ball: Optional[str] = None
    odometry: Optional[str] = None
    joints: Optional[str] = None
    pose: Optional[str] = None
    game: Optional[str] = None
    team: Optional[str] = None
    robot_info: Optional[str] = None
    motion: Optional[str] = None
    their_ball: Optional[str] = None
    robots: Optional[str] = None         # robot (obstacle) detections
    images: dict[str, str] = {}          # camera ("top"/"bottom") -> topic


class Types(_Table, frozen=True):
    vision_ball: Optional[str] = None
    odometry: Optional[str] = None
    joints: Optional[str] = None
    pose: Optional[str] = None
    game: Optional[str] = None
    team: Optional[str] = None
    robot_info: Optional[str] = None
    motion: Optional[str] = None
    their_ball: Optional[str] = None
    robots: Optional[str] = None
    images: Optional[str] = None


class Vision(_Table, frozen=True):
    coordinates: Literal["cartesian", "polar"] = "cartesian"
    min_confidence: float = 0.0
    cameras: dict[str, Literal["top", "bottom"]] = {}   # header.frame_id -> camera
    fps_per_camera: float = 15.0
    stamps: Literal["received", "header"] = "received"


class Robots(_Table, frozen=True):
    scale_to_mm: Annotated[float, msgspec.Meta(gt=0.0)] = 1.0   # the obstacles' ground points' unit


class Joints(_Table, frozen=True):
    head_yaw: str = "HeadYaw"
    head_pitch: str = "HeadPitch"
    head_yaw_index: int = 0
    head_pitch_index: int = 1
    stamps: Literal["received", "header"] = "received"


class Pose(_Table, frozen=True):
    scale_to_mm: Annotated[float, msgspec.Meta(gt=0.0)] = 1.0
    default_sd_mm: float = 200.0
    default_sd_rad: float = 0.1


class Odometry(_Table, frozen=True):
    reset_jump_mm: float = 300.0
    reset_turn_rad: float = 0.5


class Team(_Table, frozen=True):
    confidence_full: float = 200.0
    sd_at_full_mm: float = 250.0
    min_confidence: float = 1.0
    sent_time: Literal["received", "sender"] = "received"


class Profile(msgspec.Struct, forbid_unknown_fields=True, frozen=True):
    name: str
    description: str = ""
    base: Optional[str] = None
    field: str = "spl2011"
    topics: Topics = Topics()
    types: Types = Types()
    vision: Vision = Vision()
    joints: Joints = Joints()
    robots: Robots = Robots()
    pose: Pose = Pose()
    odometry: Odometry = Odometry()
    team: Team = Team()
    motion: dict[str, Stance] = {}       # action_type -> stance
    actions: dict[str, Action] = {}      # action_type -> offnao action

    def topic_types(self) -> dict[str, tuple[str, Optional[str]]]:
        """input name -> (topic, expected type), for every topic the profile reads."""
        out: dict[str, tuple[str, Optional[str]]] = {}
        for name in Topics.__struct_fields__:
            if name == "images":
                for cam, topic in self.topics.images.items():
                    out[f"images.{cam}"] = (topic, self.types.images)
                continue
            topic = getattr(self.topics, name)
            if topic:
                out[name] = (topic, getattr(self.types, name))
        return out


def available() -> list[str]:
    return sorted(p.stem for p in PROFILE_DIR.glob("*.toml"))


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def _read(name_or_path: str, seen: tuple[str, ...] = ()) -> dict:
    path = Path(name_or_path)
    if not path.suffix:
        path = PROFILE_DIR / f"{name_or_path}.toml"
        if not path.exists():
            raise ConfigError(f"unknown profile {name_or_path!r} (known: {', '.join(available())})")
    try:
        table = tomllib.loads(path.read_text())
    except OSError as e:
        raise ConfigError(f"{path}: cannot read ({e.strerror or e})") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise ConfigError(f"{path}: not valid TOML ({e})") from None
    base = table.get("base")
    if isinstance(base, str):
        if base in seen:
            raise ConfigError(f"{path}: profile {base!r} is its own base")
        parent = _read(base, seen + (base,))
        parent.pop("base", None)
        table = _merge(parent, table)
    return table


def load_profile(name_or_path: str) -> Profile:
    """A shipped profile by name (``runswift-2025``) or a TOML file's path."""
    table = _read(name_or_path)
    try:
        prof = msgspec.convert(table, Profile)
    except msgspec.ValidationError as e:
        raise ConfigError(f"profile {name_or_path!r}: {e}") from None
    if prof.field not in FIELDS:
        raise ConfigError(f"profile {name_or_path!r}: unknown field {prof.field!r} (known: {', '.join(FIELDS)})")
    return prof


class Match(msgspec.Struct, frozen=True):
    profile: str
    matches: bool
    present: list[str]
    missing: list[str]        # inputs whose topic is absent
    wrong_type: list[str]     # "name: topic has T, expected U"


def match(profile: Profile, topics: dict[str, str]) -> Match:
    """How a bag's topics (topic -> type) fit a profile. A profile matches when its odometry
    topic is there with its type (every tick needs it) and no present topic has the wrong type."""
    present, missing, wrong = [], [], []
    for name, (topic, want) in profile.topic_types().items():
        have = topics.get(topic)
        if have is None:
            missing.append(name)
        elif want is not None and have != want:
            wrong.append(f"{name}: {topic} has {have}, expected {want}")
        else:
            present.append(name)
    ok = "odometry" in present and not wrong
    return Match(profile.name, ok, present, missing, wrong)


def best_match(topics: dict[str, str]) -> tuple[Optional[Profile], list[Match]]:
    """The shipped profile that fits best (most inputs present), and every profile's fit."""
    fits = []
    for name in available():
        prof = load_profile(name)
        fits.append((prof, match(prof, topics)))
    good = [(len(m.present), p.name, p) for p, m in fits if m.matches]
    best = max(good, key=lambda g: (g[0], g[1]))[2] if good else None
    return best, [m for _, m in fits]


def confidence_of(var_mm2: float, profile: Profile) -> float:
    """Their filter's confidence for a variance: ``sd = sd_at_full * full / confidence``
    inverted, at most ``confidence_full`` (the weight's range); 0 for no usable variance."""
    tp_ = profile.team
    if not (isinstance(var_mm2, (int, float)) and math.isfinite(var_mm2) and var_mm2 > 0.0):
        return 0.0
    return min(tp_.confidence_full, tp_.sd_at_full_mm * tp_.confidence_full / math.sqrt(var_mm2))


def motion_commands(profile: Profile, goalie: bool) -> dict[str, str]:
    """stance -> the ``action_type`` to publish for it: the inverse of the profile's
    ``[motion]`` table. Among the commands of one stance: one whose ``[actions]`` entry is
    that stance first, then (for the goalie) a ``goalie_`` command, else the first listed."""
    best: dict[str, tuple[tuple[int, int, int], str]] = {}
    for i, (action_type, stance) in enumerate(profile.motion.items()):
        key = (profile.actions.get(action_type) == stance, action_type.startswith("goalie_") == goalie, -i)
        if stance not in best or key > best[stance][0]:
            best[stance] = (key, action_type)
    return {stance: a for stance, (_, a) in best.items()}
