"""The video's pixels: the field frame (mm) to image pixels, the pre-drawn field
(`FieldCanvas`), and each robot's marks in pixels for a batch of rows at once
(`robot_pixels`: a batch's numpy calls instead of a few dozen per frame; docs/performance.md,
"Fourth pass"). video.py draws and encodes the frames."""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from offnao.sinks import shapes as draw
from offnao.sinks.rerun.columns import RobotArrays
from replay.core.field import FieldGeometry

CAPTION_PX = 48


class FieldCanvas:
    """Field frame (mm, y up) -> image pixels, and the pre-drawn static field."""

    def __init__(self, field: FieldGeometry, size: tuple[int, int]):
        w, h = (int(size[0]) // 2) * 2, (int(size[1]) // 2) * 2
        self.width, self.height = w, h
        self.field = field
        xmin, xmax, ymin, ymax = draw.field_extent(field)
        fh = h - CAPTION_PX
        self.scale = min(w / (xmax - xmin), fh / (ymax - ymin))
        self.cx = w / 2 - self.scale * (xmin + xmax) / 2
        self.cy = fh / 2 + self.scale * (ymin + ymax) / 2
        self._sign = np.array([self.scale, -self.scale])
        self._offset = np.array([self.cx, self.cy])
        self.background = self._background()

    # pixel coordinates are clipped to this many pixels off the canvas (OpenCV draws in int32
    # with a few bits of shift; a far-off or huge estimate is drawn at the edge, not overflowed)
    PX_LIMIT = 1 << 20

    def px(self, xy: np.ndarray) -> np.ndarray:
        xy = np.asarray(xy, dtype=np.float64)
        if xy.shape == (2,):                                  # one point: scalar arithmetic
            return np.array(self.pt(xy[0], xy[1]), dtype=np.int32)
        a = xy * self._sign
        a += self._offset
        np.clip(a, -self.PX_LIMIT, self.PX_LIMIT, out=a)     # inf -> the limit; nan stays nan
        np.rint(a, out=a)
        nan = a != a
        if nan.any():
            a[nan] = 0.0
        return a.astype(np.int32)

    def pt(self, x: float, y: float) -> tuple[int, int]:
        """One field point (mm) as pixel coordinates, clipped like ``px``."""
        lim = self.PX_LIMIT
        u, v = self.cx + self.scale * float(x), self.cy - self.scale * float(y)
        u = 0 if u != u else int(round(min(max(u, -lim), lim)))
        v = 0 if v != v else int(round(min(max(v, -lim), lim)))
        return u, v

    def mm(self, length_mm: float, minimum: int = 1) -> int:
        v = length_mm * self.scale
        if not math.isfinite(v):
            return minimum
        return max(minimum, int(round(min(v, self.PX_LIMIT))))

    def _background(self) -> np.ndarray:
        img = np.empty((self.height, self.width, 3), np.uint8)
        img[:] = draw.bgr(draw.FIELD_GREEN)
        img[self.height - CAPTION_PX:] = (24, 24, 24)
        lay = draw.field_layers(self.field)
        white, lw = draw.bgr(draw.LINE_WHITE), self.mm(50)
        for group in (lay.markings, lay.boxes, lay.circle):
            cv2.polylines(img, [self.px(p) for p in group], False, white, lw, cv2.LINE_AA)
        yellow = draw.bgr(draw.GOAL_YELLOW)
        cv2.polylines(img, [self.px(p) for p in lay.goals], False, yellow, self.mm(60, 2), cv2.LINE_AA)
        for p in self.px(lay.posts):
            cv2.circle(img, tuple(int(v) for v in p), self.mm(self.field.post_radius_mm, 2), yellow, -1, cv2.LINE_AA)
        for p in self.px(lay.spots):
            cv2.circle(img, tuple(int(v) for v in p), self.mm(30, 2), white, -1, cv2.LINE_AA)
        return img


def cv_point(p) -> tuple[int, int]:
    """A pixel array row as an OpenCV point."""
    return int(p[0]), int(p[1])


@dataclass
class RobotPixels:
    """Every mark of a robot's rows (RobotArrays) in pixels, computed for all rows at once. A
    row's marks are drawn only where its flags say."""

    pose: np.ndarray            # (N, 2) the robot
    heading: np.ndarray         # (N, 2) the tip of its heading line
    pose_cov: np.ndarray        # (N, K, 2) the outline of its position's uncertainty
    pose_faint: np.ndarray      # (N,)
    vision: np.ndarray          # (N, 2) the detection
    sightings: np.ndarray       # (M, 2) the robots the camera saw, every row's in row order
    sighted_at: np.ndarray      # (N + 1,) row i's are sightings[sighted_at[i]:sighted_at[i + 1]]
    team_ok: np.ndarray         # (N,) a valid, finite team ball
    team: np.ndarray
    team_var: np.ndarray        # (N, K, 2) its variance's circle
    team_faint: np.ndarray
    modes: tuple["ModePixels", ...]     # stationary, then moving (drawn over it)
    velocity_ok: np.ndarray     # (N,) the moving mode's velocity is finite
    velocity: np.ndarray        # (N, 2) the tip of its arrow
    squat: np.ndarray           # (N, 2, 2) the goalie's squat range
    dive: np.ndarray            # (N, 2, 2, 2) and its two dive ranges
    hit: np.ndarray             # (N,) a crossing point to draw
    intercept: np.ndarray       # (N, 2)
    estimate: np.ndarray        # (N, 2) the chosen estimate, where the intercept line starts


@dataclass
class ModePixels:
    """One ball mode's marks in pixels, every row."""

    name: str
    hue: tuple[int, int, int]
    chosen: np.ndarray          # (N,) the mode the estimate reports
    finite: np.ndarray          # (N,) its position is finite
    point: np.ndarray           # (N, 2)
    outline_ok: np.ndarray      # (N,) its covariance is finite
    outline: np.ndarray         # (N, K, 2)
    faint: np.ndarray           # (N,)


def _finite_rows(a: np.ndarray) -> np.ndarray:
    return np.isfinite(a.reshape(len(a), -1)).all(1)


def robot_pixels(cv: FieldCanvas, a: RobotArrays) -> RobotPixels:
    px = cv.px
    pose2 = a.pose[:, :2]
    pose_strip, pose_radius = draw.uncertainty(pose2, a.pose_cov)
    team_strip, team_radius = draw.uncertainty(a.team[:, :2], var=a.team[:, 2])
    modes = []
    for name, pos, cov, hue, chosen in (
            ("stationary", a.sta_field, a.sta_cov_field, draw.STATIONARY, ~a.moving_chosen),
            ("moving", a.mov_field, a.mov_cov_field, draw.MOVING, a.moving_chosen)):
        strip, radius = draw.uncertainty(pos, cov)
        modes.append(ModePixels(name, hue, chosen, _finite_rows(pos), px(pos), _finite_rows(cov), px(strip),
                                draw.faint(radius, a.unseen_s)))
    gl = draw.goalie_line(a.pose)
    return RobotPixels(
        pose=px(pose2), heading=px(pose2 + draw.heading_arrows(a.pose)),
        pose_cov=px(pose_strip), pose_faint=draw.faint(pose_radius),
        vision=px(a.vision_field),
        sightings=px(a.sightings_field), sighted_at=np.concatenate(([0], np.cumsum(a.sighted))),
        team_ok=a.team_valid & _finite_rows(a.team), team=px(a.team[:, :2]), team_var=px(team_strip),
        team_faint=draw.faint(team_radius), modes=tuple(modes),
        velocity_ok=_finite_rows(a.mov_v_field),
        velocity=px(a.mov_field + a.mov_v_field * draw.VELOCITY_HORIZON_S),
        squat=px(gl.squat), dive=px(gl.dive),
        hit=np.isfinite(a.intercept_field[:, 0]) & a.ball_valid,
        intercept=px(a.intercept_field), estimate=px(a.est_field))
