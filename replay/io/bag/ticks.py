"""The tick rule for bags: which camera frames a robot had, when its log only says where it
saw a ball (docs/bags.md, "Ticks").

A rUNSWift robot publishes ``/vision/VBalls`` only when a ball was found, but every camera
frame is a tick of the pipeline (an unseen frame is evidence too: the filter predicts, the
goalie counts frames unseen). So:

1. **Images recorded**: every image is a tick, at its receive time, with its camera. A
   detection belongs to the image with the same header stamp; a detection whose image was
   not recorded is a tick of its own.
2. **No images**: the detections are ticks, and the frames between them are synthesised at
   the cameras' combined rate (``fps_per_camera`` x cameras: 30 Hz for rUNSWift's 15 + 15),
   *phase-locked to the detections*: a synthetic tick falls every period after a detection,
   stopping half a period before the next one; before the first detection they run back
   from it to the robot's first message, after the last one forward to its last message.
   With no detection at all, the grid starts at the first message.

All times are the bag's receive times (one clock for every topic of a robot).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional


@dataclass(frozen=True)
class Detection:
    """What one VBalls message gave (seen: a detection passed the confidence threshold)."""

    time_ns: int
    stamp_ns: int                      # header stamp (the image's capture time)
    seen: bool
    distance_mm: Optional[float] = None
    heading_rad: Optional[float] = None
    camera: Optional[str] = None
    pixel_x: Optional[float] = None
    pixel_y: Optional[float] = None
    pixel_radius: Optional[float] = None


@dataclass(frozen=True)
class Frame:
    """An image's receive time, capture stamp and camera."""

    time_ns: int
    stamp_ns: int
    camera: str


@dataclass(frozen=True)
class Tick:
    time_ns: int
    detection: Optional[Detection]     # None: a frame with no VBalls message
    camera: Optional[str]
    synthetic: bool                    # no image nor VBalls message: made by the rule


def from_images(frames: list[Frame], detections: list[Detection]) -> list[Tick]:
    """Rule 1: a tick per image, with the detection of the same stamp; orphans on their own."""
    by_stamp = {d.stamp_ns: d for d in detections}
    ticks, used = [], set()
    for f in frames:
        d = by_stamp.get(f.stamp_ns)
        if d is not None:
            used.add(d.stamp_ns)
        ticks.append(Tick(f.time_ns, d, f.camera, False))
    for d in detections:
        if d.stamp_ns not in used:
            ticks.append(Tick(d.time_ns, d, d.camera, False))
    ticks.sort(key=lambda t: t.time_ns)
    return ticks


def synthesise(detections: list[Detection], start_ns: int, end_ns: int, period_ns: float) -> list[Tick]:
    """Rule 2: the detections, and phase-locked synthetic frames between them.

    Frame k after a detection at d is at ``d + ceil(k * period_ns)`` (before the first one,
    ``d - floor(k * period_ns)``): never before the frame it stands for, so it sees the inputs
    stamped at that frame (a rounded 33,333,333 ns step drifts up to ~70 ns early in a second).
    The forward run keeps a frame up to period / 1000 past ``end_ns``: the last message of a
    producer that itself steps a rounded period arrives that little early.
    """
    if not period_ns > 0:
        raise ValueError("the tick period must be positive")
    dets = sorted(detections, key=lambda d: d.time_ns)
    ticks: list[Tick] = []
    half = period_ns / 2.0
    slack = period_ns / 1000.0      # a producer's rounded period (k x 33,333,333 ns) ends a little early

    def run(origin: int, stop) -> None:
        k = 1
        t = origin + math.ceil(period_ns)
        while stop(t):
            ticks.append(Tick(t, None, None, True))
            k += 1
            t = origin + math.ceil(k * period_ns)

    if not dets:
        ticks.append(Tick(start_ns, None, None, True))
        run(start_ns, lambda t: t <= end_ns + slack)
        return ticks
    first = dets[0].time_ns
    back = []
    k = 1
    t = first - math.floor(period_ns)
    while t >= start_ns:
        back.append(Tick(t, None, None, True))
        k += 1
        t = first - math.floor(k * period_ns)
    ticks.extend(reversed(back))
    for i, d in enumerate(dets):
        ticks.append(Tick(d.time_ns, d, d.camera, False))
        nxt = dets[i + 1].time_ns if i + 1 < len(dets) else None
        run(d.time_ns, (lambda t, n=nxt: t < n - half) if nxt is not None else (lambda t: t <= end_ns + slack))
    return ticks
