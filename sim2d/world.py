"""The pymunk field: walls, posts, goal nets, the ball and the robots' kinematic bodies.

Top-down 2D, units mm / kg / s. The ball is a dynamic circle with infinite moment (it slides
rather than spins; rolling friction is a linear deceleration applied every sub-step). Robots
are kinematic (scripted or closed-loop motion, never pushed); they do not collide with each
other. Each frame is split into sub-steps so that neither the ball nor any robot part moves
more than ``BallConfig.max_step_mm`` per sub-step: a 5 m/s ball moves 12 mm per sub-step
(ball radius 32.5 mm, thinnest leg 50 mm), so it cannot tunnel.
"""

from __future__ import annotations

import math
from typing import Iterable, Optional

import pymunk

from replay.core.field import FIELDS, FieldGeometry
from sim2d.bodies import BALL_CATEGORY, ROBOT_CATEGORY, STATIC_CATEGORY, RobotBody
from sim2d.config import SimConfig


class World:
    def __init__(self, cfg: SimConfig) -> None:
        self.cfg = cfg
        self.field: FieldGeometry = FIELDS[cfg.field]
        self.space = pymunk.Space()
        self.space.gravity = (0.0, 0.0)
        self.space.iterations = 10
        self.t = 0.0
        self.robots: dict[int, RobotBody] = {}
        self._build_static()
        f = self.field
        self.ball = pymunk.Body(f.ball_mass_kg, float("inf"))
        self.ball_shape = pymunk.Circle(self.ball, f.ball_radius_mm)
        self.ball_shape.elasticity = cfg.ball.elasticity
        self.ball_shape.friction = 0.0
        self.ball_shape.filter = pymunk.ShapeFilter(categories=BALL_CATEGORY)
        self.space.add(self.ball, self.ball_shape)
        self.substeps_last = 0

    # ------------------------------------------------------------------ building
    def _build_static(self) -> None:
        f, b = self.field, self.cfg.body
        hl, hw = f.length_mm / 2, f.width_mm / 2
        m = max(f.border_mm, f.goal_depth_mm + 100.0)  # the walls enclose the goals
        sb = self.space.static_body
        shapes: list[pymunk.Shape] = []
        corners = [(-hl - m, -hw - m), (hl + m, -hw - m), (hl + m, hw + m), (-hl - m, hw + m)]
        for a, c in zip(corners, corners[1:] + corners[:1]):
            seg = pymunk.Segment(sb, a, c, 5.0)
            seg.elasticity = b.wall_elasticity
            shapes.append(seg)
        # goal_post_y_mm is the posts' inner edge: the mouth is 2 * 700 = 1400 mm wide, the
        # report's 140 cm goal (§5.2), so the post centres stand one radius further out
        gy, gd, pr = f.goal_post_y_mm + f.post_radius_mm, f.goal_depth_mm, f.post_radius_mm
        for sx in (-1.0, 1.0):
            x = sx * hl
            for sy in (-1.0, 1.0):
                post = pymunk.Circle(sb, pr, (x, sy * gy))
                post.elasticity = b.post_elasticity
                shapes.append(post)
                net = pymunk.Segment(sb, (x + sx * pr, sy * (gy + pr * 0.5)), (x + sx * gd, sy * (gy + pr * 0.5)), 5.0)
                net.elasticity = 0.2
                shapes.append(net)
            back = pymunk.Segment(sb, (x + sx * gd, -gy), (x + sx * gd, gy), 5.0)
            back.elasticity = 0.2
            shapes.append(back)
        for sh in shapes:
            sh.friction = 0.0
            sh.filter = pymunk.ShapeFilter(categories=STATIC_CATEGORY)
        self.space.add(*shapes)

    def add_robot(self, uid: int, x: float, y: float, theta: float, stance: str = "stand") -> RobotBody:
        body = RobotBody(self.space, uid, self.cfg.body, x, y, theta, stance)
        self.robots[uid] = body
        return body

    # ------------------------------------------------------------------ ball
    def place_ball(self, x: float, y: float, vx: float = 0.0, vy: float = 0.0) -> None:
        self.ball.position = (float(x), float(y))
        self.ball.velocity = (float(vx), float(vy))
        self.space.reindex_shapes_for_body(self.ball)

    def kick_ball(self, vx: float, vy: float) -> None:
        self.ball.velocity = (float(vx), float(vy))

    @property
    def ball_xy(self) -> tuple[float, float]:
        p = self.ball.position
        return float(p.x), float(p.y)

    @property
    def ball_v(self) -> tuple[float, float]:
        v = self.ball.velocity
        return float(v.x), float(v.y)

    # ------------------------------------------------------------------ stepping
    def step(self, dt: float) -> None:
        """Advance the physics by one frame; robots must have been driven for it already."""
        bc = self.cfg.ball
        speed = self.ball.velocity.length
        parts = max((rb.part_speed for rb in self.robots.values()), default=0.0)
        n = max(bc.min_substeps, math.ceil(max(speed, parts) * dt / bc.max_step_mm))
        h = dt / n
        dv = bc.deceleration_mm_s2 * h
        ball = self.ball
        t0 = self.t
        moving = [rb for rb in self.robots.values() if rb.motion.keys is not None]
        for i in range(n):
            for rb in moving:
                rb.reshape(t0 + (i + 1) * h)
            self.space.step(h)
            v = ball.velocity
            s = v.length
            if s > 0.0:
                ball.velocity = v * (max(0.0, s - dv) / s)
        self.substeps_last = n
        self.t += dt
        for rb in self.robots.values():
            rb.snap()

    # ------------------------------------------------------------------ queries
    def occluded(self, a: tuple[float, float], b: tuple[float, float], own_uid: int) -> bool:
        """Does a robot (other than own_uid) stand on the segment a -> b?"""
        flt = pymunk.ShapeFilter(group=own_uid, mask=ROBOT_CATEGORY)
        return self.space.segment_query_first(a, b, 0.0, flt) is not None

    def ball_in_goal(self, side: float = -1.0) -> bool:
        """The whole ball has crossed the goal line between the posts (side -1: our goal)."""
        f = self.field
        x, y = self.ball_xy
        return side * x > f.length_mm / 2 + f.ball_radius_mm and abs(y) < f.goal_post_y_mm

    def robots_near(self, xy: tuple[float, float], radius: float) -> Iterable[int]:
        for uid, rb in self.robots.items():
            if math.hypot(rb.x - xy[0], rb.y - xy[1]) < radius:
                yield uid

    def robot(self, uid: int) -> Optional[RobotBody]:
        return self.robots.get(uid)
