"""rUNSWift's ``VisionObstacles`` and offnao's ``VisionRobots``, both ways (docs/bags.md, the
mapping table; docs/bags-roundtrip.md, what the exporter writes).

Import: each obstacle at the middle of its leftmost and rightmost ground points (robot frame,
scaled to mm by the profile's ``[robots] scale_to_mm``). Export: each robot as an obstacle
whose two ground points are both where it was seen (offnao keeps no width).
"""

from __future__ import annotations

from typing import Any, Optional

from replay.core import records as r
from replay.core.geometry import polar_to_xy, xy_to_polar
from replay.io.bag.messages import make_message
from replay.io.bag.source import finite


def robots_seen(m: Any, scale_to_mm: float) -> tuple[Optional[r.VisionRobots], int]:
    """The robots of one ``VisionObstacles`` message, and how many of its obstacles were
    dropped: one whose middle is not finite or is at the robot's own feet (0 mm). None when
    every obstacle was dropped: a corrupt message is not "saw no robot" (which would clear the
    sightings the IMM holds)."""
    k, out = scale_to_mm, []
    for o in m.obstacles:
        a, b = o.leftmost_coordinates, o.rightmost_coordinates
        x, y = 0.5 * k * (float(a.x) + float(b.x)), 0.5 * k * (float(a.y) + float(b.y))
        d, h = xy_to_polar(x, y)
        if finite(x, y, d) and d > 0.0:
            out.append(r.RobotSighting(distance_mm=d, heading_rad=h))
    dropped = len(m.obstacles) - len(out)
    return (None if dropped and not out else r.VisionRobots(robots=out)), dropped


def obstacle_features(ts: Any, v: r.VisionRobots, scale_to_mm: float) -> list[Any]:
    """``VisionObstacleFeature``s for ``v``'s robots, in the profile's unit, z 0."""
    k, feats = 1.0 / scale_to_mm, []
    for s in v.robots:
        x, y = polar_to_xy(k * s.distance_mm, s.heading_rad)
        pt = make_message(ts, "geometry_msgs/msg/Point", x=x, y=y, z=0.0)
        feats.append(make_message(ts, "runswift_interfaces/msg/VisionObstacleFeature", leftmost_coordinates=pt,
                                  rightmost_coordinates=pt))
    return feats
