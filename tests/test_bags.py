"""Reading rUNSWift's ROS 2 bags: `offnao info BAG`, `offnao import BAG... --out LOG.mcap` and
`offnao replay BAG` on the real bag in ../shared/ros2, the import's rules on small bags written
here with rosbags (sqlite3 and MCAP storage), and bad bags (cut, inconsistent, undecodable,
empty, not a bag, fitting no profile): exit 0 with one warning naming the problem, or exit 2
with one line naming the file; never a traceback.

Expected values are computed here: the real bag is read with rosbags and a type store built
from the team's own .msg text in shared/ (not offnao's copy), and every imported log is read
back with the mcap library and json, not with offnao's reader.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import sqlite3
import subprocess
from collections import defaultdict
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from replay.io.bag.importer import import_bags
from replay.io.bag.types import base_typestore

from conftest import need_shared

ROOT = Path(__file__).resolve().parents[1]
OFFNAO = Path("/work/main/.venv/bin/offnao")
REAL = "rosbag2-2024-07-03-odometry-field-features.db3"
SEC = 1_000_000_000
T0 = 1_700_000_000 * SEC
PERIOD = round(SEC / 30)          # rUNSWift: 15 fps per camera, two cameras on one topic -> 30 ticks/s
TS = base_typestore()
T = TS.types


# ------------------------------------------------------------------ running the CLI


def offnao(*args, tmp: Path, stdin: str = "", timeout: float = 60) -> subprocess.CompletedProcess:
    """The CLI as a subprocess, running this worktree's code, with its own empty $TMPDIR
    (``tmp``); a hang fails the test (timeout), a traceback fails it too."""
    if not OFFNAO.exists():
        pytest.skip(f"{OFFNAO} (the shared venv's offnao) not found")
    tmp.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT)
    env["TMPDIR"] = str(tmp)
    p = subprocess.run([str(OFFNAO), *map(str, args)], capture_output=True, text=True, env=env,
                       input=stdin, timeout=timeout, cwd=str(tmp))
    assert "Traceback" not in p.stderr and "Traceback" not in p.stdout, p.stderr[-3000:]
    return p


def lines(text: str) -> list[str]:
    return [x for x in text.splitlines() if x.strip()]


def one_error(p: subprocess.CompletedProcess, path) -> str:
    """Exit 2 and exactly one stderr line, an error naming ``path``."""
    err = lines(p.stderr)
    assert p.returncode == 2, (p.returncode, p.stderr)
    assert len(err) == 1 and err[0].startswith("offnao: error: ") and str(path) in err[0], err
    return err[0]


def one_warning(p: subprocess.CompletedProcess, path) -> str:
    """Exit 0 and exactly one stderr line, a warning naming ``path``."""
    err = lines(p.stderr)
    assert p.returncode == 0, (p.returncode, p.stderr)
    assert len(err) == 1 and err[0].startswith("offnao: warning: ") and str(path) in err[0], err
    return err[0]


# ------------------------------------------------------------------ reading a log back (mcap + json)


def read_log(path) -> dict[str, list[tuple[int, dict]]]:
    """topic -> [(log time, message as JSON)], in log-time order."""
    out: dict[str, list[tuple[int, dict]]] = defaultdict(list)
    with open(path, "rb") as f:
        for _, ch, m in make_reader(f).iter_messages(log_time_order=True):
            out[ch.topic].append((m.log_time, json.loads(m.data)))
    return dict(out)


def vision(log, player=1) -> list[tuple[int, dict]]:
    return log[f"/robot/{player}/vision/ball"]


# ------------------------------------------------------------------ writing bags (rosbags, offnao's type store)


def _time(ns: int):
    return T["builtin_interfaces/msg/Time"](sec=ns // SEC, nanosec=ns % SEC)


def _header(ns: int, frame: str = ""):
    return T["std_msgs/msg/Header"](stamp=_time(ns), frame_id=frame)


def odometry(ns, forward, left=0.0, turn=0.0):
    return T["runswift_interfaces/msg/MotionOdometry"](header=_header(ns), forward=forward, left=left, turn=turn)


def feature(x, y, conf, px=320.0, py=240.0, radius=12):
    return T["runswift_interfaces/msg/VisionBallFeature"](
        ball_coordinates=T["geometry_msgs/msg/Point"](x=float(x), y=float(y), z=0.0),
        ball_pixel_coordinates=T["vision_msgs/msg/Point2D"](x=px, y=py), pixel_radius=radius, confidence_score=conf)


TOP, BOTTOM = "base_footprint_from_top", "base_footprint_from_bottom"


def vballs(stamp_ns, frame, *features):
    return T["runswift_interfaces/msg/VisionBalls"](header=_header(stamp_ns, frame), ball_features=list(features))


def image(stamp_ns, w=4, h=2):
    data = np.tile(np.array([90, 128, 90, 128], dtype=np.uint8), w * h // 2)   # YUYV, a grey
    return T["sensor_msgs/msg/Image"](header=_header(stamp_ns, "cam"), height=h, width=w, encoding="yuv422_yuy2",
                                      is_bigendian=0, step=2 * w, data=data)


def robot_info(player, team=18):
    return T["runswift_interfaces/msg/CommsRobotPlayerInfo"](player_number=player, team_number=team,
                                                             dynamic_player_number=player,
                                                             current_players=np.zeros(7, dtype=np.uint8))


def gc(team, goalkeeper, penalties=None, state=3, phase=0):
    """A GameController packet: our ``team`` (with its ``goalkeeper`` and {player: (code, secs)})
    and another team whose goalkeeper is always player 1."""
    penalties = penalties or {}

    def team_info(number, keeper, pens):
        players = [T["runswift_interfaces/msg/CommsRobotInfo"](penalty=pens.get(i + 1, (0, 0))[0],
                                                                secs_till_unpenalised=pens.get(i + 1, (0, 0))[1])
                   for i in range(20)]
        return T["runswift_interfaces/msg/CommsTeamInfo"](team_number=number, field_player_colour=0, goalkeeper_colour=1,
                                                          goalkeeper=keeper, score=0, penalty_shot=0, single_shots=0,
                                                          message_budget=1200, players=players)
    return T["runswift_interfaces/msg/CommsRCGCD"](
        packet_number=0, players_per_team=5, competition_phase=0, competition_type=0, game_phase=phase, state=state,
        set_play=0, first_half=1, kicking_team=team, secs_remaining=600, secondary_time=0,
        teams=[team_info(team, goalkeeper, penalties), team_info(99, 1, {})])


def team_rx(sender, ball_x, ball_y, confidence):
    """A teammate's broadcast; the sender stands at (100 sender, -50 sender) mm."""
    info = T["runswift_interfaces/msg/BehavioursRobotInfo"](
        player_number=sender, robot_pos_x=100.0 * sender, robot_pos_y=-50.0 * sender, heading=0.0,
        ball_pos_x=ball_x, ball_pos_y=ball_y,
        confidence=confidence, timestamp=_time(7 * SEC), kick_success=False, player_role=1, my_ball=False,
        kicking_team=False, ref_detected=0)
    return T["runswift_interfaces/msg/CommsRCGCRRD"](behaviours_info=info)


STORAGES = {"sqlite3": StoragePlugin.SQLITE3, "mcap": StoragePlugin.MCAP}


def write_bag(path: Path, msgs, storage: str = "sqlite3") -> Path:
    """A bag directory (metadata.yaml + one storage file) from [(topic, receive time, message)]."""
    with Writer(path, version=9, storage_plugin=STORAGES[storage]) as w:
        conns = {}
        for topic, t, m in sorted(msgs, key=lambda e: e[1]):
            if topic not in conns:
                conns[topic] = w.add_connection(topic, m.__msgtype__, typestore=TS)
            w.write(conns[topic], t, TS.serialize_cdr(m, m.__msgtype__))
    return path


def storage_file(bag: Path) -> Path:
    (f,) = [p for p in bag.iterdir() if p.suffix in (".db3", ".mcap")]
    return f


def import_one(tmp_path: Path, msgs, storage="sqlite3", name="bag", **kw):
    """Write a bag, import it in-process; (report, log as JSON)."""
    bag = write_bag(tmp_path / f"{name}-{storage}", msgs, storage)
    out = tmp_path / f"{name}-{storage}.mcap"
    rep = import_bags([bag], out, **kw)
    return rep, read_log(out)


def odo_span(t_first, t_last):
    """Odometry at the bag's first and last receive times (the span ticks run over)."""
    return [("/motion_odometry", t_first, odometry(t_first, 0.0)), ("/motion_odometry", t_last, odometry(t_last, 0.0))]


# ------------------------------------------------------------------ the real bag, read here with rosbags


def _team_typestore():
    """Humble's types plus the team's MotionOdometry from shared/ (independent of offnao's copy)."""
    ts = get_typestore(Stores.ROS2_HUMBLE)
    text = need_shared("ros2", "runswift-2025", "msg", "MotionOdometry.msg").read_text()
    ts.register(get_types_from_msg(text, "runswift_interfaces/msg/MotionOdometry"))
    return ts


@pytest.fixture(scope="module")
def real():
    """The real bag's path, and what rosbags reads from it: per-topic counts, first and last
    receive times, and the odometry [(t, forward, left, turn)]."""
    path = need_shared("ros2", "runswift-2025", "bags", REAL)
    ts = _team_typestore()
    counts: dict[str, int] = defaultdict(int)
    odo, times = [], []
    with Reader(path) as rd:
        for c, t, data in rd.messages():
            counts[c.topic] += 1
            times.append(t)
            if c.topic == "/motion/odometry":
                m = ts.deserialize_cdr(data, c.msgtype)
                odo.append((t, float(m.forward), float(m.left), float(m.turn)))
    return {"path": path, "counts": dict(counts), "first": min(times), "last": max(times), "odometry": odo}


@pytest.fixture(scope="module")
def real_import(real, tmp_path_factory):
    """`offnao import REAL --out LOG.mcap`, run once: (process, log, out directory)."""
    tmp = tmp_path_factory.mktemp("real-import")
    out = tmp / "out" / "real.mcap"
    out.parent.mkdir()
    p = offnao("import", real["path"], "--out", out, tmp=tmp / "TMPDIR")
    assert p.returncode == 0, p.stderr
    return p, read_log(out), out.parent


def test_real_bag_info(real, tmp_path):
    """`offnao info` on the real bag: its topics and counts, its span, the profile that fits
    and the odometry's path length; no warning."""
    p = offnao("info", real["path"], "--json", tmp=tmp_path)
    assert p.returncode == 0 and p.stderr == "", p.stderr
    d = json.loads(p.stdout)
    topics = {t["topic"]: t["messages"] for t in d["topics"]}
    assert topics == {"/motion/odometry": 1343, "/vision/field_features": 1043,
                      "/camera/top/raw_image": 0, "/camera/bot/raw_image": 0}
    assert {k: v for k, v in topics.items() if v} == real["counts"]
    assert d["messages"] == 1343 + 1043
    assert d["duration_s"] == pytest.approx((real["last"] - real["first"]) / SEC, abs=1e-6)
    assert d["duration_s"] == pytest.approx(294.24, abs=0.01)
    assert d["profile"] == "runswift-bbd2" and d["ros_distro"] == "humble"
    fits = {f["profile"]: f["fits"] for f in d["profiles"]}
    assert fits == {"runswift-bbd2": True, "runswift-2025": False}
    o = real["odometry"]
    path_mm = sum(math.hypot(b[1] - a[1], b[2] - a[2]) for a, b in zip(o, o[1:]))
    assert path_mm == pytest.approx(19356.57, abs=0.01)    # forward only ever grows, left stays 0
    assert d["odometry_path_mm"] == pytest.approx(path_mm, rel=1e-9)


def test_real_bag_import_synthesises_every_tick(real, real_import):
    """The real bag has no /vision/VBalls: every tick is an unseen frame synthesised at 30 Hz
    from the bag's first message to its last, with one warning naming the missing topic."""
    p, log, outdir = real_import
    assert [x.name for x in outdir.iterdir()] == ["real.mcap"]          # no stray temporary beside it
    about_vballs = [x for x in lines(p.stderr) if "/vision/VBalls" in x]
    assert len(about_vballs) == 1 and about_vballs[0].startswith("offnao: warning: "), p.stderr
    ticks = vision(log)
    span = real["last"] - real["first"]
    n = int(span * 30 // SEC) + 1
    assert n == 8828
    assert len(ticks) == n
    assert [t for t, _ in ticks] == [real["first"] - (-k * SEC // 30) for k in range(n)]   # ceil(k / 30 s)
    assert ticks[-1][0] <= real["last"] < ticks[-1][0] + PERIOD
    assert [m["frame"] for _, m in ticks] == list(range(n))
    assert not any(m["seen"] for _, m in ticks)
    assert f"{n} ticks (0 with a ball, {n} synthesised)" in p.stdout
    assert log["/robot/1/info"][0][1] == {"player": 1, "team": 0, "role": "goalie"}


def test_real_bag_odometry_is_the_bags(real, real_import):
    """The log's odometry is the bag's cumulative odometry, message for message (no reset in
    this bag, so no offset)."""
    _, log, _ = real_import
    got = [(t, m["forward_mm"], m["left_mm"], m["turn_rad"]) for t, m in log["/robot/1/odometry"]]
    want = real["odometry"]
    assert len(want) == 1343
    assert got == want
    fwd = [o[1] for o in want]
    turn = [o[3] for o in want]
    # shared/ros2/README.md says "forward goes from 0 to 17,330 mm, and turn reaches -4.04 rad": both are
    # passed (at about 262 s), but the bag goes on: forward ends at 19,356.57 mm and turn bottoms at -4.33 rad
    assert fwd[0] == 0.0 and max(fwd) > 17330 and min(turn) < -4.04
    assert fwd[-1] == pytest.approx(19356.5703125) and min(turn) == pytest.approx(-4.3270583, abs=1e-6)
    assert got[-1][1] == fwd[-1] and got[-1][3] == pytest.approx(-3.5139158, abs=1e-6)


def test_real_bag_replay_leaves_no_temporary(real, tmp_path):
    """`offnao replay BAG` imports on the fly into a temporary log and removes it."""
    tmp = tmp_path / "TMPDIR"
    p = offnao("replay", real["path"], tmp=tmp)
    assert p.returncode == 0, p.stderr
    assert "replayed 8828 ticks of robots [1]" in p.stdout
    assert list(tmp.iterdir()) == []


def test_step_bag_leaves_no_temporary(tmp_path):
    """`offnao step BAG` too: the temporary log is gone when it quits."""
    bag = write_bag(tmp_path / "bag", odo_span(T0, T0 + SEC) + [("/robot_info", T0, robot_info(2))])
    tmp = tmp_path / "TMPDIR"
    p = offnao("step", bag, "--robot", 2, tmp=tmp, stdin="n\nq\n")
    assert p.returncode == 0, p.stderr
    assert f"[2/{SEC // PERIOD + 1}] robot 2 frame 1 " in p.stdout     # 1 s of ticks at 30 Hz, one step on
    assert list(tmp.iterdir()) == []


# ------------------------------------------------------------------ the rules, on small bags


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_detections_threshold_best_and_geometry(tmp_path, storage):
    """Below confidence 180 dropped and counted; of several, the most confident kept; Cartesian
    robot-frame mm to distance and heading; the camera from header.frame_id; the pixel circle."""
    t1, t2, t3, t4 = (T0 + k * 10 * PERIOD for k in range(1, 5))
    msgs = odo_span(T0, T0 + SEC) + [
        ("/vision/VBalls", t1, vballs(t1, TOP, feature(500, 0, 179), feature(700, 0, 20))),      # both dropped
        ("/vision/VBalls", t2, vballs(t2, BOTTOM, feature(900, 900, 200), feature(3000, 4000, 255, 11.0, 22.0, 7),
                                      feature(100, 100, 179), feature(2000, 0, 180))),
        ("/vision/VBalls", t3, vballs(t3, TOP, feature(-1000, -1000, 180))),                    # 180: kept
        ("/vision/VBalls", t4, vballs(t4, "some_other_frame", feature(0, 250, 181))),
    ]
    rep, log = import_one(tmp_path, msgs, storage)
    st = rep.robots[0]
    assert st.detections_dropped == 3 and st.ball_ticks == 3
    by_time = dict(vision(log))
    a = by_time[t1]                          # a frame of the top camera, no ball in it
    assert not a["seen"] and a["camera"] == "top"
    assert [a[k] for k in ("distance_mm", "heading_rad", "pixel_x", "pixel_y", "pixel_radius")] == [None] * 5
    b = by_time[t2]
    assert b["seen"] and b["camera"] == "bottom"
    assert b["distance_mm"] == pytest.approx(5000.0, abs=1e-9)                   # 3-4-5
    assert b["heading_rad"] == pytest.approx(math.atan(4 / 3), abs=1e-12)
    assert (b["pixel_x"], b["pixel_y"], b["pixel_radius"]) == (11.0, 22.0, 7.0)
    c = by_time[t3]
    assert c["seen"] and c["camera"] == "top"
    assert c["distance_mm"] == pytest.approx(1000 * math.sqrt(2), abs=1e-9)
    assert c["heading_rad"] == pytest.approx(-3 * math.pi / 4, abs=1e-12)       # behind, to the right
    d = by_time[t4]
    assert d["seen"] and d["camera"] is None
    assert d["distance_mm"] == pytest.approx(250.0) and d["heading_rad"] == pytest.approx(math.pi / 2)


def test_polar_bbd2_variant(tmp_path):
    """A .bbd2-converted bag (/motion/odometry): VBalls x is the distance, y the heading."""
    t1 = T0 + 10 * PERIOD
    msgs = [("/motion/odometry", T0, odometry(T0, 0.0)), ("/motion/odometry", T0 + SEC, odometry(T0 + SEC, 0.0)),
            ("/vision/VBalls", t1, vballs(t1, TOP, feature(800, -1.0, 200)))]
    rep, log = import_one(tmp_path, msgs)
    assert rep.profile == "runswift-bbd2"
    b = dict(vision(log))[t1]
    assert b["seen"] and b["distance_mm"] == 800.0 and b["heading_rad"] == -1.0 and b["camera"] == "top"


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_ticks_phase_locked_to_detections(tmp_path, storage):
    """No images: a detection is a tick, and the frames between detections are synthesised
    every 1/30 s after a detection, stopping half a period before the next one; back from the
    first detection to the bag's first message, forward from the last to its last."""
    t1 = T0 + 50_000_000
    t2 = t1 + 333_333_333                     # ten frames later
    end = t2 + 50_000_000
    msgs = odo_span(T0, end) + [("/vision/VBalls", t1, vballs(t1, TOP, feature(1000, 0, 200))),
                                ("/vision/VBalls", t2, vballs(t2, TOP, feature(1000, 0, 200)))]
    rep, log = import_one(tmp_path, msgs, storage)
    ticks = vision(log)
    between = [t for t, m in ticks if t1 < t < t2]
    assert between == [t1 + -(-k * 1_000_000_000 // 30) for k in range(1, 10)]   # 9, at ceil(k / 30 s)
    assert [t for t, _ in ticks] == [t1 - 33_333_333, t1, *between, t2, t2 + 33_333_334]
    assert [m["seen"] for _, m in ticks] == [False, True] + [False] * 9 + [True, False]
    assert [m["frame"] for _, m in ticks] == list(range(13))
    assert rep.robots[0].synthetic_ticks == 11 and rep.robots[0].ticks == 13


def test_synthesised_ticks_never_fall_before_their_frame():
    """A rounded 33,333,333 ns step drifts early (70 ns after a second), so a synthetic tick
    would miss the inputs stamped at its frame; ceil(k * period) never does."""
    from replay.io.bag.ticks import Detection, synthesise
    d = Detection(1_000, 1_000, True, 1000.0, 0.0, "top")
    ticks = synthesise([d], 0, 1_000 + 2_000_000_000, 1e9 / 30)
    after = [t.time_ns - 1_000 for t in ticks if t.time_ns > 1_000]
    assert len(after) == 60                                       # the last frame, at exactly 2 s, is kept
    for k, t in enumerate(after, start=1):
        assert 0 <= t - k * 1e9 / 30 < 1
    before = [t.time_ns for t in ticks if t.time_ns < 1_000]
    assert before == []                                           # the bag starts 1 us before the detection


def test_image_stamps_are_the_ticks(tmp_path):
    """Images recorded: every image is a tick at its receive time, with its camera; a detection
    belongs to the image of the same header stamp; one whose image is missing is its own tick."""
    msgs = [("/motion_odometry", T0, odometry(T0, 0.0))]
    frames = []
    for k in range(6):
        stamp = T0 + k * 66_666_667
        cam, topic = ("top", "/camera/top/raw_image") if k % 2 == 0 else ("bottom", "/camera/bot/raw_image")
        recv = stamp + 20_000_000 + k * 1000                  # arrives 20 ms after capture
        msgs.append((topic, recv, image(stamp)))
        frames.append((recv, stamp, cam))
    seen_stamp = frames[2][1]
    msgs.append(("/vision/VBalls", frames[2][0] + 3_000_000, vballs(seen_stamp, TOP, feature(1200, 0, 230))))
    orphan = T0 + 5 * 66_666_667 + 33_000_000                 # no image with this stamp
    msgs.append(("/vision/VBalls", orphan + 25_000_000, vballs(orphan, BOTTOM, feature(600, 0, 230))))
    rep, log = import_one(tmp_path, msgs)
    ticks = vision(log)
    want = sorted([(recv, cam) for recv, _, cam in frames] + [(orphan + 25_000_000, "bottom")])
    assert [(t, m["camera"]) for t, m in ticks] == want
    seen = [(t, m["distance_mm"]) for t, m in ticks if m["seen"]]
    assert seen == [(frames[2][0], 1200.0), (orphan + 25_000_000, 600.0)]
    assert rep.robots[0].synthetic_ticks == 0 and rep.robots[0].images == 6
    assert [t for t, _ in log["/robot/1/camera/top"]] == [frames[k][0] for k in (0, 2, 4)]
    assert {m["encoding"] for _, m in log["/robot/1/camera/bottom"]} == {"jpeg"}


def test_odometry_reset_is_not_motion(tmp_path):
    """A jump back to 0 (the robot stiffened again) is a reset: counted, never motion, and the
    log's odometry stays continuous across it; a small step back is walking backwards."""
    readings = [(0.0, 0.0, 0.0), (100.0, 0.0, 0.125), (250.0, 40.0, 0.25), (200.0, 40.0, 0.375),   # 50 mm back: walking
                (0.0, 0.0, 0.0),                                                                  # reset
                (48.0, 0.0, -0.0625), (96.0, 20.0, -0.125)]
    msgs = [("/motion_odometry", T0 + k * 12_000_000, odometry(T0 + k * 12_000_000, *r)) for k, r in enumerate(readings)]
    rep, log = import_one(tmp_path, msgs)
    got = [(m["forward_mm"], m["left_mm"], m["turn_rad"]) for _, m in log["/robot/1/odometry"]]
    assert got == [(0.0, 0.0, 0.0), (100.0, 0.0, 0.125), (250.0, 40.0, 0.25), (200.0, 40.0, 0.375),
                   (200.0, 40.0, 0.375), (248.0, 40.0, 0.3125), (296.0, 60.0, 0.25)]
    st = rep.robots[0]
    assert st.odometry_resets == 1
    assert st.odometry_distance_mm == pytest.approx(100 + math.hypot(150, 40) + 50 + 48 + math.hypot(48, 20))
    assert st.odometry_turn_rad == pytest.approx(0.125 * 3 + 0.0625 * 2)


def test_team_packets_own_echo_and_variance(tmp_path):
    """The robot's own broadcasts (they come back) are dropped; a teammate's confidence c is a
    variance (250 * 200 / c)^2 mm^2; at or below confidence 1 the packet holds no ball."""
    msgs = odo_span(T0, T0 + SEC) + [("/robot_info", T0, robot_info(3))]
    rx = [(3, 100.0, 200.0, 200.0), (2, -1000.0, 500.0, 100.0), (4, 250.0, -750.0, 200.0), (5, 1.0, 1.0, 1.0),
          (3, 9.0, 9.0, 50.0), (2, 300.0, 300.0, 50.0)]
    for k, (sender, x, y, conf) in enumerate(rx):
        msgs.append(("/gc/team_data", T0 + (k + 1) * 100_000_000, team_rx(sender, x, y, conf)))
    rep, log = import_one(tmp_path, msgs)
    got = [(t, m) for t, m in log["/robot/3/team/rx"]]
    at = {2: {"sender_x_mm": 200.0, "sender_y_mm": -100.0}, 4: {"sender_x_mm": 400.0, "sender_y_mm": -200.0}}
    assert got == [(T0 + 2 * 100_000_000, {"sender": 2, "ball_x_mm": -1000.0, "ball_y_mm": 500.0,
                                           "ball_var_mm2": 500.0 ** 2, "sent_ns": T0 + 2 * 100_000_000, **at[2]}),
                   (T0 + 3 * 100_000_000, {"sender": 4, "ball_x_mm": 250.0, "ball_y_mm": -750.0,
                                           "ball_var_mm2": 250.0 ** 2, "sent_ns": T0 + 3 * 100_000_000, **at[4]}),
                   (T0 + 6 * 100_000_000, {"sender": 2, "ball_x_mm": 300.0, "ball_y_mm": 300.0,
                                           "ball_var_mm2": 1000.0 ** 2, "sent_ns": T0 + 6 * 100_000_000, **at[2]})]
    assert rep.robots[0].own_echoes == 2 and rep.robots[0].team_packets == 3


def obstacles(stamp_ns, *spans):
    """A VisionObstacles message; each span (left x, y, right x, y) in metres, robot frame."""
    pt = T["geometry_msgs/msg/Point"]
    px = T["vision_msgs/msg/Point2D"](x=0.0, y=0.0)
    feats = [T["runswift_interfaces/msg/VisionObstacleFeature"](
        leftmost_coordinates=pt(x=lx, y=ly, z=0.0), rightmost_coordinates=pt(x=rx, y=ry, z=0.0),
        leftmost_pixel_coordinates=px, rightmost_pixel_coordinates=px) for lx, ly, rx, ry in spans]
    return T["runswift_interfaces/msg/VisionObstacles"](header=_header(stamp_ns, BOTTOM), obstacles=feats)


def test_obstacles_are_robots_seen_at_the_middle_of_their_base(tmp_path):
    """/vision/VObstacles: each obstacle at the middle of its leftmost and rightmost ground
    points, metres to mm, as distance and heading; one with a NaN point is dropped and counted."""
    msgs = odo_span(T0, T0 + SEC) + [
        ("/vision/VObstacles", T0 + 100_000_000, obstacles(T0, (1.0, 0.2, 1.0, -0.2), (0.5, 1.5, 0.3, 1.1))),
        ("/vision/VObstacles", T0 + 200_000_000, obstacles(T0, (math.nan, 0.0, 1.0, 0.0), (-2.0, 0.0, -2.0, 0.0))),
        # nothing usable in it (a corrupt message is not "saw no robot"): no message at all
        ("/vision/VObstacles", T0 + 300_000_000, obstacles(T0, (0.0, 0.0, 0.0, 0.0)))]
    rep, log = import_one(tmp_path, msgs)
    (t1, a), (t2, b) = log["/robot/1/vision/robots"]
    assert (t1, t2) == (T0 + 100_000_000, T0 + 200_000_000)
    got = [x for s in a["robots"] + b["robots"] for x in (s["distance_mm"], s["heading_rad"])]
    assert got == pytest.approx([1000.0, 0.0, math.hypot(400.0, 1300.0), math.atan2(1300.0, 400.0), 2000.0, math.pi])
    assert rep.robots[0].robot_detections == 3 and rep.robots[0].robots_dropped == 2
    assert "3 robots seen (2 obstacles without a usable position, dropped)" in rep.lines()[0]


def test_penalties_and_goalkeeper_role(tmp_path):
    """The GameController's packet: the robot's own penalty (players[player - 1]) as a
    PenaltyState on change, its role from the team's goalkeeper number, the game state."""
    me, team = 3, 18
    other = {4: (2, 40)}                      # player 4 is penalised the whole time: not us
    packets = [({**other}, 3), ({**other, 3: (5, 30)}, 3), ({**other, 3: (5, 29)}, 3), ({**other}, 1)]
    msgs = odo_span(T0, T0 + SEC) + [("/robot_info", T0, robot_info(me, team))]
    for k, (pens, keeper) in enumerate(packets):
        msgs.append(("/gc/data", T0 + (k + 1) * 100_000_000, gc(team, keeper, pens)))
    _, log = import_one(tmp_path, msgs)
    pen = [(t, m) for t, m in log[f"/robot/{me}/penalty"]]
    assert pen == [(T0 + 100_000_000, {"penalised": False, "reason": "none", "secs_remaining": None}),
                   (T0 + 200_000_000, {"penalised": True, "reason": "illegal_position", "secs_remaining": 30.0}),
                   (T0 + 400_000_000, {"penalised": False, "reason": "none", "secs_remaining": None})]
    roles = [(t, m["role"]) for t, m in log[f"/robot/{me}/info"]]
    assert roles == [(T0, "goalie"), (T0 + 400_000_000, "striker")]     # keeper 3 = us, then keeper 1
    assert [m["state"] for _, m in log["/game"]] == ["playing"]


def test_team_number_change_follows_the_new_team(tmp_path):
    """/robot_info changes team mid-bag (0 until the robot is configured, then 5): the
    GameController's entry for team 5 names the goalkeeper from then on."""
    msgs = odo_span(T0, T0 + SEC) + [("/robot_info", T0, robot_info(2, 0)),
                                     ("/robot_info", T0 + 100_000_000, robot_info(2, 5)),
                                     ("/gc/data", T0 + 200_000_000, gc(5, 2))]
    _, log = import_one(tmp_path, msgs)
    info = [(t, m) for t, m in log["/robot/2/info"]]
    assert info[-1] == (T0 + 200_000_000, {"player": 2, "team": 5, "role": "goalie"})
    assert info[1][1]["team"] == 5


@pytest.mark.parametrize("player,role", [(1, "goalie"), (2, "striker")])
def test_role_without_gamecontroller(tmp_path, player, role):
    """No GameController packet: player 1 is the goalie (the SPL's default)."""
    _, log = import_one(tmp_path, odo_span(T0, T0 + SEC) + [("/robot_info", T0, robot_info(player))])
    assert log[f"/robot/{player}/info"][0][1] == {"player": player, "team": 18, "role": role}


def test_player_from_robot_info_and_player_option(tmp_path):
    """The player is /robot_info's; --player overrides it."""
    bag = write_bag(tmp_path / "bag", odo_span(T0, T0 + SEC) + [("/robot_info", T0, robot_info(4))])
    import_bags([bag], tmp_path / "auto.mcap")
    log = read_log(tmp_path / "auto.mcap")
    assert {t.split("/")[2] for t in log if t.startswith("/robot/")} == {"4"}
    out = tmp_path / "six.mcap"
    p = offnao("import", bag, "--out", out, "--player", 6, tmp=tmp_path / "TMPDIR")
    assert p.returncode == 0 and "/robot_info" not in p.stderr, p.stderr     # no "player 1 assumed"
    log6 = read_log(out)
    assert {t.split("/")[2] for t in log6 if t.startswith("/robot/")} == {"6"}
    assert log6["/robot/6/info"][0][1]["player"] == 6


def test_two_bags_same_player_refused(tmp_path):
    """Two bags that are the same player: one line, exit 2, no log; with --player each, both."""
    a = write_bag(tmp_path / "a", odo_span(T0, T0 + SEC) + [("/robot_info", T0, robot_info(2))])
    b = write_bag(tmp_path / "b", odo_span(T0 + 5, T0 + SEC) + [("/robot_info", T0, robot_info(2))], "mcap")
    out = tmp_path / "two.mcap"
    with ThreadPoolExecutor(2) as ex:
        same = ex.submit(offnao, "import", a, b, "--out", out, tmp=tmp_path / "T1")
        both = ex.submit(offnao, "import", a, b, "--out", tmp_path / "both.mcap", "--player", 2, "--player", 5,
                         tmp=tmp_path / "T2")
    p = same.result()
    err = lines(p.stderr)
    assert p.returncode == 2 and len(err) == 1 and "same player" in err[0], p.stderr
    assert not out.exists() and [x.name for x in tmp_path.iterdir() if x.suffix == ".tmp"] == []
    q = both.result()
    assert q.returncode == 0, q.stderr
    log = read_log(tmp_path / "both.mcap")
    assert {t.split("/")[2] for t in log if t.startswith("/robot/")} == {"2", "5"}


# ------------------------------------------------------------------ bad bags


def _copy_real(real, tmp_path, name) -> Path:
    dst = tmp_path / name
    shutil.copyfile(real["path"], dst)
    dst.chmod(0o644)
    return dst


def _cut(src: Path, dst: Path, n: int) -> Path:
    dst.write_bytes(src.read_bytes()[:n])
    return dst


def _info_json(p, path, *, warned: str | None, may_refuse: bool = False):
    """`info --json`: exit 0 with exactly one warning containing ``warned`` (or none), and
    the JSON; or, if it ``may_refuse``, exit 2 with one line naming the file (None)."""
    if may_refuse and p.returncode == 2:
        one_error(p, path)
        return None
    if warned is None:
        assert p.returncode == 0 and p.stderr == "", p.stderr
    else:
        assert warned in one_warning(p, path)
    return json.loads(p.stdout)


def test_truncated_real_db3(real, tmp_path):
    """The real bag cut at several points: exit 2 naming the file where sqlite cannot open
    what is left, else exit 0 with one warning saying it ends early and how much was read."""
    data = real["path"].read_bytes()
    cuts = [16, len(data) // 2, 446_464, 449_000, 450_000]
    files = [_cut(real["path"], tmp_path / f"cut{n}.db3", n) for n in cuts]
    with ThreadPoolExecutor(2) as ex:
        procs = list(ex.map(lambda f: offnao("info", f, "--json", tmp=tmp_path / f"T{f.stem}"), files))
    counts = []
    for n, f, p in zip(cuts, files, procs):
        if n < 3 * 4096:                                       # not even the header pages: nothing to recover
            one_error(p, f)
            continue
        d = _info_json(p, f, warned="bag ends early")
        assert 0 < d["messages"] <= 1343 + 1043
        counts.append(d["messages"])
    # every cut past the first pages recovers what precedes it, more the later the cut
    assert len(counts) == len(cuts) - 1 and counts == sorted(counts), counts


@pytest.mark.parametrize("cut", [100_000, 449_000])
def test_truncated_db3_import(real, tmp_path, cut):
    """`offnao import` of a cut bag writes what precedes the cut, with one warning about it:
    in the middle of the file too (sqlite cannot open it; the whole pages are copied out)."""
    f = _cut(real["path"], tmp_path / "cut.db3", cut)
    out = tmp_path / "cut.mcap"
    p = offnao("import", f, "--out", out, tmp=tmp_path / "TMPDIR")
    assert p.returncode == 0, p.stderr
    early = [x for x in lines(p.stderr) if "ends early" in x]
    assert len(early) == 1 and str(f) in early[0]
    got = [(t, m["forward_mm"]) for t, m in read_log(out)["/robot/1/odometry"]]
    assert 0 < len(got) < 1343 and got == [(o[0], o[1]) for o in real["odometry"][:len(got)]]


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_truncated_written_bag(tmp_path, storage):
    """A written bag's storage file cut at several points: never a traceback, exit 0 with one
    warning or exit 2 with one line naming the file."""
    msgs = [("/motion_odometry", T0 + k * 12_000_000, odometry(T0 + k * 12_000_000, float(k))) for k in range(1500)]
    src = storage_file(write_bag(tmp_path / "bag", msgs, storage))
    size = src.stat().st_size
    files = [_cut(src, tmp_path / f"cut{n}{src.suffix}", n) for n in (size // 3, size - size // 50)]
    with ThreadPoolExecutor(2) as ex:
        procs = list(ex.map(lambda f: offnao("info", f, "--json", tmp=tmp_path / f"T{f.stem}"), files))
    for f, p in zip(files, procs):
        d = _info_json(p, f, warned="ends early", may_refuse=True)
        assert d is None or 0 < d["messages"] <= 1500   # a cut summary loses no message


def test_db3_missing_its_last_byte_is_reported(real, tmp_path):
    f = _cut(real["path"], tmp_path / "cut.db3", real["path"].stat().st_size - 1)
    p = offnao("info", f, "--json", tmp=tmp_path / "TMPDIR")
    assert p.returncode == 2 or len(lines(p.stderr)) == 1, p.stderr


def test_truncated_info_counts_what_it_recovered(real, tmp_path):
    f = _cut(real["path"], tmp_path / "cut.db3", 449_000)
    p = offnao("info", f, "--json", tmp=tmp_path / "TMPDIR")
    d = json.loads(p.stdout)
    assert f"recovered {d['messages']} messages" in one_warning(p, f)


def _metadata_cases(bag: Path) -> dict[str, Path]:
    """Copies of a bag directory whose metadata.yaml disagrees with its storage file."""
    out = {}
    base = bag.parent
    text = (bag / "metadata.yaml").read_text()
    name = storage_file(bag).name
    for case, new in [("file", text.replace(name, "elsewhere" + Path(name).suffix)),
                      ("yaml", "rosbag2_bagfile_information: [\n"),
                      ("topic", text.replace("name: /vision/VBalls", "name: /vision/Other")),
                      ("count", text.replace("message_count: 2\n", "message_count: 9\n"))]:
        d = base / f"{bag.name}-{case}"
        shutil.copytree(bag, d)
        (d / "metadata.yaml").write_text(new)
        out[case] = d
    return out


def _small_with_ball(tmp_path, storage):
    t1 = T0 + 10 * PERIOD
    return write_bag(tmp_path / f"small-{storage}", odo_span(T0, T0 + SEC) + [
        ("/vision/VBalls", t1, vballs(t1, TOP, feature(1000, 0, 200)))], storage)


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_metadata_names_another_storage_file(tmp_path, storage):
    """metadata.yaml names a storage file that is not there (or is not YAML): the storage file
    is read on its own, with one warning naming the problem; the import has the ball."""
    cases = _metadata_cases(_small_with_ball(tmp_path, storage))
    d = cases["file"]
    p = offnao("info", d, "--json", tmp=tmp_path / "TMPDIR")
    info = _info_json(p, d, warned="metadata.yaml disagrees")
    assert {t["topic"]: t["messages"] for t in info["topics"]} == {"/motion_odometry": 2, "/vision/VBalls": 1}
    for case in ("file", "yaml"):
        rep = import_bags([cases[case]], tmp_path / f"{case}.mcap")
        about = [w for w in rep.warnings if "metadata.yaml" in w]
        assert rep.robots[0].ball_ticks == 1 and len(about) == 1 and str(cases[case]) in about[0], rep.warnings


@pytest.mark.parametrize("case", ["topic", "count"])
def test_metadata_disagreeing_topics_or_counts(tmp_path, case):
    d = _metadata_cases(_small_with_ball(tmp_path, "sqlite3"))[case]
    p = offnao("info", d, "--json", tmp=tmp_path / "TMPDIR")
    assert p.returncode == 2 or len(lines(p.stderr)) == 1, p.stderr
    if case == "topic":                      # the storage file has the detection: an import must not lose it
        assert import_bags([d], tmp_path / "topic.mcap").robots[0].ball_ticks == 1


def test_topic_without_definition(real, tmp_path):
    """A topic of a made-up type (a Humble bag holds no definitions): listed, not decoded,
    one warning naming it; the import of the rest goes on."""
    f = _copy_real(real, tmp_path, "undefined.db3")
    with sqlite3.connect(f) as c:
        c.execute("INSERT INTO topics(id, name, type, serialization_format, offered_qos_profiles) "
                  "VALUES (99, '/made/up', 'made_up_pkg/msg/Nothing', 'cdr', '')")
        for k in range(3):
            c.execute("INSERT INTO messages(topic_id, timestamp, data) VALUES (99, ?, ?)",
                      (real["first"] + k * SEC, b"\x00\x01\x00\x00abcd"))
    p = offnao("info", f, "--json", tmp=tmp_path / "TMPDIR")
    d = _info_json(p, f, warned="no definition of made_up_pkg/msg/Nothing")
    t = {x["topic"]: x for x in d["topics"]}["/made/up"]
    assert t["messages"] == 3 and t["decoded"] is False and t["type"] == "made_up_pkg/msg/Nothing"
    assert d["profile"] == "runswift-bbd2"


def test_messages_that_fail_cdr_decoding(real, tmp_path):
    """Garbage bytes on the odometry topic: counted and skipped, one warning naming the topic;
    every good message is still there."""
    f = _copy_real(real, tmp_path, "garbage.db3")
    with sqlite3.connect(f) as c:
        (tid,) = c.execute("SELECT id FROM topics WHERE name = '/motion/odometry'").fetchone()
        for k in range(4):
            c.execute("INSERT INTO messages(topic_id, timestamp, data) VALUES (?, ?, ?)",
                      (tid, real["first"] + k * SEC + 7, b"\x00\x01\x00\x00\x07"))
    out = tmp_path / "garbage.mcap"
    with ThreadPoolExecutor(2) as ex:
        pi = ex.submit(offnao, "info", f, "--json", tmp=tmp_path / "T1")
        pm = ex.submit(offnao, "import", f, "--out", out, tmp=tmp_path / "T2")
    d = _info_json(pi.result(), f, warned="4 messages failed to decode")
    assert {x["topic"]: x["messages"] for x in d["topics"]}["/motion/odometry"] == 1343 + 4
    p = pm.result()
    assert p.returncode == 0, p.stderr
    bad = [x for x in lines(p.stderr) if "failed to decode" in x]
    assert len(bad) == 1 and "/motion/odometry 4" in bad[0]
    assert len(read_log(out)["/robot/1/odometry"]) == 1343


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_garbage_detection_in_written_bag(tmp_path, storage):
    """A VBalls message that is not CDR: skipped and counted (one warning), the others kept."""
    t1, t2 = T0 + 10 * PERIOD, T0 + 20 * PERIOD
    bag = tmp_path / f"g-{storage}"
    with Writer(bag, version=9, storage_plugin=STORAGES[storage]) as w:
        co = w.add_connection("/motion_odometry", "runswift_interfaces/msg/MotionOdometry", typestore=TS)
        cv = w.add_connection("/vision/VBalls", "runswift_interfaces/msg/VisionBalls", typestore=TS)
        for t in (T0, T0 + SEC):
            w.write(co, t, TS.serialize_cdr(odometry(t, 0.0), "runswift_interfaces/msg/MotionOdometry"))
        w.write(cv, t1, b"\x00\x01\x00\x00\xff\xff\xff\x7f")
        w.write(cv, t2, TS.serialize_cdr(vballs(t2, TOP, feature(1000, 0, 200)), "runswift_interfaces/msg/VisionBalls"))
    rep = import_bags([bag], tmp_path / "g.mcap")
    bad = [x for x in rep.warnings if "failed to decode" in x]
    assert len(bad) == 1 and "/vision/VBalls 1" in bad[0]
    assert rep.robots[0].ball_ticks == 1 and dict(vision(read_log(tmp_path / "g.mcap")))[t2]["seen"]


def test_empty_db3_and_directory_without_bag(tmp_path):
    """An empty file named .db3 and a directory holding no bag: one line naming it, exit 2,
    from info, import and replay alike."""
    empty = tmp_path / "empty.db3"
    empty.write_bytes(b"")
    nobag = tmp_path / "nobag"
    nobag.mkdir()
    (nobag / "notes.txt").write_text("no bag here\n")
    runs = [(path, args) for path in (empty, nobag) for args in (["info"], ["import", "--out", tmp_path / "x.mcap"], ["replay"])]
    with ThreadPoolExecutor(2) as ex:
        procs = list(ex.map(lambda r: offnao(r[1][0], r[0], *r[1][1:], tmp=tmp_path / f"T{r[0].name}{r[1][0]}"), runs))
    for (path, _), p in zip(runs, procs):
        one_error(p, path)
    assert not (tmp_path / "x.mcap").exists()
    assert all(list((tmp_path / f"T{path.name}{a[0]}").iterdir()) == [] for path, a in runs)


def test_mcap_bag_no_profile_fits(tmp_path):
    """A rosbag2 MCAP of another robot's topics: info lists them (exit 0, no warning); replay
    says in one line which inputs are missing (exit 2) and leaves no temporary behind."""
    bag = write_bag(tmp_path / "other", [("/chatter", T0 + k * 100_000_000, T["std_msgs/msg/String"](data="hi"))
                                         for k in range(5)], "mcap")
    f = storage_file(bag)
    with ThreadPoolExecutor(2) as ex:
        pi = ex.submit(offnao, "info", f, "--json", tmp=tmp_path / "T1")
        pr = ex.submit(offnao, "replay", f, tmp=tmp_path / "T2")
    d = _info_json(pi.result(), f, warned=None)
    assert d["storage"] == "mcap" and d["profile"] is None
    assert [(t["topic"], t["type"], t["messages"]) for t in d["topics"]] == [("/chatter", "std_msgs/msg/String", 5)]
    line = one_error(pr.result(), f)
    assert "no profile fits" in line and "/motion_odometry" in line and "/motion/odometry" in line
    assert "missing vision_ball (/vision/VBalls)" in line
    assert list((tmp_path / "T2").iterdir()) == []


def test_mcap_with_another_header_profile(tmp_path):
    """A ROS 2 MCAP whose header profile is not "ros2": one line naming the file, exit 2."""
    bag = write_bag(tmp_path / "odd", odo_span(T0, T0 + SEC), "mcap")
    data = storage_file(bag).read_bytes()
    i = data.index(b"ros2")
    f = tmp_path / "odd.mcap"
    f.write_bytes(data[:i] + b"xyz9" + data[i + 4:])
    p = offnao("info", f, tmp=tmp_path / "TMPDIR")
    if p.returncode == 0:
        assert "/motion_odometry" in p.stdout and p.stderr == ""
    else:
        one_error(p, f)


@pytest.mark.parametrize("table", ["robots", "pose"])
def test_a_profile_with_a_unit_scale_of_zero_is_refused(tmp_path, table):
    """scale_to_mm divides on export and multiplies on import: 0 is no unit (one line, not a
    ZeroDivisionError later)."""
    from replay.core.errors import ConfigError
    from replay.io.bag.profile import load_profile
    p = tmp_path / "zero.toml"
    p.write_text(f'name = "zero"\nbase = "runswift-2025"\n[{table}]\nscale_to_mm = 0.0\n')
    with pytest.raises(ConfigError, match="scale_to_mm"):
        load_profile(str(p))
    p.write_text(f'name = "half"\nbase = "runswift-2025"\n[{table}]\nscale_to_mm = 0.5\n')
    assert getattr(load_profile(str(p)), table).scale_to_mm == 0.5
