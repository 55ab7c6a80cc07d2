"""The camera view: a robot's logged images (JPEG, as the log holds them) with the ball
detection drawn over them as a circle where the vision found it (its pixel centre and
radius). Off-Nao's main view: the field view cannot show why a ball was missed.

camera/robots/N/top, camera/robots/N/bottom           EncodedImage, one row per image
camera/robots/N/top/ball, camera/robots/N/bottom/ball  Points2D circle, one row per tick
                                                       with a detection in that camera
"""

from __future__ import annotations

import numpy as np
import rerun as rr

from offnao.sinks import shapes as draw
from offnao.sinks.rerun.columns import RobotArrays

CAMERAS = ("top", "bottom")


def send_camera(sink, a: RobotArrays) -> None:
    rid = a.robot
    for cam in CAMERAS:
        base = f"camera/robots/{rid}/{cam}"
        rows = [im for im in a.images if im[2] == cam]
        if rows:
            fr = np.asarray([im[0] for im in rows], np.int64)
            t = np.asarray([im[1] for im in rows], np.int64)
            sink._send(base, fr, t, rr.EncodedImage.columns(blob=[im[3] for im in rows],
                                                            media_type=["image/jpeg"] * len(rows)))
            sink.cameras.setdefault(rid, set()).add(cam)
        hit = np.array([c == cam for c in a.cameras], dtype=bool) & np.isfinite(a.pixel[:, 0])
        if hit.any():
            if f"{base}/ball" not in sink._styled:
                sink._styled.add(f"{base}/ball")
                sink._static(f"{base}/ball", rr.LineStrips2D.from_fields(colors=draw.rgba32(draw.VISION), radii=-2.0,
                                                                         draw_order=10))
            radii = np.where(np.isfinite(a.pixel[hit, 2]), a.pixel[hit, 2], 10.0)
            rings = draw.circles(a.pixel[hit, :2], radii)
            sink._send(f"{base}/ball", a.frame, a.time_ns, rr.LineStrips2D.columns(strips=rings).partition(
                np.ones(int(hit.sum()), np.int32)), mask=hit)
