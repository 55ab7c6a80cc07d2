"""Collect TickResults into per-robot numpy columns (shared by the Rerun sink).

One `RobotColumns` per robot holds each tick's numbers as one flat row of a Python list and
its text as one tuple while ticks arrive, and turns them into numpy arrays (`arrays()`), from
which sink.py and robot.py build every entity in bulk. The collector is bounded by what the
log has; the sink flushes it every few thousand ticks so a long generator never sits in memory
whole.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Optional

import numpy as np

from offnao.sinks import shapes as draw
from replay.loop.compare import decision_differs

NAN = math.nan


def _f(v: Optional[float]) -> float:
    return NAN if v is None else float(v)


# The numbers of one tick, in this order and width, as one flat row (`RobotColumns.num`):
# one list.extend per tick and one numpy conversion per batch, instead of a list of tuples per
# column (write_rrd of a 10-minute match: docs/performance.md, "Fourth pass").
_NUM = (("pose", 3), ("has_pose", 1), ("pose_cov", 4), ("seen", 1), ("vision", 2),
        ("ball_valid", 1), ("moving_chosen", 1), ("w", 1), ("mov", 4), ("mov_cov", 4),
        ("sta", 2), ("sta_cov", 4), ("est", 4), ("est_var", 1), ("team", 3), ("team_valid", 1),
        ("has_decision", 1), ("rel_intercept_y", 1), ("field_intercept", 2), ("unseen_s", 1),
        ("has_logged", 1), ("differs", 1), ("logged_ball", 2), ("truth_self", 2), ("pixel", 3),
        ("their", 2), ("truth_ball", 4))
_COL: dict[str, slice] = {}
WIDTH = 0
for _name, _width in _NUM:
    _COL[_name] = slice(WIDTH, WIDTH + _width)
    WIDTH += _width
# the text of one tick (`RobotColumns.text`), one tuple per tick
_TEXT = ("state", "action", "reason", "region", "why_not", "stance", "mode",
         "logged_state", "logged_action", "logged_reason", "camera")
_NAN2, _NAN3 = (NAN, NAN), (NAN, NAN, NAN)
_NO_DECISION = (0.0, NAN, NAN, NAN)
_NO_TEXT = (None, None, None, None, "")
_NO_LOGGED = (None, None, None)


@dataclass
class RobotColumns:
    robot: int
    role: Optional[str] = None
    num: list = field(default_factory=list)     # WIDTH floats per tick, in _NUM's order
    ints: list = field(default_factory=list)    # (frame, time_ns) per tick
    text: list = field(default_factory=list)    # a tuple in _TEXT's order per tick
    images: list = field(default_factory=list)  # (frame, time_ns, camera, jpeg bytes) received by each tick
    sighted: list = field(default_factory=list)  # robots the camera saw, at each tick (its newest detections)
    sightings: list = field(default_factory=list)  # their (distance, heading), flat, in tick order
    seen_ns: Optional[int] = None               # when the estimate last saw the ball (kept by clear())

    def __len__(self) -> int:
        return len(self.text)

    def add(self, res: Any) -> None:
        tick, out = res.tick, res.outputs
        if tick.info is not None:
            self.role = tick.info.role
        t_ns = int(tick.time_ns)
        self.ints += (int(tick.frame), t_ns)
        p = tick.pose
        v = tick.vision
        seen = bool(v.seen and v.distance_mm is not None and v.heading_rad is not None)
        b = out.ball
        if b.seen:
            self.seen_ns = t_ns
        mx = b.moving.x
        sx = b.stationary.x
        try:
            est_var = float(b.cov[0][0]) + float(b.cov[1][1])
        except (IndexError, TypeError):
            est_var = NAN
        t = out.team_ball
        d = out.decision
        ld = res.logged_decision
        lb = res.logged_ball
        me = res.truth_robots.get(tick.robot) if res.truth_robots else None
        tb = res.truth_ball
        th = getattr(res, "their_ball", None)
        self.num += (
            *draw.pose_array(p), p is not None, *(draw.cov2(p.cov) if p is not None else draw.NAN4),
            seen, *((v.distance_mm, v.heading_rad) if seen else _NAN2),
            bool(b.valid), b.mode == "moving", float(b.weight),
            mx[0], mx[1], mx[2] if len(mx) > 2 else 0.0, mx[3] if len(mx) > 3 else 0.0,
            *draw.cov2(b.moving.cov), sx[0], sx[1], *draw.cov2(b.stationary.cov),
            b.x_mm, b.y_mm, b.vx_mm_s, b.vy_mm_s, est_var,
            *((t.x_mm, t.y_mm, t.var_mm2) if t is not None else _NAN3), t is not None and bool(t.valid),
            *((1.0, _f(d.rel_intercept_y_mm), _f(d.field_intercept_x_mm), _f(d.field_intercept_y_mm))
              if d is not None else _NO_DECISION),
            (t_ns - self.seen_ns) / 1e9 if self.seen_ns is not None else math.inf,
            ld is not None, d is not None and ld is not None and decision_differs(d, ld),   # --diff's rule
            *((lb.x_mm, lb.y_mm) if lb is not None and lb.valid else _NAN2),
            *((me.x_mm, me.y_mm) if me is not None else _NAN2),
            *((_f(v.pixel_x), _f(v.pixel_y), _f(v.pixel_radius))
              if seen and v.pixel_x is not None and v.pixel_y is not None else _NAN3),
            *((th.x_mm, th.y_mm) if th is not None else _NAN2),
            *((tb.x_mm, tb.y_mm, tb.vx_mm_s, tb.vy_mm_s) if tb is not None else draw.NAN4),
        )
        self.text.append((
            *((d.state, d.action, d.reason, d.region, d.why_not) if d is not None else _NO_TEXT),
            tick.motion.stance if tick.motion is not None else None, b.mode,
            *((ld.state, ld.action, ld.reason) if ld is not None else _NO_LOGGED),
            v.camera if seen else None,
        ))
        if tick.robots_rx and tick.robots_rx[-1][1].robots:     # the newest robot detections since the last tick
            seen_now = tick.robots_rx[-1][1].robots
            self.sighted.append(len(seen_now))
            self.sightings += [v for s in seen_now for v in (s.distance_mm, s.heading_rad)]
        else:
            self.sighted.append(0)
        for im in getattr(res, "images", ()):
            if im.encoding == "jpeg":
                self.images.append((int(tick.frame), t_ns, im.camera, im.data))

    def clear(self) -> None:
        self.num.clear()
        self.ints.clear()
        self.text.clear()
        self.images.clear()
        self.sighted.clear()
        self.sightings.clear()

    def arrays(self) -> "RobotArrays":
        n = len(self.text)
        num = np.array(self.num, dtype=np.float64).reshape(n, WIDTH)
        ints = np.array(self.ints, dtype=np.int64).reshape(n, 2)
        text = [list(c) for c in zip(*self.text)] if n else [[] for _ in _TEXT]
        txt = dict(zip(_TEXT, text))

        def c(name: str, k: Optional[int] = None) -> np.ndarray:
            a = num[:, _COL[name]]
            return np.ascontiguousarray(a) if k else a[:, 0].copy()

        def flag(name: str) -> np.ndarray:
            return num[:, _COL[name]][:, 0] != 0.0

        pose = c("pose", 3)
        th = pose[:, 2]
        mov = c("mov", 4)
        est = c("est", 4)
        vis = c("vision", 2)
        seen = flag("seen")
        vis_rel = draw.polar_to_robot(np.where(seen, vis[:, 0], 0.0), np.where(seen, vis[:, 1], 0.0))
        sighted = np.array(self.sighted, dtype=np.int64)
        polar = np.array(self.sightings, dtype=np.float64).reshape(-1, 2)
        at = np.repeat(np.arange(n), sighted)
        return RobotArrays(
            robot=self.robot, role=self.role,
            frame=ints[:, 0].copy(), time_ns=ints[:, 1].copy(),
            pose=pose, has_pose=flag("has_pose"),
            pose_cov=c("pose_cov", 4).reshape(n, 2, 2),
            seen=seen, vision=vis, vision_field=draw.robot_to_field(pose, vis_rel),
            ball_valid=flag("ball_valid"),
            moving_chosen=flag("moving_chosen"),
            w=c("w"),
            mov_field=draw.robot_to_field(pose, mov[:, :2]),
            mov_v_field=draw.rotate_vectors(th, mov[:, 2:4]),
            mov_cov_field=draw.rotate_cov(th, c("mov_cov", 4).reshape(n, 2, 2)),
            sta_field=draw.robot_to_field(pose, c("sta", 2)),
            sta_cov_field=draw.rotate_cov(th, c("sta_cov", 4).reshape(n, 2, 2)),
            est=est, est_field=draw.robot_to_field(pose, est[:, :2]),
            est_var=c("est_var"),
            team=c("team", 3),
            team_valid=flag("team_valid"),
            has_decision=flag("has_decision"),
            state=txt["state"], action=txt["action"], reason=txt["reason"],
            region=txt["region"],
            intercept_field=draw.intercept_points(pose, c("rel_intercept_y"), c("field_intercept", 2)),
            stance=txt["stance"], mode=txt["mode"],
            truth_self=c("truth_self", 2),
            truth_ball=c("truth_ball", 4),
            pixel=c("pixel", 3),
            their=c("their", 2),
            cameras=txt["camera"],
            images=list(self.images),
            unseen_s=c("unseen_s"), why_not=txt["why_not"],
            has_logged=flag("has_logged"), logged_state=txt["logged_state"],
            logged_action=txt["logged_action"], logged_reason=txt["logged_reason"],
            differs=flag("differs"),
            logged_field=draw.robot_to_field(pose, c("logged_ball", 2)),
            sighted=sighted,
            sightings_field=draw.robot_to_field(pose[at], draw.polar_to_robot(polar[:, 0], polar[:, 1])),
        )


@dataclass
class RobotArrays:
    robot: int
    role: Optional[str]
    frame: np.ndarray
    time_ns: np.ndarray
    pose: np.ndarray
    has_pose: np.ndarray
    pose_cov: np.ndarray
    seen: np.ndarray
    vision: np.ndarray
    vision_field: np.ndarray
    ball_valid: np.ndarray
    moving_chosen: np.ndarray
    w: np.ndarray
    mov_field: np.ndarray
    mov_v_field: np.ndarray
    mov_cov_field: np.ndarray
    sta_field: np.ndarray
    sta_cov_field: np.ndarray
    est: np.ndarray
    est_field: np.ndarray
    est_var: np.ndarray
    team: np.ndarray
    team_valid: np.ndarray
    has_decision: np.ndarray
    state: list
    action: list
    reason: list
    region: list
    intercept_field: np.ndarray       # (N, 2) the decision's crossing point, field frame (nan: none)
    stance: list
    mode: list
    truth_self: np.ndarray
    truth_ball: np.ndarray
    pixel: np.ndarray                 # (N, 3) the detection's pixel x, y, radius (nan: none)
    their: np.ndarray                 # (N, 2) the robot's own filter's ball, field frame (nan: none)
    cameras: list                     # the detection's camera per tick (None: no detection)
    images: list                      # (frame, time_ns, camera, jpeg) of the images received
    unseen_s: np.ndarray              # (N,) seconds since the estimate last saw the ball (inf: not yet)
    why_not: list                     # the decision's "why not" line ("" if none)
    has_logged: np.ndarray            # (N,) the tick has a logged decision
    logged_state: list
    logged_action: list
    logged_reason: list
    differs: np.ndarray               # (N,) the logged decision differs from the recomputed one
    logged_field: np.ndarray          # (N, 2) the logged ball estimate, field frame (nan: none)
    sighted: np.ndarray               # (N,) robots the camera saw (the tick's newest detections)
    sightings_field: np.ndarray       # (sum(sighted), 2) where, field frame, in tick order

    def __len__(self) -> int:
        return len(self.frame)

    @property
    def distance(self) -> np.ndarray:
        return np.hypot(self.est[:, 0], self.est[:, 1])

    @property
    def speed(self) -> np.ndarray:
        return np.hypot(self.est[:, 2], self.est[:, 3])

    @property
    def truth_distance(self) -> np.ndarray:
        return np.hypot(self.truth_ball[:, 0] - self.truth_self[:, 0],
                        self.truth_ball[:, 1] - self.truth_self[:, 1])

    @property
    def truth_speed(self) -> np.ndarray:
        return np.hypot(self.truth_ball[:, 2], self.truth_ball[:, 3])
