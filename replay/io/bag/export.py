"""Exporting an offnao log as rosbag2 bags, one per robot, in a team's native format: the
inverse of ``convert.py`` (docs/bags.md, "Export").

    paths = export_bags("match.mcap", "bags/", storage="mcap", profile="runswift-2025")

Each robot ``N`` of the log becomes the bag directory ``OUT/robotN`` (metadata.yaml and a
``.db3`` or ``.mcap``), holding what that robot would have recorded, every message at its
log time (the bag's receive time; header stamps are the same time):

* vision: ``/vision/VBalls`` for each *seen* detection only (unseen frames are not
  published; the importer synthesises them again), the ball in the profile's coordinates
  (Cartesian robot-frame mm, or polar), ``header.frame_id`` naming the camera, confidence
  255, the pixel circle (0 when the log has none; the radius rounded to whole pixels).
* odometry, head angles, pose: cumulative odometry (float32), the head yaw and pitch (by
  name, or at their indices), the pose in the profile's unit (metres) with a quaternion
  about z and no covariance.
* game: the GameController packet at every ``/game`` record, every penalty or role change
  of a robot, when the bag starts and at 2 Hz: state, phase, secondary time (whole seconds),
  each of the team's players' penalty (whole seconds left), and the goalkeeper (the player
  whose ``info`` role is goalie; another role is not carried). The opponents' entry has
  another team number and no players.
* team: each received packet, wrapping ``BehavioursRobotInfo``: the ball, its variance as
  their filter's confidence (the profile's ``sd = sd_at_full * full / confidence``
  inverted, at most ``confidence_full``), the sender's last pose, whole-second timestamp.
* robot info at 1 Hz; the motion command from the stance (the inverse of ``[motion]``,
  preferring a command whose ``[actions]`` entry is the stance and, for the goalie, the
  ``goalie_`` commands), or the logged ``their/motion`` command where there is one; the
  robot's ball (``/robot/N/ball``, or a logged ``their/ball``) as their filter's estimate,
  in the field frame, with the same confidence rule.

A stance the profile has no command for is not written (counted in ``lost``). A bag is
written in a hidden temporary directory inside ``OUT`` and renamed into place when every
bag is complete; a failure removes it and leaves ``OUT`` as it was. An existing bag of the
same name is replaced; anything else in the way is an error.
"""

from __future__ import annotations

import math
import os
import secrets
import shutil
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer

from replay.core import records as r
from replay.core import topics as tp
from replay.core.errors import ConfigError, LogError
from replay.io.bag.convert import PENALTIES, PHASES, STATES
from replay.io.bag.messages import default_message, header_message, make_message, time_message
from replay.io.bag.obstacles import obstacle_features
from replay.io.bag.profile import Profile, confidence_of, load_profile, motion_commands
from replay.io.bag.types import base_typestore
from replay.io.formats import bag_kind
from replay.io.reader import LogReader, read_metadata

STORAGES = {"sqlite3": StoragePlugin.SQLITE3, "mcap": StoragePlugin.MCAP}
GC_PERIOD_NS = 500_000_000           # the GameController sends 2 packets a second
INFO_PERIOD_NS = 1_000_000_000       # /robot_info: 1 Hz
PLAYERS = 20                         # CommsTeamInfo.players[20]
PLAYERS_PER_TEAM = 7
GOALIE_ROLE, ATTACKER_ROLE = 4, 1    # BehavioursRobotInfo.player_role
DEFAULT_TYPES = {
    "vision_ball": "runswift_interfaces/msg/VisionBalls",
    "odometry": "runswift_interfaces/msg/MotionOdometry",
    "joints": "sensor_msgs/msg/JointState",
    "pose": "geometry_msgs/msg/PoseStamped",
    "game": "runswift_interfaces/msg/CommsRCGCD",
    "team": "runswift_interfaces/msg/CommsRCGCRRD",
    "robot_info": "runswift_interfaces/msg/CommsRobotPlayerInfo",
    "motion": "runswift_interfaces/msg/MotionCommand",
    "their_ball": "runswift_interfaces/msg/SeBallsAbsolute",
    "robots": "runswift_interfaces/msg/VisionObstacles",
}
_STATE_CODE = {v: k for k, v in STATES.items()}
_PHASE_CODE = {v: k for k, v in PHASES.items()}
_PENALTY_CODE = {v: k for k, v in PENALTIES.items()}


def bag_name(player: int) -> str:
    return f"robot{player}"


def _clamp_int(v: Optional[float], lo: int, hi: int) -> int:
    if v is None or not math.isfinite(v):
        return 0
    return int(min(max(round(v), lo), hi))


# ------------------------------------------------------------------ one robot's bag


@dataclass
class RobotExport:
    """What was written for one robot."""

    player: int
    path: Path
    counts: Counter = field(default_factory=Counter)       # topic -> messages
    lost: Counter = field(default_factory=Counter)         # what the format could not carry

    def line(self) -> str:
        total = sum(self.counts.values())
        parts = ", ".join(f"{n} {t}" for t, n in sorted(self.counts.items()))
        lost = ("; not written: " + ", ".join(f"{n} {w}" for w, n in sorted(self.lost.items()))) if self.lost else ""
        return f"robot {self.player}: {total} messages ({parts}){lost}"


class _Bag:
    def __init__(self, path: Path, player: int, storage: StoragePlugin, ts: Any, profile: Profile,
                 custom: dict[str, str]) -> None:
        self.player, self.ts, self.p = player, ts, profile
        self.out = RobotExport(player, path)
        self.writer = Writer(path, version=9, storage_plugin=storage)
        for k, v in custom.items():
            self.writer.set_custom_data(k, v)
        self.writer.open()
        self.conns: dict[str, Any] = {}
        self.next_gc = self.next_info = None
        self.pose: Optional[r.RobotPose] = None
        self.head: Optional[r.HeadAngles] = None
        self.has_their_motion = self.has_their_ball = False
        self.last_action: Optional[str] = None

    def msgtype(self, name: str) -> str:
        return getattr(self.p.types, name) or DEFAULT_TYPES[name]

    def write(self, name: str, t_ns: int, msg: Any) -> None:
        topic = getattr(self.p.topics, name)
        if not topic:
            self.out.lost[f"{name} (no topic in the profile)"] += 1
            return
        typ = self.msgtype(name)
        conn = self.conns.get(name)
        if conn is None:
            conn = self.conns[name] = self.writer.add_connection(topic, typ, typestore=self.ts)
        self.writer.write(conn, int(t_ns), self.ts.serialize_cdr(msg, typ))
        self.out.counts[topic] += 1

    def close(self) -> None:
        self.writer.close()


# ------------------------------------------------------------------ the export


class BagExport:
    """Exports one offnao log; ``run()`` returns a ``RobotExport`` per robot, in player order."""

    def __init__(self, log: str | os.PathLike, out_dir: str | os.PathLike, *, storage: str = "sqlite3",
                 profile: str = "runswift-2025") -> None:
        if storage not in STORAGES:
            raise ConfigError(f"unknown bag storage {storage!r} (known: {', '.join(STORAGES)})")
        self.log, self.out_dir = str(log), Path(out_dir)
        self.storage = STORAGES[storage]
        self.storage_name = storage
        self.p = load_profile(profile)
        self.ts = base_typestore()
        self.bags: dict[int, _Bag] = {}
        self.game: Optional[r.GameState] = None
        self.infos: dict[int, r.RobotInfo] = {}
        self.penalties: dict[int, r.PenaltyState] = {}
        self.poses: dict[int, r.RobotPose] = {}
        self.packet_number = 0
        self.inverse_cameras = {cam: frame_id for frame_id, cam in reversed(list(self.p.vision.cameras.items()))}
        self.commands = {g: motion_commands(self.p, g) for g in (False, True)}

    # -- the pass -----------------------------------------------------------------------
    def run(self) -> list[RobotExport]:
        reader = LogReader(self.log)
        meta = read_metadata(self.log).get("offnao", {})
        self.custom = {"offnao.source_log": os.path.abspath(self.log), "offnao.profile": self.p.name}
        if meta.get("field"):
            self.custom["offnao.field"] = meta["field"]
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.tmp = self.out_dir / f".offnao-export-{os.getpid()}-{secrets.token_hex(4)}.tmp"
        self.tmp.mkdir()
        try:
            group: list = []
            for m in reader:
                if m.status != "ok":
                    continue
                if group and m.log_time_ns != group[0].log_time_ns:
                    self._group(group)
                    group = []
                group.append(m)
            if group:
                self._group(group)
            for bag in self.bags.values():
                bag.close()
            return self._commit()
        except BaseException:
            for bag in self.bags.values():
                try:
                    bag.close()
                except Exception:  # noqa: BLE001 - it is being thrown away
                    pass
            shutil.rmtree(self.tmp, ignore_errors=True)
            raise

    def _commit(self) -> list[RobotExport]:
        outs = [self.bags[n].out for n in sorted(self.bags)]
        targets = [(self.tmp / bag_name(o.player), self.out_dir / bag_name(o.player)) for o in outs]
        for _, target in targets:
            if (target.exists() or target.is_symlink()) and bag_kind(target) != "directory":
                raise LogError(f"{target}: exists and is not a bag; not replaced")
        for (src, target), o in zip(targets, outs):
            if target.exists():
                shutil.move(str(target), str(self.tmp / f"old-{target.name}"))
            os.replace(src, target)
            o.path = target
        shutil.rmtree(self.tmp, ignore_errors=True)
        return outs

    def _bag(self, player: int) -> _Bag:
        bag = self.bags.get(player)
        if bag is None:
            bag = self.bags[player] = _Bag(self.tmp / bag_name(player), player, self.storage, self.ts, self.p,
                                           {**self.custom, "offnao.player": str(player)})
        return bag

    def _group(self, group: list) -> None:
        t = group[0].log_time_ns
        gc_news = False
        for m in group:                      # what every bag's GameController packet says
            if m.topic == tp.GAME:
                self.game, gc_news = m.record, True
            elif m.robot is not None:
                suffix = tp.parse(m.topic).suffix
                if suffix == "info":
                    self.infos[m.robot] = m.record
                    gc_news = True
                elif suffix == "penalty":
                    self.penalties[m.robot] = m.record
                    gc_news = True
        robots: dict[int, list] = {}
        for m in group:
            if m.robot is not None and tp.parse(m.topic).kind in ("input", "their", "output"):
                robots.setdefault(m.robot, []).append(m)
        opened = [n for n in robots if n not in self.bags]
        for n in sorted(robots):
            self._bag(n)
        for n in sorted(self.bags):
            bag = self.bags[n]
            if n in opened or bag.next_info is None or t >= bag.next_info:
                self._robot_info(bag, t)
            if gc_news or n in opened or bag.next_gc is None or t >= bag.next_gc:
                self._gc(bag, t)
        for n in sorted(robots):
            self._robot(self.bags[n], t, robots[n])

    # -- per robot ------------------------------------------------------------------------
    def _robot(self, bag: _Bag, t: int, msgs: list) -> None:
        by = {tp.parse(m.topic).suffix: m.record for m in msgs}
        if "their/motion" in by:
            bag.has_their_motion = True
        if "their/ball" in by:
            bag.has_their_ball = True
        for m in msgs:
            suffix, rec = tp.parse(m.topic).suffix, m.record
            if suffix == "vision/ball":
                self._vision(bag, t, rec)
            elif suffix == "odometry":
                bag.write("odometry", t, make_message(self.ts, bag.msgtype("odometry"), header=header_message(self.ts, t),
                                                      forward=rec.forward_mm, left=rec.left_mm, turn=rec.turn_rad))
            elif suffix == "head":
                bag.head = rec
                self._joints(bag, t, rec)
            elif suffix == "pose":
                bag.pose = self.poses[bag.player] = rec
                self._pose(bag, t, rec)
            elif suffix == "team/rx":
                self._team(bag, t, rec)
            elif suffix == "vision/robots":         # every message, an empty one too (docs/bags-roundtrip.md)
                frame_id = next(iter(self.inverse_cameras.values()), "")
                bag.write("robots", t, make_message(self.ts, bag.msgtype("robots"), header=header_message(
                    self.ts, t, frame_id), obstacles=obstacle_features(self.ts, rec, self.p.robots.scale_to_mm)))
            elif suffix == "motion" and not bag.has_their_motion:
                goalie = self._goalkeeper(self._team_of(bag.player)) == bag.player
                a = self.commands[goalie].get(rec.stance)
                if a is None:
                    bag.out.lost[f"motion stance {rec.stance} (no command in the profile)"] += 1
                else:
                    self._motion(bag, t, a)
            elif suffix == "their/motion":
                self._motion(bag, t, rec.action_type)
            elif suffix == "ball" and not bag.has_their_ball:
                self._ball(bag, t, rec)
            elif suffix == "their/ball":
                self._their_ball(bag, t, rec.x_mm, rec.y_mm, rec.vx_mm_s, rec.vy_mm_s, rec.confidence)
            elif suffix in ("camera/top", "camera/bottom"):
                bag.out.lost["camera images (not exported)"] += 1

    def _vision(self, bag: _Bag, t: int, v: r.VisionBall) -> None:
        if not v.seen or v.distance_mm is None or v.heading_rad is None:
            return                                           # unseen frames are not published
        d, h = float(v.distance_mm), float(v.heading_rad)
        x, y = (d, h) if self.p.vision.coordinates == "polar" else (d * math.cos(h), d * math.sin(h))
        ts = self.ts
        feature = make_message(ts, "runswift_interfaces/msg/VisionBallFeature",
                               ball_coordinates=make_message(ts, "geometry_msgs/msg/Point", x=x, y=y, z=0.0),
                               ball_pixel_coordinates=make_message(ts, "vision_msgs/msg/Point2D", x=float(v.pixel_x or 0.0),
                                                                   y=float(v.pixel_y or 0.0)),
                               pixel_radius=_clamp_int(v.pixel_radius, 0, 65535), confidence_score=255)
        frame_id = self.inverse_cameras.get(v.camera or "top", next(iter(self.inverse_cameras.values()), ""))
        bag.write("vision_ball", t, make_message(ts, bag.msgtype("vision_ball"), header=header_message(ts, t, frame_id),
                                                 ball_features=[feature]))

    def _joints(self, bag: _Bag, t: int, h: r.HeadAngles) -> None:
        j, typ = self.p.joints, bag.msgtype("joints")
        names = [f for f, _ in self.ts.fielddefs[typ][1]]
        if "position" in names:              # sensor_msgs/JointState: by name
            msg = make_message(self.ts, typ, header=header_message(self.ts, t), name=[j.head_yaw, j.head_pitch],
                               position=np.array([h.yaw_rad, h.pitch_rad], dtype=np.float64))
        else:                                # a fixed array (the .bbd2 JointPositions): by index
            msg = default_message(self.ts, typ)
            msg.positions[j.head_yaw_index] = h.yaw_rad
            msg.positions[j.head_pitch_index] = h.pitch_rad
        bag.write("joints", t, msg)

    def _pose(self, bag: _Bag, t: int, p: r.RobotPose) -> None:
        ts, k = self.ts, self.p.pose.scale_to_mm
        half = 0.5 * p.theta_rad
        pose = make_message(ts, "geometry_msgs/msg/Pose",
                            position=make_message(ts, "geometry_msgs/msg/Point", x=p.x_mm / k, y=p.y_mm / k, z=0.0),
                            orientation=make_message(ts, "geometry_msgs/msg/Quaternion", x=0.0, y=0.0, z=math.sin(half),
                                                     w=math.cos(half)))
        bag.write("pose", t, make_message(ts, bag.msgtype("pose"), header=header_message(ts, t, "field"), pose=pose))

    def _team(self, bag: _Bag, t: int, p: r.TeamPacket) -> None:
        ts = self.ts
        sender = self.poses.get(p.sender)
        heading = (sender.theta_rad % (2.0 * math.pi)) if sender is not None else 0.0
        # the position the packet carries (where the sender was when it sent), else its last logged
        # pose, else NaN: not a place (0, 0 is the centre mark), and imported back as no position
        px = p.sender_x_mm if p.sender_x_mm is not None else (sender.x_mm if sender else math.nan)
        py = p.sender_y_mm if p.sender_y_mm is not None else (sender.y_mm if sender else math.nan)
        info = make_message(ts, "runswift_interfaces/msg/BehavioursRobotInfo", player_number=p.sender,
                            robot_pos_x=px, robot_pos_y=py,
                            heading=heading, ball_pos_x=p.ball_x_mm, ball_pos_y=p.ball_y_mm,
                            confidence=confidence_of(p.ball_var_mm2, self.p),
                            timestamp=make_message(ts, "builtin_interfaces/msg/Time", sec=int(p.sent_ns // 1_000_000_000),
                                                   nanosec=0),
                            player_role=GOALIE_ROLE if self._goalkeeper(self._team_of(bag.player)) == p.sender else ATTACKER_ROLE)
        bag.write("team", t, make_message(ts, bag.msgtype("team"), behaviours_info=info))

    def _motion(self, bag: _Bag, t: int, action_type: str) -> None:
        ts = self.ts
        head = bag.head
        msg = make_message(ts, bag.msgtype("motion"), stamp=time_message(ts, t),
                           body_command=make_message(ts, "runswift_interfaces/msg/BodyCommand", action_type=action_type),
                           head_command=make_message(ts, "runswift_interfaces/msg/HeadCommand",
                                                     yaw=head.yaw_rad if head else 0.0, pitch=head.pitch_rad if head else 0.0))
        bag.write("motion", t, msg)

    def _ball(self, bag: _Bag, t: int, b: r.BallEstimate) -> None:
        if not b.valid:
            self._their_ball(bag, t, None, None, None, None, None)
            return
        th = bag.pose.theta_rad if bag.pose is not None else 0.0
        c, s = math.cos(th), math.sin(th)
        vx, vy = c * b.vx_mm_s - s * b.vy_mm_s, s * b.vx_mm_s + c * b.vy_mm_s
        var = 0.5 * (float(b.cov[0][0]) + float(b.cov[1][1]))
        self._their_ball(bag, t, b.field_x_mm, b.field_y_mm, vx, vy, confidence_of(var, self.p))

    def _their_ball(self, bag: _Bag, t: int, x: Optional[float], y: Optional[float], vx: Optional[float],
                    vy: Optional[float], conf: Optional[float]) -> None:
        ts = self.ts
        balls = [] if x is None else [make_message(ts, "runswift_interfaces/msg/SeBall", pos_x=x, pos_y=y, vel_x=vx,
                                                   vel_y=vy, confidence=conf)]
        bag.write("their_ball", t, make_message(ts, bag.msgtype("their_ball"), header=header_message(ts, t, "field"),
                                                balls_absolute=balls))

    # -- identity and the GameController --------------------------------------------------------
    def _team_of(self, player: int) -> int:
        info = self.infos.get(player)
        return info.team if info is not None else 0

    def _goalkeeper(self, team: int) -> int:
        keepers = sorted(n for n, i in self.infos.items() if i.team == team and i.role == "goalie")
        return keepers[0] if keepers else 0

    def _robot_info(self, bag: _Bag, t: int) -> None:
        team = self._team_of(bag.player)
        mates = sorted(n for n, i in self.infos.items() if i.team == team)[:7]
        current = np.zeros(7, dtype=np.uint8)
        current[:len(mates)] = [_clamp_int(n, 0, 255) for n in mates]
        msg = make_message(self.ts, bag.msgtype("robot_info"), player_number=_clamp_int(bag.player, 0, 255),
                           team_number=_clamp_int(team, 0, 255), dynamic_player_number=_clamp_int(bag.player, 0, 255),
                           current_players=current)
        bag.write("robot_info", t, msg)
        bag.next_info = t + INFO_PERIOD_NS

    def _gc(self, bag: _Bag, t: int) -> None:
        ts, g = self.ts, self.game
        team = self._team_of(bag.player)
        players = []
        for n in range(1, PLAYERS + 1):
            pen = self.penalties.get(n) if self._team_of(n) == team else None
            code, secs = 0, 0
            if pen is not None and pen.penalised:
                code = _PENALTY_CODE.get(pen.reason)
                if code is None or code == 0:
                    rest = pen.reason.removeprefix("penalty_")
                    code = int(rest) if rest.isdigit() and 0 < int(rest) < 256 else 15
                    if n == bag.player:
                        bag.out.lost[f"penalty reason {pen.reason!r} (sent as {PENALTIES.get(code, code)})"] += 1
                secs = _clamp_int(pen.secs_remaining, 0, 255)
            players.append(make_message(ts, "runswift_interfaces/msg/CommsRobotInfo", penalty=code, secs_till_unpenalised=secs))
        ours = make_message(ts, "runswift_interfaces/msg/CommsTeamInfo", team_number=_clamp_int(team, 0, 255),
                            goalkeeper=_clamp_int(self._goalkeeper(team), 0, 255), players=players)
        theirs = make_message(ts, "runswift_interfaces/msg/CommsTeamInfo", team_number=(team + 1) % 256, goalkeeper=1)
        state = _STATE_CODE.get(g.state, 0) if g is not None else 0
        phase = _PHASE_CODE.get(g.phase, 0) if g is not None else 0
        secondary = g.secondary_time_s if g is not None else None
        msg = make_message(ts, bag.msgtype("game"), packet_number=self.packet_number % 256,
                           players_per_team=PLAYERS_PER_TEAM, game_phase=phase, state=state, first_half=1,
                           secondary_time=_clamp_int(secondary, -32768, 32767), teams=[ours, theirs])
        self.packet_number += 1
        bag.write("game", t, msg)
        bag.next_gc = t + GC_PERIOD_NS


def export_bags(log: str | os.PathLike, out_dir: str | os.PathLike, storage: str = "sqlite3",
                profile: str = "runswift-2025") -> list[Path]:
    """Write one rosbag2 bag per robot of the offnao log ``log`` into ``out_dir``
    (``out_dir/robotN``), in ``storage`` ("sqlite3" or "mcap"), as ``profile``'s robots record
    them. Returns the bags' paths, in player order."""
    return [o.path for o in BagExport(log, out_dir, storage=storage, profile=profile).run()]
