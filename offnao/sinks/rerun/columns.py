"""Collect TickResults into per-robot numpy columns (shared by the Rerun sink).

One `RobotColumns` per robot holds plain Python lists while ticks arrive and turns them
into numpy arrays (`arrays()`), from which sink.py and robot.py build every entity in bulk. The
collector is bounded by what the log has; the sink flushes it every few thousand ticks
so a long generator never sits in memory whole.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Optional

import numpy as np

from offnao.sinks import shapes as draw
from replay.loop.compare import decision_diffs

NAN = math.nan


def _f(v: Optional[float]) -> float:
    return NAN if v is None else float(v)


@dataclass
class RobotColumns:
    robot: int
    role: Optional[str] = None
    frame: list = field(default_factory=list)
    time_ns: list = field(default_factory=list)
    pose: list = field(default_factory=list)          # (x, y, theta)
    has_pose: list = field(default_factory=list)
    pose_cov: list = field(default_factory=list)      # 2x2
    seen: list = field(default_factory=list)
    vision: list = field(default_factory=list)        # (distance, heading)
    vision_cam: list = field(default_factory=list)    # (distance, heading, camera) for the camera view
    ball_valid: list = field(default_factory=list)
    moving_chosen: list = field(default_factory=list)
    w: list = field(default_factory=list)
    mov: list = field(default_factory=list)           # (x, y, vx, vy) robot frame
    mov_cov: list = field(default_factory=list)
    sta: list = field(default_factory=list)           # (x, y) robot frame
    sta_cov: list = field(default_factory=list)
    est: list = field(default_factory=list)           # chosen (x, y, vx, vy) robot frame
    est_var: list = field(default_factory=list)       # trace of the chosen position covariance
    team: list = field(default_factory=list)          # (x, y, var)
    team_valid: list = field(default_factory=list)
    has_decision: list = field(default_factory=list)
    state: list = field(default_factory=list)
    action: list = field(default_factory=list)
    reason: list = field(default_factory=list)
    region: list = field(default_factory=list)
    rel_intercept_y: list = field(default_factory=list)     # robot rule: y on the robot's line
    field_intercept: list = field(default_factory=list)     # field rule: (x, y) on the goal line
    stance: list = field(default_factory=list)
    mode: list = field(default_factory=list)
    truth_self: list = field(default_factory=list)    # this robot's true (x, y), nan if none
    truth_ball: list = field(default_factory=list)    # (x, y, vx, vy), nan if none
    their: list = field(default_factory=list)         # the robot's own filter's ball, field (x, y), nan if none
    pixel: list = field(default_factory=list)         # the detection in its image: (x, y, radius), nan if none
    images: list = field(default_factory=list)        # (frame, time_ns, camera, jpeg bytes) received by each tick
    unseen_s: list = field(default_factory=list)      # seconds since the estimate last saw the ball (inf: never)
    why_not: list = field(default_factory=list)
    # what happened (the log's own outputs), beside what the replay recomputed
    has_logged: list = field(default_factory=list)    # the tick has a logged decision
    logged_state: list = field(default_factory=list)
    logged_action: list = field(default_factory=list)
    logged_reason: list = field(default_factory=list)
    differs: list = field(default_factory=list)       # logged and recomputed decision differ (state or action)
    logged_ball: list = field(default_factory=list)   # the logged chosen estimate (x, y) robot frame, nan if none
    seen_ns: Optional[int] = None                     # when the estimate last saw the ball (kept by clear())

    def __len__(self) -> int:
        return len(self.frame)

    def add(self, res: Any) -> None:
        tick, out = res.tick, res.outputs
        if tick.info is not None:
            self.role = tick.info.role
        self.frame.append(int(tick.frame))
        self.time_ns.append(int(tick.time_ns))
        p = tick.pose
        self.pose.append(draw.pose_array(p))
        self.has_pose.append(p is not None)
        self.pose_cov.append(draw.cov2(p.cov) if p is not None else [[NAN, NAN], [NAN, NAN]])
        v = tick.vision
        seen = bool(v.seen and v.distance_mm is not None and v.heading_rad is not None)
        self.seen.append(seen)
        self.vision.append((v.distance_mm, v.heading_rad) if seen else (NAN, NAN))
        self.vision_cam.append((v.distance_mm, v.heading_rad, v.camera))

        b = out.ball
        if b.seen:
            self.seen_ns = int(tick.time_ns)
        self.unseen_s.append((tick.time_ns - self.seen_ns) / 1e9 if self.seen_ns is not None else math.inf)
        self.ball_valid.append(bool(b.valid))
        self.moving_chosen.append(b.mode == "moving")
        self.mode.append(b.mode)
        self.w.append(float(b.weight))
        mx = b.moving.x
        self.mov.append((mx[0], mx[1], mx[2] if len(mx) > 2 else 0.0, mx[3] if len(mx) > 3 else 0.0))
        self.mov_cov.append(draw.cov2(b.moving.cov))
        sx = b.stationary.x
        self.sta.append((sx[0], sx[1]))
        self.sta_cov.append(draw.cov2(b.stationary.cov))
        self.est.append((b.x_mm, b.y_mm, b.vx_mm_s, b.vy_mm_s))
        try:
            self.est_var.append(float(b.cov[0][0]) + float(b.cov[1][1]))
        except (IndexError, TypeError):
            self.est_var.append(NAN)

        t = out.team_ball
        self.team_valid.append(t is not None and bool(t.valid))
        self.team.append((t.x_mm, t.y_mm, t.var_mm2) if t is not None else (NAN, NAN, NAN))

        d = out.decision
        self.has_decision.append(d is not None)
        self.state.append(d.state if d else None)
        self.action.append(d.action if d else None)
        self.reason.append(d.reason if d else None)
        self.region.append(d.region if d else None)
        self.rel_intercept_y.append(_f(d.rel_intercept_y_mm) if d else NAN)
        self.field_intercept.append((_f(d.field_intercept_x_mm), _f(d.field_intercept_y_mm)) if d else (NAN, NAN))
        self.why_not.append(d.why_not if d else "")
        self.stance.append(tick.motion.stance if tick.motion is not None else None)
        ld = res.logged_decision
        self.has_logged.append(ld is not None)
        self.logged_state.append(ld.state if ld else None)
        self.logged_action.append(ld.action if ld else None)
        self.logged_reason.append(ld.reason if ld else None)
        self.differs.append(any(True for _ in decision_diffs([res])))   # --diff's rule
        lb = res.logged_ball
        self.logged_ball.append((lb.x_mm, lb.y_mm) if lb is not None and lb.valid else (NAN, NAN))

        me = res.truth_robots.get(tick.robot) if res.truth_robots else None
        self.truth_self.append((me.x_mm, me.y_mm) if me is not None else (NAN, NAN))
        tb = res.truth_ball
        px = (v.pixel_x, v.pixel_y, v.pixel_radius) if seen and v.pixel_x is not None and v.pixel_y is not None else None
        self.pixel.append(tuple(_f(x) for x in px) if px else (NAN, NAN, NAN))
        th = getattr(res, "their_ball", None)
        self.their.append((th.x_mm, th.y_mm) if th is not None else (NAN, NAN))
        for im in getattr(res, "images", ()):
            if im.encoding == "jpeg":
                self.images.append((int(tick.frame), int(tick.time_ns), im.camera, im.data))
        self.truth_ball.append((tb.x_mm, tb.y_mm, tb.vx_mm_s, tb.vy_mm_s) if tb is not None
                               else (NAN, NAN, NAN, NAN))

    def clear(self) -> None:
        role = self.role
        for f in self.__dataclass_fields__:
            v = getattr(self, f)
            if isinstance(v, list):
                v.clear()
        self.role = role

    def arrays(self) -> "RobotArrays":
        a = np.asarray
        pose = a(self.pose, dtype=np.float64).reshape(-1, 3)
        th = pose[:, 2]
        mov = a(self.mov, dtype=np.float64).reshape(-1, 4)
        sta = a(self.sta, dtype=np.float64).reshape(-1, 2)
        est = a(self.est, dtype=np.float64).reshape(-1, 4)
        vis = a(self.vision, dtype=np.float64).reshape(-1, 2)
        seen = a(self.seen, dtype=bool)
        vis_rel = draw.polar_to_robot(np.where(seen, vis[:, 0], 0.0), np.where(seen, vis[:, 1], 0.0))
        return RobotArrays(
            robot=self.robot, role=self.role,
            frame=a(self.frame, dtype=np.int64), time_ns=a(self.time_ns, dtype=np.int64),
            pose=pose, has_pose=a(self.has_pose, dtype=bool),
            pose_cov=a(self.pose_cov, dtype=np.float64).reshape(-1, 2, 2),
            seen=seen, vision=vis, vision_field=draw.robot_to_field(pose, vis_rel),
            ball_valid=a(self.ball_valid, dtype=bool),
            moving_chosen=a(self.moving_chosen, dtype=bool),
            w=a(self.w, dtype=np.float64),
            mov_field=draw.robot_to_field(pose, mov[:, :2]),
            mov_v_field=draw.rotate_vectors(th, mov[:, 2:4]),
            mov_cov_field=draw.rotate_cov(th, a(self.mov_cov, dtype=np.float64).reshape(-1, 2, 2)),
            sta_field=draw.robot_to_field(pose, sta),
            sta_cov_field=draw.rotate_cov(th, a(self.sta_cov, dtype=np.float64).reshape(-1, 2, 2)),
            est=est, est_field=draw.robot_to_field(pose, est[:, :2]),
            est_var=a(self.est_var, dtype=np.float64),
            team=a(self.team, dtype=np.float64).reshape(-1, 3),
            team_valid=a(self.team_valid, dtype=bool),
            has_decision=a(self.has_decision, dtype=bool),
            state=list(self.state), action=list(self.action), reason=list(self.reason),
            region=list(self.region),
            intercept_field=draw.intercept_points(pose, a(self.rel_intercept_y, dtype=np.float64),
                                                  a(self.field_intercept, dtype=np.float64).reshape(-1, 2)),
            stance=list(self.stance), mode=list(self.mode),
            truth_self=a(self.truth_self, dtype=np.float64).reshape(-1, 2),
            truth_ball=a(self.truth_ball, dtype=np.float64).reshape(-1, 4),
            pixel=a(self.pixel, dtype=np.float64).reshape(-1, 3),
            their=a(self.their, dtype=np.float64).reshape(-1, 2),
            cameras=[v[2] if s else None for v, s in zip(self.vision_cam, self.seen)],
            images=list(self.images),
            unseen_s=a(self.unseen_s, dtype=np.float64), why_not=list(self.why_not),
            has_logged=a(self.has_logged, dtype=bool), logged_state=list(self.logged_state),
            logged_action=list(self.logged_action), logged_reason=list(self.logged_reason),
            differs=a(self.differs, dtype=bool),
            logged_field=draw.robot_to_field(pose, a(self.logged_ball, dtype=np.float64).reshape(-1, 2)),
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
