"""The round trip through rUNSWift's own format: a simulated run exported as ROS 2 bags (one per
robot, sqlite3 and MCAP; replay/io/bag/export.py), imported again (importer.py) and replayed,
against the run's own offnao log. What the format loses, its size, the agreement measured and
why each threshold is where it is: docs/bags-roundtrip.md.

Expected values are derived here from the profile's TOML text, the team's .msg files in
../shared/ros2 and closed forms (float32 rounding, the confidence rule, quaternions), never by
calling the exporter or importer a second way.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import msgspec
import numpy as np
import pytest
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from offnao.pipeline import load_config, open_replay
from offnao.pipeline.simulate import simulate
from replay.core import records as r
from replay.core import topics as tp
from replay.core.errors import LogError
from replay.io.bag import export as ex
from replay.io.bag.export import BagExport, export_bags
from replay.io.bag.importer import import_bags
from replay.io.reader import LogReader, read_metadata
from replay.io.writer import LogWriter

from conftest import ROOT, need_shared

OFFNAO = str(Path(sys.executable).with_name("offnao"))
PROFILE = tomllib.loads((ROOT / "replay/io/bag/profiles/runswift-2025.toml").read_text())
SCENARIOS = {"penalty": dict(seed=1, shots=2), "match": dict(seed=1, minutes=0.2)}
STORAGES = ("sqlite3", "mcap")
TICK_TOL_NS = 1_000          # a synthesised tick is at ceil(k / 30 s): within 1 ns of the sim's frame
FRAME_NS = 33_333_333


def wrap(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


def f32(x: float) -> float:
    return float(np.float32(x))


def records(path) -> dict[str, list[tuple[int, r.Record]]]:
    out: dict[str, list] = {}
    for m in LogReader(path):
        assert m.status == "ok", m.problem
        out.setdefault(m.topic, []).append((m.log_time_ns, m.record))
    return out


def replay(path) -> list:
    field_ = read_metadata(path)["offnao"]["field"]
    return list(open_replay(path, load_config(log_field=field_)))


@dataclass
class Run:
    name: str
    result: object
    native: Path
    bags: dict[str, list[Path]]
    imported: dict[str, Path]
    reports: dict[str, object]
    _replays: dict[str, list] = field(default_factory=dict)

    def replayed(self, which: str) -> list:
        if which not in self._replays:
            self._replays[which] = replay(self.native if which == "native" else self.imported[which])
        return self._replays[which]


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Run]:
    out = {}
    for name, kw in SCENARIOS.items():
        d = tmp_path_factory.mktemp(name)
        # the profile's field (spl2020): the imported log plays on it, so the native one must too
        res = simulate(name, out=d / "native.mcap", field=PROFILE["field"], **kw)
        bags, imported, reports = {}, {}, {}
        for st in STORAGES:
            bags[st] = export_bags(d / "native.mcap", d / f"bags-{st}", storage=st)
            imported[st] = d / f"imported-{st}.mcap"
            reports[st] = import_bags(bags[st], imported[st], profile="runswift-2025")
        out[name] = Run(name, res, d / "native.mcap", bags, imported, reports)
    return out


def ticks_by_robot(results) -> dict[int, list]:
    out: dict[int, list] = {}
    for res in results:
        out.setdefault(res.robot, []).append(res)
    return out


def paired(native, imported) -> list[tuple]:
    """Each native tick with the imported tick of the same robot nearest in time (within
    TICK_TOL_NS), or None."""
    imp = ticks_by_robot(imported)
    times = {n: np.array([x.time_ns for x in v]) for n, v in imp.items()}
    out = []
    for a in native:
        ts = times.get(a.robot)
        b = None
        if ts is not None and len(ts):
            i = int(np.searchsorted(ts, a.time_ns))
            j = min((k for k in (i - 1, i) if 0 <= k < len(ts)), key=lambda k: abs(int(ts[k]) - a.time_ns))
            if abs(int(ts[j]) - a.time_ns) <= TICK_TOL_NS:
                b = imp[a.robot][j]
        out.append((a, b))
    return out


# ------------------------------------------------------------------ ticks


@pytest.mark.parametrize("storage", STORAGES)
@pytest.mark.parametrize("name", SCENARIOS)
def test_imported_bags_have_exactly_the_sims_ticks(runs, name, storage):
    """Every sim frame is a tick again (the seen ones from /vision/VBalls, the unseen ones
    synthesised at 30 Hz), with its frame number and within 1 us of its time."""
    run = runs[name]
    native = records(run.native)
    imported = records(run.imported[storage])
    robots = sorted(tp.parse(t).robot for t in native if t.endswith("/vision/ball"))
    assert robots == ([1] if name == "penalty" else [1, 2, 3])
    assert [s.player for s in run.reports[storage].robots] == robots
    for n, stats in zip(robots, run.reports[storage].robots):
        a = native[tp.robot_topic(n, "vision/ball")]
        b = imported[tp.robot_topic(n, "vision/ball")]
        assert len(b) == len(a), f"robot {n}: {len(b)} imported ticks, the sim had {len(a)}"
        seen = sum(v.seen for _, v in a)
        assert 0 < seen < len(a)
        assert (stats.ticks, stats.ball_ticks, stats.synthetic_ticks) == (len(a), seen, len(a) - seen)
        for (ta, va), (tb, vb) in zip(a, b):
            assert vb.frame == va.frame and vb.seen == va.seen
            assert abs(tb - ta) <= TICK_TOL_NS, (n, va.frame, ta, tb)
            if va.seen:
                assert tb == ta                 # a detection is published at its frame's time
                assert vb.camera == va.camera
                assert vb.distance_mm == pytest.approx(va.distance_mm, rel=1e-12)
                assert vb.heading_rad == pytest.approx(va.heading_rad, abs=1e-12)


# ------------------------------------------------------------------ inputs


def _team_expected(p: r.TeamPacket, t: int) -> r.TeamPacket | None:
    """What the team packet becomes: the variance as their confidence (at most 200), in float32,
    and back through sd = 250 * 200 / confidence; dropped at confidence <= 1; sent = received."""
    team = PROFILE["team"]
    full, sd_full = team["confidence_full"], team["sd_at_full_mm"]
    conf = f32(min(full, sd_full * full / math.sqrt(p.ball_var_mm2)))
    if conf <= team["min_confidence"]:
        return None
    sd = sd_full * full / conf
    return r.TeamPacket(sender=p.sender, ball_x_mm=f32(p.ball_x_mm), ball_y_mm=f32(p.ball_y_mm),
                        ball_var_mm2=sd * sd, sent_ns=t, sender_x_mm=f32(p.sender_x_mm), sender_y_mm=f32(p.sender_y_mm))


@pytest.mark.parametrize("name", SCENARIOS)
def test_inputs_come_back_as_the_format_allows(runs, name):
    """Odometry (float32), head angles, pose (metres and a quaternion: heading wrapped; the
    profile's covariance), team packets (confidence rule, float32, arrival time), motion stances
    (as changes), game states and roles come back at their own log times."""
    run = runs[name]
    a, b = records(run.native), records(run.imported["sqlite3"])
    sd, sd_th = PROFILE["pose"]["default_sd_mm"], PROFILE["pose"]["default_sd_rad"]
    robots = sorted(tp.parse(t).robot for t in a if t.endswith("/vision/ball"))
    for n in robots:
        def both(suffix, n=n):
            return a.get(tp.robot_topic(n, suffix), []), b.get(tp.robot_topic(n, suffix), [])
        odo_a, odo_b = both("odometry")
        assert [t for t, _ in odo_b] == [t for t, _ in odo_a]
        for (_, x), (_, y) in zip(odo_a, odo_b):
            assert (y.forward_mm, y.left_mm, y.turn_rad) == (f32(x.forward_mm), f32(x.left_mm), f32(x.turn_rad))
        head_a, head_b = both("head")
        assert head_b == head_a
        pose_a, pose_b = both("pose")
        assert [t for t, _ in pose_b] == [t for t, _ in pose_a]
        for (_, x), (_, y) in zip(pose_a, pose_b):
            assert y.x_mm == pytest.approx(x.x_mm, abs=1e-9) and y.y_mm == pytest.approx(x.y_mm, abs=1e-9)
            assert wrap(y.theta_rad - x.theta_rad) == pytest.approx(0.0, abs=1e-12)
            assert -math.pi <= y.theta_rad <= math.pi
            assert y.cov == [[sd * sd, 0.0, 0.0], [0.0, sd * sd, 0.0], [0.0, 0.0, sd_th * sd_th]]
        team_a, team_b = both("team/rx")
        want = [(t, e) for t, e in ((t, _team_expected(p, t)) for t, p in team_a) if e is not None]
        assert [(t, p.sender, p.sent_ns, p.ball_x_mm, p.ball_y_mm, p.sender_x_mm, p.sender_y_mm) for t, p in team_b] == \
            [(t, p.sender, p.sent_ns, p.ball_x_mm, p.ball_y_mm, p.sender_x_mm, p.sender_y_mm) for t, p in want]
        assert all(p.sender_x_mm is not None for _, p in team_b)        # where the sender was, carried through
        for (_, p), (_, e) in zip(team_b, want):
            assert p.ball_var_mm2 == pytest.approx(e.ball_var_mm2, rel=1e-9)
        mot_a, mot_b = both("motion")
        changes = [(t, m.stance) for i, (t, m) in enumerate(mot_a) if i == 0 or mot_a[i - 1][1].stance != m.stance]
        assert [(t, m.stance) for t, m in mot_b] == changes and len(changes) > 1
        info_a, info_b = both("info")
        assert [i.role for _, i in info_b] == [i.role for _, i in info_a]
        assert [(t, p.penalised) for t, p in both("penalty")[1]] == [(0, False)]   # the sim has no penalties
    assert [(t, g.state, g.phase) for t, g in b[tp.GAME]] == [(t, g.state, g.phase) for t, g in a[tp.GAME]]


@pytest.mark.parametrize("name", SCENARIOS)
def test_sqlite3_and_mcap_bags_import_to_the_same_log(runs, name):
    run = runs[name]
    a, b = records(run.imported["sqlite3"]), records(run.imported["mcap"])
    assert a == b and sum(map(len, a.values())) > 2000
    for st in STORAGES:
        for n, path in zip([s.player for s in run.reports[st].robots], run.bags[st]):
            assert path == path.parent / f"robot{n}"
            ext = "db3" if st == "sqlite3" else "mcap"
            assert sorted(p.name for p in path.iterdir()) == ["metadata.yaml", f"robot{n}.{ext}"]
        assert sorted(p.name for p in run.bags[st][0].parent.iterdir()) == [p.name for p in run.bags[st]]


# ------------------------------------------------------------------ replayed outputs


def agreement(run: Run, storage: str) -> dict[str, float]:
    pairs = paired(run.replayed("native"), run.replayed(storage))
    assert all(b is not None for _, b in pairs)
    dec = [(a.outputs.decision, b.outputs.decision) for a, b in pairs if a.outputs.decision is not None]
    same = sum(1 for x, y in dec if y is not None and (x.state, x.action) == (y.state, y.action))
    ball = np.array([math.hypot(a.outputs.ball.x_mm - b.outputs.ball.x_mm, a.outputs.ball.y_mm - b.outputs.ball.y_mm)
                     for a, b in pairs if a.outputs.ball.valid and b.outputs.ball.valid])
    fball = np.array([math.hypot(a.outputs.ball.field_x_mm - b.outputs.ball.field_x_mm,
                                 a.outputs.ball.field_y_mm - b.outputs.ball.field_y_mm)
                      for a, b in pairs if a.outputs.ball.valid and b.outputs.ball.valid])
    team = np.array([math.hypot(a.outputs.team_ball.x_mm - b.outputs.team_ball.x_mm,
                                a.outputs.team_ball.y_mm - b.outputs.team_ball.y_mm)
                     for a, b in pairs if a.outputs.team_ball.valid and b.outputs.team_ball.valid])
    return {"decisions": same / len(dec), "n_decisions": len(dec),
            "valid": sum(a.outputs.ball.valid == b.outputs.ball.valid for a, b in pairs) / len(pairs),
            "ball10": float((ball <= 10).mean()), "ball100": float((ball <= 100).mean()),
            "field10": float((fball <= 10).mean()), "field100": float((fball <= 100).mean()),
            "team500": float((team <= 500).mean()), "team2000": float((team <= 2000).mean())}


# thresholds (docs/bags-roundtrip.md, "Thresholds"): each well under the value measured with these seeds
LIMITS = {
    # measured: decisions 99.8 %, robot-frame and field-frame ball (<= 10 mm and <= 100 mm), team ball: 100 %
    "penalty": {"decisions": 0.99, "ball10": 0.99, "ball100": 0.99, "field10": 0.99, "field100": 0.99,
                "team500": 0.95},
    # measured: decisions 100 %, robot- and field-frame ball 99.0 % <= 10 mm (the kick-off placement's
    # uncertainty is the pose covariance, which the format loses) and 99.9 % <= 100 mm, team ball
    # <= 500 mm 99.4 % and <= 2 m 100 % (no pose covariance, saturated team confidences)
    "match": {"decisions": 0.98, "ball10": 0.97, "ball100": 0.99, "field10": 0.97, "field100": 0.99,
              "team500": 0.85, "team2000": 0.97},
}


@pytest.mark.parametrize("storage", STORAGES)
@pytest.mark.parametrize("name", SCENARIOS)
def test_replayed_imported_bags_agree_with_the_native_log(runs, name, storage):
    got = agreement(runs[name], storage)
    assert got["n_decisions"] > 400 and got["valid"] == 1.0
    low = {k: (got[k], v) for k, v in LIMITS[name].items() if got[k] < v}
    assert not low, f"below the documented agreement (got, limit): {low}"


def _blocks(results, game) -> list[tuple[str, int]]:
    """Per shot (a shot starts at each /game 'set'): the goalie's first dive or squat and its frame."""
    starts = [t for t, g in game if g.state == "set"] + [math.inf]
    out = []
    for lo, hi in zip(starts, starts[1:]):
        first = next(((x.outputs.decision.action, x.frame) for x in results if x.robot == 1 and lo <= x.time_ns < hi
                      and x.outputs.decision.action in ("dive_left", "dive_right", "squat")), None)
        out.append(first)
    return out


@pytest.mark.parametrize("storage", STORAGES)
def test_goalie_blocks_the_same_shots_the_same_way(runs, storage):
    run = runs["penalty"]
    game = records(run.native)[tp.GAME]
    native = _blocks(run.replayed("native"), game)
    assert [a for a, _ in native] == [t["goalie_action"] for t in run.result.trials] == ["dive_left", "dive_right"]
    assert _blocks(run.replayed(storage), game) == native


# ------------------------------------------------------------------ the bag itself


def _runswift_store():
    """rosbags' Humble store plus the team's own .msg files (../shared/ros2) and Point2D as
    its README gives it: independent of the definitions offnao ships."""
    msg = need_shared("ros2", "runswift-2025", "msg")
    ts = get_typestore(Stores.ROS2_HUMBLE)
    types = {}
    for p in sorted(msg.glob("*.msg")):
        types.update(get_types_from_msg(p.read_text(), f"runswift_interfaces/msg/{p.stem}"))
    types.update(get_types_from_msg("float64 x\nfloat64 y\n", "vision_msgs/msg/Point2D"))
    ts.register(types)
    return ts


def _ball(frame, x, y, vx, vy, var, fx, fy) -> r.BallEstimate:
    cov = [[var, 0.0], [0.0, var]]
    mov = r.ModeEstimate(x=[x, y, vx, vy], cov=[[var if i == j else 0.0 for j in range(4)] for i in range(4)])
    return r.BallEstimate(frame=frame, mode="moving", weight=0.9, x_mm=x, y_mm=y, vx_mm_s=vx, vy_mm_s=vy, cov=cov,
                          moving=mov, stationary=r.ModeEstimate(x=[x, y], cov=cov), seen=True, frames_since_seen=0,
                          field_x_mm=fx, field_y_mm=fy)


def _stance(k: int) -> str:
    return "sit" if k < 10 else "dive_left" if k < 20 else "tall" if k < 30 else "stand"


def write_handmade(path: Path) -> Path:
    """Team 5: player 2 the goalie, player 4 a supporter who is penalised for a while."""
    with LogWriter(path, metadata={"source": "test", "field": "spl2020"}) as w:
        w.write(tp.GAME, r.GameState(state="ready", phase="normal", secondary_time_s=12.4), 0)
        w.write(tp.robot_topic(2, "info"), r.RobotInfo(player=2, team=5, role="goalie"), 0)
        w.write(tp.robot_topic(4, "info"), r.RobotInfo(player=4, team=5, role="supporter"), 0)
        for k in range(41):
            t = k * FRAME_NS
            if k == 10:
                w.write(tp.robot_topic(4, "penalty"), r.PenaltyState(penalised=True, reason="player_pushing",
                                                                     secs_remaining=29.6), t)
            if k == 30:
                w.write(tp.robot_topic(4, "penalty"), r.PenaltyState(penalised=False), t)
            if k == 36:
                w.write(tp.GAME, r.GameState(state="set", phase="normal"), t)
            for n in (2, 4):
                w.write(tp.robot_topic(n, "odometry"), r.Odometry(forward_mm=10.1 * k, left_mm=-2.0 * k,
                                                                  turn_rad=0.01 * k), t)
                w.write(tp.robot_topic(n, "head"), r.HeadAngles(yaw_rad=0.1, pitch_rad=0.2), t)
                w.write(tp.robot_topic(n, "pose"), r.RobotPose(x_mm=-4000.0 + k, y_mm=100.0, theta_rad=3.0 + 0.01 * k,
                                                               cov=[[900.0, 0, 0], [0, 900.0, 0], [0, 0, 0.01]]), t)
                w.write(tp.robot_topic(n, "motion"), r.MotionState(stance=_stance(k) if n == 2 else "sit"), t)
                if n == 2 and k in (5, 31, 35):
                    w.write(tp.robot_topic(2, "team/rx"), r.TeamPacket(sender=4, ball_x_mm=250.5, ball_y_mm=-30.0,
                                                                       ball_var_mm2=(100.0 if k == 5 else 1000.0) ** 2,
                                                                       sent_ns=t - 80_000_000), t)
                if n == 2 and k % 3 == 0:     # robots seen: none, one, two, again and again
                    w.write(tp.robot_topic(2, "vision/robots"), r.VisionRobots(robots=[
                        r.RobotSighting(distance_mm=800.0 + k, heading_rad=-0.25 * j) for j in range(k % 9 // 3)]), t)
                seen = k % 2 == 0
                w.write(tp.robot_topic(n, "vision/ball"), r.VisionBall(
                    frame=k, seen=seen, distance_mm=1000.0 + k if seen else None, heading_rad=0.5 if seen else None,
                    camera=("bottom" if k < 20 else "top") if seen else None, pixel_x=320.25 if seen else None,
                    pixel_y=240.5 if seen else None, pixel_radius=12.6 if seen else None), t)
                if n == 2:
                    w.write(tp.robot_topic(2, "ball"), _ball(k, 500.0, 200.0, 100.0, 0.0, 400.0 ** 2, 1234.0, -56.0), t)
                if n == 4 and k == 20:    # the robot's own motion command, logged: kept over the stance's inverse
                    w.write(tp.robot_topic(4, "their/motion"), r.TheirMotion(action_type="ukemi_back"), t)
    return path


def _read_bag(path: Path, ts) -> dict[str, list]:
    out: dict[str, list] = {}
    with Reader(path) as rd:
        types = {c.topic: c.msgtype for c in rd.connections}
        for c, t, data in rd.messages():
            out.setdefault(c.topic, []).append((t, ts.deserialize_cdr(data, c.msgtype)))
    out["__types__"] = types
    return out


@pytest.mark.parametrize("storage", STORAGES)
def test_a_bag_is_what_a_runswift_robot_records(tmp_path, storage):
    """Topics, types, units and frames of ../shared/ros2/README.md, decoded with the team's own
    definitions: VBalls only when seen (Cartesian mm, the camera's frame_id, confidence 255),
    cumulative float32 odometry, JointState by name, the pose in metres with a unit quaternion,
    the GameController packet (goalkeeper, penalties, whole-second secondary time) at 2 Hz and on
    news, team packets (confidence <= 200, whole-second timestamps), robot info at 1 Hz, motion
    commands by the inverse of [motion], their ball in the field frame."""
    log = write_handmade(tmp_path / "hand.mcap")
    exp = BagExport(log, tmp_path / "bags", storage=storage)
    outs = exp.run()
    assert [(o.player, o.path.name) for o in outs] == [(2, "robot2"), (4, "robot4")]
    assert dict(outs[0].lost) == {"motion stance tall (no command in the profile)": 10}
    ts = _runswift_store()
    bag = _read_bag(outs[0].path, ts)
    assert bag.pop("__types__") == {PROFILE["topics"][k]: PROFILE["types"][k] for k in PROFILE["types"] if k != "images"}
    t_of = [k * FRAME_NS for k in range(41)]

    vb = bag["/vision/VBalls"]
    assert [t for t, _ in vb] == t_of[::2]
    for (t, m), k in zip(vb, range(0, 41, 2)):
        assert (m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec) == t
        assert m.header.frame_id == ("base_footprint_from_bottom" if k < 20 else "base_footprint_from_top")
        (f,) = m.ball_features
        assert (f.ball_coordinates.x, f.ball_coordinates.y) == pytest.approx(((1000 + k) * math.cos(0.5),
                                                                              (1000 + k) * math.sin(0.5)), abs=1e-9)
        assert (f.confidence_score, f.pixel_radius, f.ball_pixel_coordinates.x, f.ball_pixel_coordinates.y) == \
            (255, 13, 320.25, 240.5)

    ob = bag["/vision/VObstacles"]          # every message, an empty one too; ground points in metres
    assert [t for t, _ in ob] == t_of[::3]
    for (_, m), k in zip(ob, range(0, 41, 3)):
        assert len(m.obstacles) == k % 9 // 3
        for j, o in enumerate(m.obstacles):
            want = ((800.0 + k) / 1000.0 * math.cos(-0.25 * j), (800.0 + k) / 1000.0 * math.sin(-0.25 * j))
            for p in (o.leftmost_coordinates, o.rightmost_coordinates):
                assert (p.x, p.y) == pytest.approx(want, abs=1e-12)

    odo = bag["/motion_odometry"]
    assert [t for t, _ in odo] == t_of
    assert [(m.forward, m.left, m.turn) for _, m in odo] == [(f32(10.1 * k), f32(-2.0 * k), f32(0.01 * k)) for k in range(41)]
    (_, js) = bag["/joint_states"][7]
    assert list(js.name) == ["HeadYaw", "HeadPitch"] and list(js.position) == [0.1, 0.2]

    assert [t for t, _ in bag["/stateestimation/self"]] == t_of
    for (t, m), k in zip(bag["/stateestimation/self"], range(41)):
        assert (m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec) == t
        p, q = m.pose.position, m.pose.orientation
        assert (p.x, p.y) == pytest.approx(((-4000.0 + k) / 1000.0, 0.1), abs=1e-12)
        assert q.x == q.y == 0.0 and q.z ** 2 + q.w ** 2 == pytest.approx(1.0)
        yaw = math.atan2(2.0 * q.w * q.z, 1.0 - 2.0 * q.z * q.z)
        assert wrap(yaw - (3.0 + 0.01 * k)) == pytest.approx(0.0, abs=1e-12), k

    gc = bag["/gc/data"]
    times = [t for t, _ in gc]
    assert times[0] == 0 and times == sorted(times)
    assert max(np.diff(times)) <= 500_000_000 + FRAME_NS           # at least every half second
    assert {10 * FRAME_NS, 30 * FRAME_NS, 36 * FRAME_NS} <= set(times)  # and at each penalty and game change
    for t, m in gc:
        ours, theirs = m.teams
        assert (ours.team_number, ours.goalkeeper) == (5, 2) and theirs.team_number != 5
        pen = ours.players[3]                                       # player 4
        assert (pen.penalty, pen.secs_till_unpenalised) == ((2, 30) if 10 * FRAME_NS <= t < 30 * FRAME_NS else (0, 0))
        assert (m.state, m.game_phase) == ((1, 0) if t < 36 * FRAME_NS else (2, 0))
    assert gc[0][1].secondary_time == 12

    team = bag["/gc/team_data"]
    assert [t for t, _ in team] == [5 * FRAME_NS, 31 * FRAME_NS, 35 * FRAME_NS]
    got = [(b.player_number, b.ball_pos_x, b.ball_pos_y, b.confidence, b.timestamp.sec, b.timestamp.nanosec)
           for b in (m.behaviours_info for _, m in team)]
    # confidence 250 * 200 / sd, at most 200; the sender's clock (sent 80 ms before arrival) in whole seconds
    assert got == [(4, 250.5, -30.0, 200.0, 0, 0), (4, 250.5, -30.0, 50.0, 0, 0), (4, 250.5, -30.0, 50.0, 1, 0)]

    info = bag["/robot_info"]
    assert [t for t, _ in info] == [0, 31 * FRAME_NS]                # 1 Hz (frame 31 is the first >= 1 s)
    assert all((m.player_number, m.team_number) == (2, 5) for _, m in info)

    cmds = [(t, m.body_command.action_type) for t, m in bag["/motion_status"]]
    assert [t for t, _ in cmds] == [t for k, t in enumerate(t_of) if _stance(k) != "tall"]
    assert sorted({a for _, a in cmds}) == ["goalie_dive_left", "goalie_sit", "goalie_stand"]
    # player 4 is no goalie: "sit", not goalie_sit; from its logged command on, that command alone
    assert [(t // FRAME_NS, m.body_command.action_type) for t, m in _read_bag(outs[1].path, ts)["/motion_status"]] == \
        [(k, "sit") for k in range(20)] + [(20, "ukemi_back")]

    th = 3.0 + 0.01 * 7
    (_, se) = bag["/stateestimation/SeBallsAbsolute"][7]
    (b,) = se.balls_absolute
    assert (b.pos_x, b.pos_y, b.confidence) == (1234.0, -56.0, 125.0)                      # 250 * 200 / 400
    assert (b.vel_x, b.vel_y) == pytest.approx((f32(100 * math.cos(th)), f32(100 * math.sin(th))), abs=1e-3)


def test_a_handmade_log_comes_back_with_its_roles_penalties_and_game(tmp_path):
    log = write_handmade(tmp_path / "hand.mcap")
    paths = export_bags(log, tmp_path / "bags")
    import_bags(paths, tmp_path / "back.mcap")
    back = records(tmp_path / "back.mcap")
    assert [(i.player, i.team, i.role) for _, i in back["/robot/2/info"]] == [(2, 5, "goalie")]
    assert [(i.player, i.team, i.role) for _, i in back["/robot/4/info"]] == [(4, 5, "striker")]   # supporter: lost
    assert [(t, p.penalised, p.reason, p.secs_remaining) for t, p in back["/robot/4/penalty"]] == \
        [(0, False, "none", None), (10 * FRAME_NS, True, "player_pushing", 30.0), (30 * FRAME_NS, False, "none", None)]
    assert [(t, g.state, g.secondary_time_s) for t, g in back[tp.GAME]] == [(0, "ready", 12.0), (36 * FRAME_NS, "set", 0.0)]
    # "tall" has no rUNSWift command: the stance before it is held through it
    assert [(t // FRAME_NS, m.stance) for t, m in back["/robot/2/motion"]] == [(0, "sit"), (10, "dive_left"), (30, "stand")]
    assert [(t // FRAME_NS, m.action_type) for t, m in back["/robot/2/their/motion"]] == \
        [(0, "goalie_sit"), (10, "goalie_dive_left"), (30, "goalie_stand")]
    assert [(t // FRAME_NS, m.stance) for t, m in back["/robot/4/motion"]] == [(0, "sit"), (20, "fallen")]
    assert [(t // FRAME_NS, m.action_type) for t, m in back["/robot/4/their/motion"]] == [(0, "sit"), (20, "ukemi_back")]
    tb = back["/robot/2/their/ball"]
    assert len(tb) == 41 and (tb[0][1].x_mm, tb[0][1].y_mm, tb[0][1].confidence) == (1234.0, -56.0, 125.0)
    seen = back["/robot/2/vision/robots"]          # the robots seen, at their frames, in mm again
    assert [t for t, _ in seen] == [k * FRAME_NS for k in range(0, 41, 3)]
    for (_, v), k in zip(seen, range(0, 41, 3)):
        got = [x for s in v.robots for x in (s.distance_mm, s.heading_rad)]
        assert got == pytest.approx([x for j in range(k % 9 // 3) for x in (800.0 + k, -0.25 * j)], abs=1e-9)
    assert "/robot/4/vision/robots" not in back
    ticks = [t for t, _ in back["/robot/2/vision/ball"]]
    assert len(ticks) == 41 and all(abs(t - k * FRAME_NS) <= TICK_TOL_NS for k, t in enumerate(ticks))


def _close(a, b, path="") -> str | None:
    """Where two decoded logs differ beyond float64 round-off (1e-9), or None."""
    if isinstance(a, float) and isinstance(b, float):
        return None if math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-9) else f"{path}: {a} != {b}"
    if isinstance(a, dict) and isinstance(b, dict):
        if a.keys() != b.keys():
            return f"{path}: keys {sorted(a)} != {sorted(b)}"
        return next((d for k in a if (d := _close(a[k], b[k], f"{path}.{k}"))), None)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        if len(a) != len(b):
            return f"{path}: {len(a)} != {len(b)} items"
        return next((d for i, (x, y) in enumerate(zip(a, b)) if (d := _close(x, y, f"{path}[{i}]"))), None)
    return None if a == b else f"{path}: {a!r} != {b!r}"


def test_export_is_the_inverse_of_import(runs, tmp_path):
    """An imported log exported again (its logged their/motion and their/ball included) imports
    to the same log, to float64 round-off: every export rule undoes its import rule."""
    hand = write_handmade(tmp_path / "hand.mcap")
    for name, log in (("match", runs["match"].imported["sqlite3"]), ("hand", None)):
        if log is None:
            log = tmp_path / "hand-1.mcap"
            import_bags(export_bags(hand, tmp_path / "hand-bags-1"), log)
        again = tmp_path / f"{name}-2.mcap"
        import_bags(export_bags(log, tmp_path / f"{name}-bags-2", storage="mcap"), again)
        a, b = records(log), records(again)
        diff = _close({k: [(t, msgspec.to_builtins(x)) for t, x in v] for k, v in a.items()},
                      {k: [(t, msgspec.to_builtins(x)) for t, x in v] for k, v in b.items()})
        assert diff is None, f"{name}: {diff}"
        assert any("their/motion" in k for k in a) and any("their/ball" in k for k in a)


# ------------------------------------------------------------------ writing safely


def test_export_replaces_its_own_bags_and_leaves_nothing_on_failure(runs, tmp_path, monkeypatch):
    log = runs["penalty"].native
    out = tmp_path / "out"
    first = export_bags(log, out)
    second = export_bags(log, out, storage="mcap")                  # a bag in the way is replaced
    assert second == first and sorted(p.name for p in out.iterdir()) == ["robot1"]
    assert sorted(p.name for p in first[0].iterdir()) == ["metadata.yaml", "robot1.mcap"]

    blocked = tmp_path / "blocked"
    blocked.mkdir()
    (blocked / "robot1").write_text("not a bag")
    with pytest.raises(LogError, match="not a bag"):
        export_bags(log, blocked)
    assert sorted(p.name for p in blocked.iterdir()) == ["robot1"] and (blocked / "robot1").read_text() == "not a bag"

    calls = {"n": 0}
    real = ex._Bag.write

    def failing(self, *a, **kw):
        calls["n"] += 1
        if calls["n"] == 500:
            raise KeyboardInterrupt
        return real(self, *a, **kw)

    monkeypatch.setattr(ex._Bag, "write", failing)
    with pytest.raises(KeyboardInterrupt):
        export_bags(log, out)
    assert sorted(p.name for p in out.iterdir()) == ["robot1"]      # the previous bag, untouched, no temporary
    assert sorted(p.name for p in first[0].iterdir()) == ["metadata.yaml", "robot1.mcap"]
    with pytest.raises(LogError, match="cannot open"):
        export_bags(tmp_path / "missing.mcap", tmp_path / "none")
    assert not (tmp_path / "none").exists()


# ------------------------------------------------------------------ the command line


def cli(*args, env=None) -> subprocess.CompletedProcess:
    return subprocess.run([OFFNAO, *map(str, args)], capture_output=True, text=True, timeout=300,
                          env={**os.environ, **(env or {})})


def test_sim_writes_one_bag_per_robot_and_replay_reads_a_bag_directly(tmp_path):
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    out = tmp_path / "bags"
    p = cli("sim", "match", "--minutes", 0.1, "--seed", 2, "--format", "runswift-2025", "--storage", "mcap",
            "--out", out, env={"TMPDIR": str(tmp)})
    assert p.returncode == 0, p.stderr
    assert sorted(x.name for x in out.iterdir()) == ["robot1", "robot2", "robot3"]
    assert all(sorted(x.name for x in (out / n).iterdir()) == ["metadata.yaml", f"{n}.mcap"] for n in ("robot1", "robot2"))
    assert list(tmp.iterdir()) == []                                # the intermediate offnao log is gone
    assert [line.split()[1] for line in p.stdout.splitlines() if line.startswith("wrote ")] == \
        [str(out / f"robot{n}") for n in (1, 2, 3)]

    native = tmp_path / "native.mcap"
    q = cli("sim", "match", "--minutes", 0.1, "--seed", 2, "--field", "spl2020", "--out", native)
    assert q.returncode == 0, q.stderr
    frames = sum(1 for _ in LogReader(native, topics=["/robot/1/vision/ball"]))
    rp = cli("replay", out / "robot1", "--check")
    # a bag holds no offnao outputs: --check replays every tick and says there was nothing to compare (exit 1)
    assert rp.returncode == 1 and "Traceback" not in rp.stderr, rp.stderr
    assert f"check: no logged outputs to compare (0 of {frames} ticks have any)" in rp.stdout
    assert f"robot 1: {frames} ticks" in rp.stdout and "with profile runswift-2025 (field spl2020)" in rp.stdout

    bad = cli("sim", "penalty", "--shots", 1, "--storage", "mcap", "--out", tmp_path / "x.mcap")
    assert bad.returncode == 2 and "--storage" in bad.stderr and not (tmp_path / "x.mcap").exists()

