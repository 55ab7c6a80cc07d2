"""Benchmark of bag decoding: microseconds per message for each type the runswift-2025
profile reads (rosbags' CDR decoder with our type store; docs/performance.md)."""

from __future__ import annotations

import time

import numpy as np


def samples() -> dict:
    """A representative message of each type the profile reads, by type name."""
    from replay.io.bag.types import base_typestore
    T = base_typestore().types
    rif = "runswift_interfaces/msg/"
    stamp = T["builtin_interfaces/msg/Time"](sec=1, nanosec=2)
    hdr = T["std_msgs/msg/Header"](stamp=stamp, frame_id="base_footprint_from_top")
    point = T["geometry_msgs/msg/Point"](x=1.0, y=2.0, z=0.0)

    def v3():
        return T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)

    ball = T[rif + "VisionBallFeature"](ball_coordinates=point, pixel_radius=3, confidence_score=200,
                                        ball_pixel_coordinates=T["vision_msgs/msg/Point2D"](x=1.0, y=2.0))
    robot = T[rif + "CommsRobotInfo"](penalty=0, secs_till_unpenalised=0)
    team = T[rif + "CommsTeamInfo"](team_number=18, field_player_colour=0, goalkeeper_colour=1, goalkeeper=1,
                                    score=0, penalty_shot=0, single_shots=0, message_budget=0, players=[robot] * 20)
    bri = T[rif + "BehavioursRobotInfo"](player_number=2, robot_pos_x=0.0, robot_pos_y=0.0, heading=0.0,
                                         ball_pos_x=1.0, ball_pos_y=2.0, confidence=100.0, timestamp=stamp,
                                         kick_success=False, player_role=1, my_ball=False, kicking_team=False,
                                         ref_detected=0)
    body = T[rif + "BodyCommand"](action_type="walk", twist=T["geometry_msgs/msg/Twist"](linear=v3(), angular=v3()),
                                  bend=False, use_shuffle=False, left_arm_behind=False, right_arm_behind=False,
                                  blocking=False, speed=0.0, foot=False, power=0.0, extra_stable_kick=False)
    head = T[rif + "HeadCommand"](yaw=0.0, pitch=0.0, is_relative=False, yaw_speed=0.0, pitch_speed=0.0)
    px = T["vision_msgs/msg/Point2D"](x=0.0, y=0.0)
    obstacle = T[rif + "VisionObstacleFeature"](leftmost_coordinates=point, rightmost_coordinates=point,
                                                leftmost_pixel_coordinates=px, rightmost_pixel_coordinates=px)
    names = ["HeadYaw", "HeadPitch"] + [f"J{i}" for i in range(23)]
    pose = T["geometry_msgs/msg/Pose"](position=point, orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0,
                                                                                                   z=0.0, w=1.0))
    return {
        rif + "VisionBalls": T[rif + "VisionBalls"](header=hdr, ball_features=[ball]),
        rif + "VisionObstacles (2 robots)": T[rif + "VisionObstacles"](header=hdr, obstacles=[obstacle] * 2),
        rif + "MotionOdometry": T[rif + "MotionOdometry"](header=hdr, forward=1.0, left=2.0, turn=0.1),
        "sensor_msgs/msg/JointState": T["sensor_msgs/msg/JointState"](header=hdr, name=names, position=np.zeros(25),
                                                                      velocity=np.zeros(25), effort=np.zeros(25)),
        "geometry_msgs/msg/PoseStamped": T["geometry_msgs/msg/PoseStamped"](header=hdr, pose=pose),
        rif + "CommsRCGCD": T[rif + "CommsRCGCD"](packet_number=0, players_per_team=7, competition_phase=0,
                                                  competition_type=0, game_phase=0, state=3, set_play=0,
                                                  first_half=1, kicking_team=18, secs_remaining=600,
                                                  secondary_time=0, teams=[team, team]),
        rif + "CommsRCGCRRD": T[rif + "CommsRCGCRRD"](behaviours_info=bri),
        rif + "MotionCommand": T[rif + "MotionCommand"](stamp=stamp, body_command=body, head_command=head),
        "sensor_msgs/msg/Image (640x480 yuyv)": T["sensor_msgs/msg/Image"](
            header=hdr, height=480, width=640, encoding="yuv422_yuy2", is_bigendian=0, step=1280,
            data=np.zeros(640 * 480 * 2, np.uint8)),
    }


def measure(repeats: int = 3) -> dict[str, float]:
    """Microseconds to decode one message, by type (rosbags' CDR decoder)."""
    from replay.io.bag.types import base_typestore
    ts = base_typestore()
    out = {}
    for name, m in samples().items():
        typ = name.split(" ")[0]
        data = bytes(ts.serialize_cdr(m, typ))
        n = 200 if "Image" in name else 5000
        best = float("inf")
        for _ in range(repeats):
            t0 = time.perf_counter()
            for _ in range(n):
                ts.deserialize_cdr(data, typ)
            best = min(best, (time.perf_counter() - t0) / n * 1e6)
        out[f"{name} ({len(data)} B)"] = round(best, 1)
    return out
