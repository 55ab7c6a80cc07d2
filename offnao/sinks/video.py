"""The video sink: a top-down field rendering with OpenCV, encoded as H.264 with PyAV.

One frame per tick of the followed robot (default: the goalie); the other robots are
drawn as last seen (sample-and-hold, like the Rerun view at that time). The drawing shows
what the Rerun field view shows (same geometry from offnao/draw.py, same colours) plus a
caption with the time, the goalie's state, action and reason. Encoded with libx264,
yuv420p, even dimensions, +faststart, so browsers play it.
"""

from __future__ import annotations

import math
import queue
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Optional

import av
import cv2
import numpy as np

from offnao.sinks import shapes as draw
from offnao.sinks.canvas import CAPTION_PX, FieldCanvas, RobotPixels, cv_point, robot_pixels
from offnao.sinks.rerun.columns import RobotArrays, RobotColumns
from replay.core.field import SPL2011, FieldGeometry
from replay.io.atomic import AtomicPath


class NothingToDraw(ValueError):
    """The results hold no tick of the followed robot: an empty video is not written."""

FONT = cv2.FONT_HERSHEY_SIMPLEX


@dataclass
class VideoSummary:
    frames: int
    width: int
    height: int
    path: Optional[str] = None
    robot: Optional[int] = None
    seconds: float = 0.0

    @property
    def render_fps(self) -> float:
        return self.frames / self.seconds if self.seconds > 0 else 0.0


def _outline(img: np.ndarray, strip: np.ndarray, faint: bool, rgb, thick: int) -> None:
    """An uncertainty outline: faint ones (shapes.faint) thin and faded into the field's green."""
    col = draw.bgr(draw.fade(rgb) if faint else rgb)
    cv2.polylines(img, [strip], False, col, 1 if faint else thick, cv2.LINE_AA)


def draw_robot(img: np.ndarray, cv: FieldCanvas, a: RobotArrays, i: int = -1,
               pix: Optional[RobotPixels] = None) -> None:
    """Everything of robot `a` (row i) that the Rerun field view shows. `pix`: the arrays'
    marks in pixels (robot_pixels), computed here if not given."""
    aa = cv2.LINE_AA
    p = robot_pixels(cv, a) if pix is None else pix
    rgb = draw.robot_colour(a.robot)
    colour = draw.bgr(rgb)
    if a.has_pose[i]:
        c = cv_point(p.pose[i])
        _outline(img, p.pose_cov[i], bool(p.pose_faint[i]), rgb, 1)
        cv2.circle(img, c, cv.mm(100, 3), colour, -1, aa)
        cv2.line(img, c, cv_point(p.heading[i]), colour, 2, aa)
        cv2.putText(img, str(a.robot), (c[0] + 8, c[1] - 8), FONT, 0.45, (255, 255, 255), 1, aa)
    if a.seen[i]:
        cv2.circle(img, cv_point(p.vision[i]), 3, draw.bgr(draw.VISION), -1, aa)
    row = i % len(a)
    for k in range(int(p.sighted_at[row]), int(p.sighted_at[row + 1])):     # the robots its camera saw
        cv2.circle(img, cv_point(p.sightings[k]), 4, draw.bgr(draw.SIGHTED), -1, aa)
    if p.team_ok[i]:
        _outline(img, p.team_var[i], bool(p.team_faint[i]), draw.TEAM, 1)
        cv2.circle(img, cv_point(p.team[i]), 4, draw.bgr(draw.TEAM), -1, aa)
    if a.ball_valid[i]:
        for m in p.modes:
            if not m.finite[i]:
                continue
            on = bool(m.chosen[i])
            rgb_mode = m.hue if on else draw.dim(m.hue)
            col = draw.bgr(rgb_mode)
            thick = 2 if on else 1
            if m.outline_ok[i]:
                _outline(img, m.outline[i], bool(m.faint[i]), rgb_mode, thick)
            c = cv_point(m.point[i])
            if m.name == "moving" and p.velocity_ok[i]:
                cv2.arrowedLine(img, c, cv_point(p.velocity[i]), col, thick, aa, tipLength=0.15)
            cv2.circle(img, c, 6 if on else 4, col, -1, aa)
    if a.has_decision[i] and a.has_pose[i]:
        for seg in p.dive[i]:
            cv2.line(img, cv_point(seg[0]), cv_point(seg[1]), draw.bgr(draw.DIVE), 2, aa)
        sq = p.squat[i]
        cv2.line(img, cv_point(sq[0]), cv_point(sq[1]), draw.bgr(draw.SQUAT), 3, aa)
        if p.hit[i]:
            ip = cv_point(p.intercept[i])
            cv2.line(img, cv_point(p.estimate[i]), ip, draw.bgr(draw.INTERCEPT), 1, aa)
            cv2.circle(img, ip, 6, draw.bgr(draw.INTERCEPT), -1, aa)


def draw_truth(img: np.ndarray, cv: FieldCanvas, res: Any) -> None:
    aa = cv2.LINE_AA
    for _, tr in sorted((res.truth_robots or {}).items()):
        c = cv.pt(tr.x_mm, tr.y_mm)
        col = draw.bgr(draw.truth_robot_colour(tr))
        cv2.circle(img, c, cv.mm(120, 4), col, 1, aa)
        cv2.line(img, c, cv.pt(tr.x_mm + 200.0 * math.cos(tr.theta_rad), tr.y_mm + 200.0 * math.sin(tr.theta_rad)),
                 col, 1, aa)
    tb = res.truth_ball
    if tb is not None:
        c = cv.pt(tb.x_mm, tb.y_mm)
        cv2.circle(img, c, cv.mm(cv.field.ball_radius_mm, 4), draw.bgr(draw.TRUTH_BALL), -1, aa)
        cv2.circle(img, c, cv.mm(cv.field.ball_radius_mm, 4), (0, 0, 0), 1, aa)


def caption(img: np.ndarray, cv: FieldCanvas, res: Any, a: RobotArrays, i: int, role: Optional[str]) -> None:
    """The time, robot, role (as at this tick), ball mode and decision of row i of `a`."""
    y0 = cv.height - CAPTION_PX
    t = res.time_ns / 1e9
    line1 = f"t {t:9.3f} s  frame {res.frame}  robot {a.robot}"
    if role:
        line1 += f" ({role})"
    line1 += f"  ball {a.mode[i]}  w {a.w[i]:.2e}"
    if a.has_decision[i]:
        line1 += f"  state {a.state[i]} -> {a.action[i]}"
        if a.region[i]:
            line1 += f" [{a.region[i]}]"
    reason = a.reason[i] if a.has_decision[i] else ""
    cv2.putText(img, line1, (8, y0 + 18), FONT, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
    if reason:
        max_chars = max(10, int(cv.width / 7.2))
        if len(reason) > max_chars:
            reason = reason[:max_chars - 3] + "..."
        cv2.putText(img, reason, (8, y0 + 40), FONT, 0.45, (200, 230, 255), 1, cv2.LINE_AA)


def render_frame(cv: FieldCanvas, follow: int, latest: dict[int, tuple[RobotArrays, int, RobotPixels]],
                 res: Any, role: Optional[str]) -> np.ndarray:
    """One BGR frame: the field, truth, every robot as last seen (its arrays, the row of its
    latest tick and the arrays' pixels), the caption."""
    img = cv.background.copy()
    draw_truth(img, cv, res)
    for rid in sorted(latest):
        if rid != follow:
            draw_robot(img, cv, *latest[rid])
    a, i, pix = latest[follow]
    draw_robot(img, cv, a, i, pix)
    caption(img, cv, res, a, i, role)
    return img


def write_mp4(results: Iterable[Any], path, *, field: FieldGeometry = SPL2011, robot: Optional[int] = None,
              fps: int = 30, size: tuple[int, int] = (960, 640), crf: int = 23,
              preset: str = "ultrafast") -> VideoSummary:
    """Render one frame per tick of `robot` (default: the goalie, else the lowest robot
    number seen in the first results) into an H.264 .mp4 at `fps`."""
    t0 = time.perf_counter()
    follow, it = draw.pick_robot(results, robot)
    cv = FieldCanvas(field, size)
    path = Path(path)
    out = AtomicPath(path)
    try:
        summary = _encode(it, out.tmp, follow, cv, fps, crf, preset)
        out.commit()
    except BaseException:
        out.abort()
        raise
    summary.path, summary.seconds = str(path), time.perf_counter() - t0
    return summary


def _encode(it, path: Path, follow: Optional[int], cv: "FieldCanvas", fps: int, crf: int,
            preset: str) -> VideoSummary:
    # Drawing (here) and encoding (a worker thread; PyAV's encode runs without the GIL)
    # overlap; the bounded queue keeps memory flat.
    q: queue.Queue = queue.Queue(maxsize=8)
    with av.open(str(path), mode="w", format="mp4", options={"movflags": "+faststart"}) as container:
        stream = container.add_stream("libx264", rate=fps)
        stream.width, stream.height = cv.width, cv.height
        stream.pix_fmt = "yuv420p"
        stream.options = {"preset": preset, "crf": str(crf)}
        errors: list[BaseException] = []

        def encoder() -> None:
            try:
                while True:
                    item = q.get()
                    if item is None:
                        break
                    n, yuv = item
                    frame = av.VideoFrame.from_ndarray(yuv, format="yuv420p")
                    frame.pts = n
                    for packet in stream.encode(frame):
                        container.mux(packet)
                for packet in stream.encode():
                    container.mux(packet)
            except BaseException as e:  # surfaced in the caller
                errors.append(e)
                while q.get() is not None:  # drain so the producer never blocks
                    pass

        worker = threading.Thread(target=encoder, name="offnao-x264", daemon=True)
        worker.start()
        drawer = _Drawer(cv, follow, q, errors)
        try:
            batch: list = []
            for res in it:
                if errors:
                    break
                batch.append(res)
                if len(batch) >= BATCH:
                    drawer.draw(batch)
                    batch = []
            if batch and not errors:
                drawer.draw(batch)
        finally:
            q.put(None)
            worker.join()
        if errors:
            raise errors[0]
    if drawer.frames == 0:
        raise NothingToDraw(f"no ticks of robot {follow} to draw" if follow is not None else "no ticks to draw")
    return VideoSummary(drawer.frames, cv.width, cv.height, str(path), follow)


# results turned into columns at a time: one RobotColumns.arrays() call per robot per batch
# instead of one per tick (its numpy calls cost the same for 1 row or 1,000)
BATCH = 512


class _Drawer:
    """Draws the followed robot's ticks, each with every robot as last seen, onto the queue."""

    def __init__(self, cv: FieldCanvas, follow: Optional[int], q: queue.Queue, errors: list) -> None:
        self.cv, self.follow, self.q, self.errors = cv, follow, q, errors     # errors: the encoder's
        self.cols: dict[int, RobotColumns] = {}
        # each robot's arrays, the row of its last tick and the arrays' pixels
        self.latest: dict[int, tuple[RobotArrays, int, RobotPixels]] = {}
        self.role: Optional[str] = None                         # the followed robot's, as at its last tick
        self.frames = 0

    def draw(self, batch: list) -> None:
        by_robot: dict[int, list] = {}
        for res in batch:
            by_robot.setdefault(res.robot, []).append(res)
        arrays: dict[int, tuple[RobotArrays, RobotPixels]] = {}
        for rid, rs in by_robot.items():
            col = self.cols.get(rid)
            if col is None:
                col = self.cols[rid] = RobotColumns(rid)
            col.clear()                                   # keeps the role and when it last saw the ball
            for res in rs:
                col.add(res)
            a = col.arrays()
            arrays[rid] = (a, robot_pixels(self.cv, a))
        row = dict.fromkeys(by_robot, -1)
        for res in batch:
            rid = res.robot
            row[rid] += 1
            a, pix = arrays[rid]
            self.latest[rid] = (a, row[rid], pix)
            if rid != self.follow:
                continue
            if self.errors:                               # the encoder failed: stop drawing
                return
            if res.tick.info is not None:
                self.role = res.tick.info.role
            img = render_frame(self.cv, rid, self.latest, res, self.role)
            self.q.put((self.frames, cv2.cvtColor(img, cv2.COLOR_BGR2YUV_I420)))
            self.frames += 1
