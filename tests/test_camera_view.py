"""The camera view: a bag's images reach the .rrd (JPEG), with the detection's circle drawn
where the vision found the ball in that image."""

from __future__ import annotations

import math

import cv2
import numpy as np
import rerun.chunk as rrc
from rosbags.rosbag2 import StoragePlugin, Writer

from offnao.cli.main import main
from replay.io.bag.types import base_typestore

W, H = 160, 120
FRAME_NS = 66_666_667          # 15 fps for the one camera


def _yuyv(cx: float, cy: float, r: float) -> np.ndarray:
    """A grey image with an orange disc, as YUYV 4:2:2 (2 bytes a pixel)."""
    bgr = np.full((H, W, 3), 90, np.uint8)
    cv2.circle(bgr, (int(cx), int(cy)), int(r), (0, 120, 255), -1)
    yuv = cv2.cvtColor(bgr, cv2.COLOR_BGR2YUV)
    out = np.empty((H, W, 2), np.uint8)
    out[:, :, 0] = yuv[:, :, 0]
    out[:, 0::2, 1] = yuv[:, 0::2, 1]
    out[:, 1::2, 1] = yuv[:, 1::2, 2]
    return out.reshape(-1)


def _bag(path, frames: int = 12):
    ts = base_typestore()
    T = ts.types
    with Writer(path, version=9, storage_plugin=StoragePlugin.SQLITE3) as w:
        c_img = w.add_connection("/camera/top/raw_image", "sensor_msgs/msg/Image", typestore=ts)
        c_vb = w.add_connection("/vision/VBalls", "runswift_interfaces/msg/VisionBalls", typestore=ts)
        c_odo = w.add_connection("/motion_odometry", "runswift_interfaces/msg/MotionOdometry", typestore=ts)
        c_info = w.add_connection("/robot_info", "runswift_interfaces/msg/CommsRobotPlayerInfo", typestore=ts)
        t0 = 1_700_000_000_000_000_000
        w.write(c_info, t0, ts.serialize_cdr(T["runswift_interfaces/msg/CommsRobotPlayerInfo"](
            player_number=1, team_number=18, dynamic_player_number=1, current_players=np.zeros(7, np.uint8)),
            "runswift_interfaces/msg/CommsRobotPlayerInfo"))
        circles = []
        for k in range(frames):
            t = t0 + k * FRAME_NS
            stamp = T["builtin_interfaces/msg/Time"](sec=t // 10 ** 9, nanosec=t % 10 ** 9)
            hdr = T["std_msgs/msg/Header"](stamp=stamp, frame_id="base_footprint_from_top")
            cx, cy, rad = 40.0 + 6 * k, 60.0, 9.0
            circles.append((cx, cy, rad))
            img = T["sensor_msgs/msg/Image"](header=hdr, height=H, width=W, encoding="yuv422_yuy2", is_bigendian=0,
                                             step=2 * W, data=_yuyv(cx, cy, rad))
            w.write(c_img, t, ts.serialize_cdr(img, "sensor_msgs/msg/Image"))
            w.write(c_odo, t, ts.serialize_cdr(T["runswift_interfaces/msg/MotionOdometry"](
                header=hdr, forward=float(k), left=0.0, turn=0.0), "runswift_interfaces/msg/MotionOdometry"))
            if k % 3 != 2:                     # every third image has no ball found
                ball = T["runswift_interfaces/msg/VisionBallFeature"](
                    ball_coordinates=T["geometry_msgs/msg/Point"](x=1500.0, y=100.0 * math.sin(k), z=0.0),
                    ball_pixel_coordinates=T["vision_msgs/msg/Point2D"](x=cx, y=cy), pixel_radius=int(rad),
                    confidence_score=230)
                vb = T["runswift_interfaces/msg/VisionBalls"](header=hdr, ball_features=[ball])
                w.write(c_vb, t + 5_000_000, ts.serialize_cdr(vb, "runswift_interfaces/msg/VisionBalls"))
    return circles


def _rows(rrd):
    out: dict[str, list] = {}
    for chunk in rrc.RrdReader(str(rrd)).stream().to_chunks():
        out.setdefault(str(chunk.entity_path), []).append(chunk.to_record_batch())
    return out


def test_images_and_detection_circles_reach_the_recording(tmp_path):
    bag = tmp_path / "robot1"
    circles = _bag(bag)
    rrd = tmp_path / "cam.rrd"
    assert main(["replay", str(bag), "--profile", "runswift-2025", "--rrd", str(rrd)]) == 0
    rows = _rows(rrd)
    imgs = [b for b in rows.get("/camera/robots/1/top", [])]
    blobs = []
    for b in imgs:
        for name in b.schema.names:
            if name.endswith("blob"):
                blobs += [bytes(x.as_py()[0]) if isinstance(x.as_py(), list) else bytes(x.as_py())
                          for x in b.column(name)]
    assert len(blobs) == 12                                    # one image a frame, as recorded
    first = cv2.imdecode(np.frombuffer(blobs[0], np.uint8), cv2.IMREAD_COLOR)
    assert first.shape == (H, W, 3)
    cx, cy, _ = circles[0]
    b, g, r = (int(v) for v in first[int(cy), int(cx)])      # the orange disc survived YUYV -> JPEG
    assert r > 200 and b < 80, (b, g, r)
    rings = []
    for batch in rows.get("/camera/robots/1/top/ball", []):
        for name in batch.schema.names:
            if name.endswith("strips"):
                rings += [np.asarray(x.as_py()[0]) for x in batch.column(name)]
    seen = [c for k, c in enumerate(circles) if k % 3 != 2]
    assert len(rings) == len(seen) == 8                       # a circle for every detection, none for misses
    for ring, (cx, cy, rad) in zip(rings, seen):
        centre = ring[:-1].mean(axis=0)
        assert np.allclose(centre, [cx, cy], atol=1e-6)
        assert np.allclose(np.hypot(*(ring - centre).T), rad, atol=1e-6)


def test_the_layout_gains_a_camera_tab_only_with_images(tmp_path):
    bag = tmp_path / "robot1"
    _bag(bag, frames=4)
    with_images, without = tmp_path / "a.rrd", tmp_path / "b.rrd"
    assert main(["replay", str(bag), "--profile", "runswift-2025", "--rrd", str(with_images)]) == 0
    assert main(["sim", "penalty", "--shots", "1", "--seed", "1", "--out", str(tmp_path / "p.mcap")]) == 0
    assert main(["replay", str(tmp_path / "p.mcap"), "--rrd", str(without)]) == 0

    def names(path):
        reader = rrc.RrdReader(str(path))
        (bp,) = reader.blueprints()
        text = []
        for c in reader.stream(store=bp).to_chunks():
            b = c.to_record_batch()
            for col in b.schema.names:
                if col.endswith("name"):
                    text += [str(v.as_py()) for v in b.column(col)]
        return " ".join(text)

    assert "Camera 1" in names(with_images) and "1: top camera" in names(with_images)
    assert "Camera" not in names(without)
