"""What a robot's own software logged (its ball filter, its motion commands) stays beside
offnao's recomputed outputs: drawn in the .rrd, and --diff --against their compares the
goalie's actions with the robot's own."""

from __future__ import annotations

import json

import numpy as np
import rerun.chunk as rrc
from rosbags.rosbag2 import StoragePlugin, Writer

from offnao.cli.main import main
from offnao.pipeline import load_config, open_replay
from replay.io.bag.importer import import_bags
from replay.io.bag.types import base_typestore

T0 = 1_700_000_000_000_000_000
STEP = 33_333_333
ACTIONS = ["goalie_sit"] * 20 + ["goalie_dive_left"] * 10 + ["getup_front"] * 10   # the last maps to no action


def _bag(path):
    ts = base_typestore()
    T = ts.types

    def ser(msg, typ):
        return ts.serialize_cdr(msg, typ)

    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        odo = w.add_connection("/motion_odometry", "runswift_interfaces/msg/MotionOdometry", typestore=ts)
        mot = w.add_connection("/motion_status", "runswift_interfaces/msg/MotionCommand", typestore=ts)
        se = w.add_connection("/stateestimation/SeBallsAbsolute", "runswift_interfaces/msg/SeBallsAbsolute", typestore=ts)
        for k, action in enumerate(ACTIONS):
            t = T0 + k * STEP
            stamp = T["builtin_interfaces/msg/Time"](sec=t // 10 ** 9, nanosec=t % 10 ** 9)
            hdr = T["std_msgs/msg/Header"](stamp=stamp, frame_id="")
            w.write(odo, t, ser(T["runswift_interfaces/msg/MotionOdometry"](header=hdr, forward=0.0, left=0.0, turn=0.0),
                                "runswift_interfaces/msg/MotionOdometry"))
            twist = T["geometry_msgs/msg/Twist"](linear=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
                                                angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0))
            body = T["runswift_interfaces/msg/BodyCommand"](
                action_type=action, twist=twist, bend=False, use_shuffle=False, left_arm_behind=False,
                right_arm_behind=False, blocking=False, speed=0.0, foot=False, power=0.0, extra_stable_kick=False)
            head = T["runswift_interfaces/msg/HeadCommand"](yaw=0.0, pitch=0.0, is_relative=False, yaw_speed=0.0,
                                                           pitch_speed=0.0)
            w.write(mot, t, ser(T["runswift_interfaces/msg/MotionCommand"](stamp=stamp, body_command=body,
                                                                          head_command=head),
                                "runswift_interfaces/msg/MotionCommand"))
            balls = [T["runswift_interfaces/msg/SeBall"](pos_x=-3000.0 + k, pos_y=10.0, vel_x=0.0, vel_y=0.0, confidence=50.0),
                     T["runswift_interfaces/msg/SeBall"](pos_x=-2500.0 + 2 * k, pos_y=-20.0, vel_x=5.0, vel_y=0.0,
                                                         confidence=150.0)]
            w.write(se, t, ser(T["runswift_interfaces/msg/SeBallsAbsolute"](header=hdr, balls_absolute=balls),
                               "runswift_interfaces/msg/SeBallsAbsolute"))


def test_diff_against_the_robots_own_motion_commands(tmp_path, capsys):
    bag = tmp_path / "r1.mcap"
    _bag(bag)
    log = tmp_path / "imported.mcap"
    import_bags([bag], log, profile="runswift-2025")
    # expected, from a plain replay: each decision against the action its tick's motion command maps to
    table = {"goalie_sit": "sit", "goalie_dive_left": "dive_left"}
    expect, compared = [], 0
    for res in open_replay(log, load_config(log_field="spl2020")):
        d, th = res.outputs.decision, res.their_motion
        assert th is not None and th.action_type in ACTIONS
        if d is None or th.action_type not in table:
            continue
        compared += 1
        if d.action != table[th.action_type]:
            expect.append(res.frame)
    assert compared == 30 and expect                          # getup_front is not compared
    assert main(["replay", str(bag), "--profile", "runswift-2025", "--diff", "--against", "their", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert [f["frame"] for f in d["diff"]["frames"]] == expect
    assert all(f["logged_state"] == "their" and f["logged_reason"] in table for f in d["diff"]["frames"])
    # against offnao's own logged decisions there is nothing to compare in an imported bag
    assert main(["replay", str(bag), "--profile", "runswift-2025", "--diff", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["diff"]["differing_frames"] == 0


def test_their_ball_is_drawn_at_their_most_confident_hypothesis(tmp_path):
    bag = tmp_path / "r1.mcap"
    _bag(bag)
    rrd = tmp_path / "t.rrd"
    assert main(["replay", str(bag), "--profile", "runswift-2025", "--rrd", str(rrd)]) == 0
    pts = []
    for chunk in rrc.RrdReader(str(rrd)).stream().to_chunks():
        if str(chunk.entity_path) == "/field/robots/1/their_ball":
            b = chunk.to_record_batch()
            for name in b.schema.names:
                if name.endswith("positions"):
                    pts += [tuple(x.as_py()[0]) for x in b.column(name) if x.as_py()]
    assert len(pts) == len(ACTIONS)
    assert np.allclose(pts, [(-2500.0 + 2 * k, -20.0) for k in range(len(ACTIONS))])   # confidence 150 beats 50
