"""One robot's bag read through a profile into offnao input records (docs/bags.md).

``RobotBag(source, profile, player=None)`` identifies the robot (``/robot_info``, the
GameController's goalkeeper), plans its ticks (``ticks.py``: one pass over the vision and
image topics) and then streams ``(time_ns, suffix, record)`` in receive-time order, the
ticks' ``vision/ball`` records merged in. Every conversion is a rule of the profile:

* VBalls: the most confident detection at or above ``vision.min_confidence`` (the others are
  dropped and counted); Cartesian robot-frame mm (or the .bbd2 variant's polar form) to
  distance and heading; the camera from ``header.frame_id``; the pixel circle kept.
* odometry: cumulative; a step back larger than ``odometry.reset_*`` (or to exactly 0) is the
  robot being stiffened again: a reset, counted, never motion. The log's odometry stays
  continuous across it.
* joints: head yaw and pitch by name, else by index.
* pose: metres and a quaternion to mm and a heading; the profile's default covariance (none
  is published).
* game: state, phase and secondary time; the robot's own penalty (a PenaltyState on change);
  its role from the team's goalkeeper number (without a GameController packet, player 1 is
  the goalie: the SPL's default).
* team: teammates' packets (the robot's own echo dropped); confidence to variance by
  ``sd = sd_at_full_mm * confidence_full / confidence``; the arrival time as sent time.
* their ball and motion: the robot's own filter's best hypothesis, its motion command; the
  motion command is also the MotionState (what motion is doing) through ``[motion]``.
* images: YUYV (or rgb8/bgr8/mono8) to JPEG, one CameraImage per frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Iterator, Optional

import cv2
import numpy as np

from replay.core import records as r
from replay.io.bag import ticks as tk
from replay.io.bag.obstacles import robots_seen
from replay.io.bag.profile import Profile
from replay.io.bag.source import BagSource, finite

JPEG_QUALITY = 80
PENALTIES = {0: "none", 1: "illegal_ball_contact", 2: "player_pushing", 3: "illegal_motion_in_set",
             4: "inactive_player", 5: "illegal_position", 6: "leaving_the_field", 7: "request_for_pickup",
             8: "local_game_stuck", 9: "illegal_position_in_set", 10: "player_stance",
             11: "illegal_motion_in_standby", 14: "substitute", 15: "manual"}
STATES = {0: "initial", 1: "ready", 2: "set", 3: "playing", 4: "finished", 5: "standby"}
PHASES = {0: "normal", 1: "penalty_shootout", 2: "overtime", 3: "timeout"}


def _stamp(msg: Any) -> Optional[int]:
    h = getattr(msg, "header", None)
    st = getattr(h, "stamp", None) if h is not None else getattr(msg, "stamp", None)
    if st is None:
        return None
    return int(st.sec) * 1_000_000_000 + int(st.nanosec)


def yaw_of(q: Any) -> float:
    """The heading of a quaternion's rotation about z."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


MAX_GAP_NS = 10_000_000_000   # (ours) a longer silence is not a recording: no ticks are synthesised in it


class CumulativeOdometry:
    """The odometry rule: readings are cumulative since motion started, and go back to 0 when
    the robot is stiffened again. A step back larger than the profile's ``reset_jump_mm`` or
    ``reset_turn_rad`` (or to exactly 0) is a reset: counted, never motion; the output stays
    continuous across it. Also measures the path walked and the turn, resets excluded."""

    def __init__(self, rule: Any) -> None:
        self.rule = rule
        self.last: Optional[tuple[float, float, float]] = None
        self.offset = (0.0, 0.0, 0.0)
        self.resets = 0
        self.distance_mm = 0.0
        self.turn_rad = 0.0

    def add(self, f: float, l: float, th: float) -> Optional[tuple[float, float, float]]:
        if not finite(f, l, th):
            return None
        if self.last is not None:
            pf, pl, pt = self.last
            df, dl, dt = f - pf, l - pl, th - pt
            back = (f, l, th) == (0.0, 0.0, 0.0) and self.last != (0.0, 0.0, 0.0)
            if back or math.hypot(df, dl) > self.rule.reset_jump_mm or abs(dt) > self.rule.reset_turn_rad:
                self.resets += 1
                o = self.offset
                self.offset = (o[0] + pf - f, o[1] + pl - l, o[2] + pt - th)
            else:
                self.distance_mm += math.hypot(df, dl)
                self.turn_rad += abs(dt)
        self.last = (f, l, th)
        o = self.offset
        return f + o[0], l + o[1], th + o[2]


@dataclass
class ImportStats:
    """What converting one robot's bag did; docs/bags.md says how to read it."""

    player: int = 0
    ticks: int = 0
    ball_ticks: int = 0                  # ticks with a ball seen
    synthetic_ticks: int = 0
    detections_dropped: int = 0          # below the confidence threshold
    odometry_resets: int = 0
    odometry_distance_mm: float = 0.0    # path length, resets excluded
    odometry_turn_rad: float = 0.0
    images: int = 0
    images_skipped: int = 0              # an encoding offnao cannot convert
    team_packets: int = 0
    own_echoes: int = 0
    robot_detections: int = 0            # robots in the obstacle messages, kept
    robots_dropped: int = 0              # obstacles without a usable position (not finite, or 0 mm)
    notes: list[str] = field(default_factory=list)


class RobotBag:
    def __init__(self, source: BagSource, profile: Profile, player: Optional[int] = None) -> None:
        self.src, self.p = source, profile
        self.stats = ImportStats()
        self.player, self.team, self.goalkeeper = self._identify(player)
        self.stats.player = self.player
        self.first_ns, self.last_ns = self._span()
        self._odo = CumulativeOdometry(profile.odometry)
        self._game_key = self._pen_key = self._motion_key = self._info_key = None

    # -- identity ---------------------------------------------------------------------
    def _first(self, topic: Optional[str]) -> Optional[Any]:
        if not topic or topic not in self.src.topics:
            return None
        for tpc, typ, _, data in self.src.messages([topic]):
            m = self.src.decode(tpc, typ, data)
            if m is not None:
                return m
        return None

    def _identify(self, player: Optional[int]) -> tuple[int, int, Optional[int]]:
        info = self._first(self.p.topics.robot_info)
        team = int(info.team_number) if info is not None else 0
        if player is None:
            if info is not None and int(info.player_number) > 0:
                player = int(info.player_number)
            else:
                player = 1
                self.stats.notes.append(f"no {self.p.topics.robot_info} message: player 1 assumed (use --player)")
        gc = self._first(self.p.topics.game)
        keeper = None
        if gc is not None:
            for t in gc.teams:
                if int(t.team_number) == team:
                    keeper = int(t.goalkeeper)
        return player, team, keeper

    def role(self) -> str:
        keeper = self.goalkeeper if self.goalkeeper is not None else 1
        return "goalie" if keeper == self.player else "striker"

    def _span(self) -> tuple[int, int]:
        """The bag's first and last receive times (its index: no pass over the data)."""
        try:
            rd = self.src.reader
            # sqlite stores signed stamps: a negative one is corrupt (skipped by the source)
            return max(0, int(rd.start_time)), max(0, int(rd.end_time)) - 1
        except Exception:  # noqa: BLE001 - an empty bag has no times
            return 0, -1

    def _input_topics(self) -> list[str]:
        return [t for t, _ in self.p.topic_types().values() if t in self.src.topics]

    # -- pass 1: the ticks ------------------------------------------------------------
    def _detection(self, t: int, msg: Any) -> tk.Detection:
        v = self.p.vision
        stamp = _stamp(msg) or t
        best = None
        for b in msg.ball_features:
            conf = float(b.confidence_score)
            if conf < v.min_confidence:
                self.stats.detections_dropped += 1
                continue
            if best is None or conf > float(best.confidence_score):
                best = b
        cam = v.cameras.get(msg.header.frame_id)
        if best is None:
            return tk.Detection(t, stamp, False, camera=cam)
        x, y = float(best.ball_coordinates.x), float(best.ball_coordinates.y)
        d, h = (x, y) if v.coordinates == "polar" else (math.hypot(x, y), math.atan2(y, x))
        if not (finite(d, h) and d > 0.0):
            return tk.Detection(t, stamp, False, camera=cam)
        px, radius = best.ball_pixel_coordinates, float(best.pixel_radius)
        if not (finite(float(px.x), float(px.y), radius) and radius > 0.0):   # no circle in the image
            return tk.Detection(t, stamp, True, d, h, cam)
        return tk.Detection(t, stamp, True, d, h, cam, float(px.x), float(px.y), radius)

    def plan(self) -> list[tk.Tick]:
        dets: list[tk.Detection] = []
        vt = self.p.topics.vision_ball
        if vt and vt in self.src.topics:
            for topic, typ, t, data in self.src.messages([vt]):
                m = self.src.decode(topic, typ, data)
                if m is not None:
                    dets.append(self._detection(t, m))
        else:
            self.stats.notes.append(f"no {vt} topic: no ball detections in the bag, every tick is unseen")
        frames = []
        for cam, topic in self.p.topics.images.items():
            if topic in self.src.topics:
                for tpc, typ, t, data in self.src.messages([topic]):
                    m = self.src.decode(tpc, typ, data)
                    if m is not None:
                        frames.append(tk.Frame(t, _stamp(m) or t, cam))
        if self.src.stats.truncated and self.src.last_read_ns >= 0:   # no frames past the cut
            self.last_ns = min(self.last_ns, self.src.last_read_ns)
        if frames:
            plan = tk.from_images(sorted(frames, key=lambda f: f.time_ns), dets)
        else:
            cams = max(1, len(set(self.p.vision.cameras.values())))
            period = 1e9 / (self.p.vision.fps_per_camera * cams)
            plan = []
            for a, b in self._recording_spans():
                plan += tk.synthesise([d for d in dets if a <= d.time_ns <= b], a, b, period)
        return plan

    def _recording_spans(self) -> list[tuple[int, int]]:
        """The stretches the robot was recording: its input messages with no gap over
        MAX_GAP_NS between them. No camera frame is synthesised inside a longer gap (a robot
        switched off, or one message with a stamp far from the rest), only noted."""
        times = sorted(t for _tp, _ty, t, _d in self.src.messages(self._input_topics())
                       if self.first_ns <= t <= self.last_ns)
        if not times:
            return [(self.first_ns, self.last_ns)]
        spans, start, gaps, longest = [], times[0], 0, 0
        for a, b in zip(times, times[1:]):
            if b - a > MAX_GAP_NS:
                spans.append((start, a))
                start, gaps, longest = b, gaps + 1, max(longest, b - a)
        spans.append((start, times[-1]))
        if gaps:
            self.stats.notes.append(f"{gaps} gap{'s' if gaps != 1 else ''} of more than {MAX_GAP_NS / 1e9:g} s "
                                    f"with no message (the longest "
                                    f"{longest / 1e9:.0f} s): no ticks synthesised in them")
        return spans

    # -- pass 2: everything, in time order --------------------------------------------
    def records(self) -> Iterator[tuple[int, str, r.Record]]:
        plan = self.plan()
        yield self.first_ns, "info", r.RobotInfo(player=self.player, team=self.team, role=self.role())
        topics = [t for t in self._input_topics() if t != self.p.topics.vision_ball]
        by_topic = {topic: name for name, (topic, _) in self.p.topic_types().items()}
        i = 0
        for topic, typ, t, data in self.src.messages(topics):
            while i < len(plan) and plan[i].time_ns < t:
                yield self._tick(plan[i])
                i += 1
            msg = self.src.decode(topic, typ, data)
            if msg is None:
                continue
            yield from self._convert(by_topic[topic], t, msg)
        while i < len(plan):
            yield self._tick(plan[i])
            i += 1

    def _tick(self, tick: tk.Tick) -> tuple[int, str, r.Record]:
        frame = self.stats.ticks
        self.stats.ticks += 1
        self.stats.synthetic_ticks += tick.synthetic
        d = tick.detection
        if d is not None and d.seen:
            self.stats.ball_ticks += 1
            rec = r.VisionBall(frame=frame, seen=True, distance_mm=d.distance_mm, heading_rad=d.heading_rad,
                               camera=d.camera, pixel_x=d.pixel_x, pixel_y=d.pixel_y, pixel_radius=d.pixel_radius)
        else:
            rec = r.VisionBall(frame=frame, seen=False, camera=tick.camera)
        return tick.time_ns, "vision/ball", rec

    def _convert(self, name: str, t: int, m: Any) -> Iterator[tuple[int, str, r.Record]]:
        if name == "odometry":
            rec = self._odometry(m)
            if rec is not None:
                yield t, "odometry", rec
        elif name == "joints":
            rec = self._head(m)
            if rec is not None:
                yield t, "head", rec
        elif name == "pose":
            rec = self._pose(m)
            if rec is not None:
                yield t, "pose", rec
        elif name == "game":
            yield from self._game(t, m)
        elif name == "team":
            rec = self._team(t, m)
            if rec is not None:
                yield t, "team/rx", rec
        elif name == "robot_info":
            key = (int(m.player_number), int(m.team_number))
            if key != self._info_key and self._info_key is not None and key[0] == self.player:
                if key[1] != self.team:             # another team number: its GameController entry
                    self.team, self.goalkeeper = key[1], None   # names the goalkeeper from now on
                yield t, "info", r.RobotInfo(player=self.player, team=self.team, role=self.role())
            self._info_key = key
        elif name == "motion":
            yield from self._motion(t, m)
        elif name == "their_ball":
            rec = self._their_ball(m)
            if rec is not None:
                yield t, "their/ball", rec
        elif name == "robots":
            rec, dropped = robots_seen(m, self.p.robots.scale_to_mm)
            self.stats.robots_dropped += dropped
            if rec is not None:
                self.stats.robot_detections += len(rec.robots)
                yield t, "vision/robots", rec
        elif name.startswith("images."):
            rec = self._image(name.split(".", 1)[1], m)
            if rec is not None:
                yield t, f"camera/{rec.camera}", rec

    def _odometry(self, m: Any) -> Optional[r.Odometry]:
        out = self._odo.add(float(m.forward), float(m.left), float(m.turn))
        s, o = self.stats, self._odo
        s.odometry_resets, s.odometry_distance_mm, s.odometry_turn_rad = o.resets, o.distance_mm, o.turn_rad
        return None if out is None else r.Odometry(forward_mm=out[0], left_mm=out[1], turn_rad=out[2])

    def _head(self, m: Any) -> Optional[r.HeadAngles]:
        j = self.p.joints
        pos = list(m.position) if hasattr(m, "position") else list(m.positions)
        names = list(getattr(m, "name", []) or [])
        iy = names.index(j.head_yaw) if j.head_yaw in names else j.head_yaw_index
        ip = names.index(j.head_pitch) if j.head_pitch in names else j.head_pitch_index
        if max(iy, ip) >= len(pos) or not finite(float(pos[iy]), float(pos[ip])):
            return None
        return r.HeadAngles(yaw_rad=float(pos[iy]), pitch_rad=float(pos[ip]))

    def _pose(self, m: Any) -> Optional[r.RobotPose]:
        k, pc = self.p.pose.scale_to_mm, self.p.pose
        x, y, th = float(m.pose.position.x) * k, float(m.pose.position.y) * k, yaw_of(m.pose.orientation)
        if not finite(x, y, th):
            return None
        v, vt = pc.default_sd_mm ** 2, pc.default_sd_rad ** 2
        return r.RobotPose(x_mm=x, y_mm=y, theta_rad=th, cov=[[v, 0.0, 0.0], [0.0, v, 0.0], [0.0, 0.0, vt]])

    def _game(self, t: int, m: Any) -> Iterator[tuple[int, str, r.Record]]:
        g = r.GameState(state=STATES.get(int(m.state), "initial"), phase=PHASES.get(int(m.game_phase), "normal"),
                        secondary_time_s=float(m.secondary_time))
        key = (g.state, g.phase)
        if key != self._game_key:                # the secondary clock alone is not news
            self._game_key = key
            yield t, "game", g
        for team in m.teams:
            if int(team.team_number) != self.team:
                continue
            if int(team.goalkeeper) != self.goalkeeper and int(team.goalkeeper) > 0:
                self.goalkeeper = int(team.goalkeeper)
                yield t, "info", r.RobotInfo(player=self.player, team=self.team, role=self.role())
            if 1 <= self.player <= len(team.players):
                p = team.players[self.player - 1]
                code = int(p.penalty)
                pen = r.PenaltyState(penalised=code != 0, reason=PENALTIES.get(code, f"penalty_{code}"),
                                     secs_remaining=float(p.secs_till_unpenalised) if code else None)
                if (pen.penalised, pen.reason) != self._pen_key:
                    self._pen_key = (pen.penalised, pen.reason)
                    yield t, "penalty", pen

    def _team(self, t: int, m: Any) -> Optional[r.TeamPacket]:
        b = m.behaviours_info
        sender = int(b.player_number)
        if sender == self.player:
            self.stats.own_echoes += 1
            return None
        tp = self.p.team
        conf = float(b.confidence)
        x, y = float(b.ball_pos_x), float(b.ball_pos_y)
        if not (finite(conf, x, y) and conf > tp.min_confidence):
            return None
        sd = tp.sd_at_full_mm * tp.confidence_full / conf
        sent = t if tp.sent_time == "received" else int(b.timestamp.sec) * 1_000_000_000 + int(b.timestamp.nanosec)
        self.stats.team_packets += 1
        px, py = float(b.robot_pos_x), float(b.robot_pos_y)
        at = (px, py) if finite(px, py) else (None, None)       # where the sender was (mm, field frame)
        return r.TeamPacket(sender=sender, ball_x_mm=x, ball_y_mm=y, ball_var_mm2=sd * sd, sent_ns=sent,
                            sender_x_mm=at[0], sender_y_mm=at[1])

    def _motion(self, t: int, m: Any) -> Iterator[tuple[int, str, r.Record]]:
        a = str(m.body_command.action_type)
        if a == self._motion_key:
            return
        self._motion_key = a
        stance = self.p.motion.get(a)
        if stance is not None:
            yield t, "motion", r.MotionState(stance=stance)
        yield t, "their/motion", r.TheirMotion(action_type=a, action=self.p.actions.get(a))

    def _their_ball(self, m: Any) -> Optional[r.TheirBall]:
        balls = [b for b in m.balls_absolute if finite(float(b.pos_x), float(b.pos_y), float(b.vel_x), float(b.vel_y))]
        if not balls:
            return None
        b = max(balls, key=lambda b: float(b.confidence))
        return r.TheirBall(x_mm=float(b.pos_x), y_mm=float(b.pos_y), vx_mm_s=float(b.vel_x), vy_mm_s=float(b.vel_y),
                           confidence=float(b.confidence), hypotheses=len(balls))

    def _image(self, camera: str, m: Any) -> Optional[r.CameraImage]:
        w, h, enc = int(m.width), int(m.height), str(m.encoding)
        raw = np.asarray(m.data, dtype=np.uint8)
        try:
            if enc in ("yuv422_yuy2", "yuyv"):
                bgr = cv2.cvtColor(raw.reshape(h, w, 2), cv2.COLOR_YUV2BGR_YUY2)
            elif enc == "bgr8":
                bgr = raw.reshape(h, w, 3)
            elif enc == "rgb8":
                bgr = cv2.cvtColor(raw.reshape(h, w, 3), cv2.COLOR_RGB2BGR)
            elif enc == "mono8":
                bgr = raw.reshape(h, w)
            else:
                raise ValueError(enc)
            ok, jpg = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
        except (ValueError, cv2.error):
            ok = False
        if not ok:
            self.stats.images_skipped += 1
            return None
        self.stats.images += 1
        return r.CameraImage(camera=camera, width=w, height=h, encoding="jpeg", data=jpg.tobytes())
