"""Robot bodies: stance footprints, timed transitions, kinematic pymunk shapes.

A robot is three kinematic pymunk bodies: the base (torso/hips/legs as one box whose size
depends on the stance) and two feet (fixed 110 x 50 mm boxes placed per stance). Footprints
in the robot frame (x forward, y left), from §4.2 and §5.2 of the report:

- stand / walk / tall: a 200 mm wide block (§5.2: "simply sitting or standing ... 20 cm");
- sit (the crouching goalie sit): hips behind, lower legs on both sides of a 90 mm pocket
  where a ball can be held;
- squat (centre squat): 340 mm wide (§5.2), shins as a barrier behind the feet;
- dive_left / dive_right: the body extends progressively to 630 mm on one side (§5.2) while
  falling (1 - cos easing: a fall starts slowly), then lies there;
- getup: a wide box; kick: the stand block.

Transitions are piecewise-linear between keyframes over a duration; during one the robot
accepts no new motion request, except that a block (dive, squat) cuts a posture change
(stand/sit/tall) short, starting from the current intermediate footprint. The centre squat
returns to the sit either ``naive`` (feet slide together) or ``foot_forward`` (§4.2.1: one foot first moves forward and inwards,
sweeping the ball out of the pocket, then both feet close).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import pymunk

from replay.core.geometry import to_field, to_robot, wrap
from sim2d.config import BodyConfig

ROBOT_CATEGORY = 0b10
BALL_CATEGORY = 0b01
STATIC_CATEGORY = 0b100

FOOT_HALF_X = 55.0
FOOT_HALF_Y = 25.0


@dataclass(frozen=True)
class Geom:
    """A footprint: base box (x0, x1, y0, y1) and the two feet centres, robot frame."""

    box: tuple[float, float, float, float]
    lfoot: tuple[float, float]
    rfoot: tuple[float, float]

    def lerp(self, other: "Geom", s: float) -> "Geom":
        def m(a, b):
            return tuple(x + (y - x) * s for x, y in zip(a, b))
        return Geom(m(self.box, other.box), m(self.lfoot, other.lfoot), m(self.rfoot, other.rfoot))


STAND = Geom((-50.0, 30.0, -100.0, 100.0), (20.0, 50.0), (20.0, -50.0))
SIT = Geom((-110.0, -40.0, -100.0, 100.0), (20.0, 72.5), (20.0, -72.5))
SQUAT = Geom((-70.0, -30.0, -170.0, 170.0), (15.0, 145.0), (15.0, -145.0))
GETUP = Geom((-120.0, 120.0, -150.0, 150.0), (0.0, 50.0), (0.0, -50.0))
# pocket of the sit: between the lower legs, in front of the hips (ball holding is measured here)
SIT_POCKET = (-40.0 - 5.0, 75.0 + 20.0, -100.0, 100.0)
SQUAT_POCKET_HALF_Y = 145.0 - FOOT_HALF_Y  # inner edge of the squat feet

STATIC_GEOM = {"stand": STAND, "walk": STAND, "tall": STAND, "kick": STAND, "sit": SIT,
               "squat": SQUAT, "getup": GETUP}


def dive_geom(side: int, p: float, reach: float) -> Geom:
    """Dive footprint at fall progress p in [0, 1]; side +1 = left."""
    f = 1.0 - math.cos(0.5 * math.pi * min(max(p, 0.0), 1.0))
    far = 100.0 + (reach - 100.0) * f
    box = (-60.0, 60.0, -100.0, far) if side > 0 else (-60.0, 60.0, -far, 100.0)
    return Geom(box, (0.0, 50.0), (0.0, -50.0))


def squat_return_keys(variant: str, forward_foot: str = "left") -> list[tuple[float, Geom]]:
    if variant == "naive":
        return [(0.0, SQUAT), (1.0, SIT)]
    # foot-forward (§4.2.1): first shift one foot forward (and in) to move the ball out of the
    # middle of the legs, then return both feet to the centre
    # (2D model: the forward-moving leg's shin is the base box sweeping forward over the
    # pocket, pushing a ball resting against it out of the middle of the legs)
    shin = (70.0, 110.0, -150.0, 150.0)
    if forward_foot == "left":
        mid = Geom(shin, (115.0, 60.0), SQUAT.rfoot)
    else:
        mid = Geom(shin, SQUAT.lfoot, (115.0, -60.0))
    return [(0.0, SQUAT), (0.4, mid), (1.0, SIT)]


def keyed(keys: list[tuple[float, Geom]], s: float) -> Geom:
    s = min(max(s, 0.0), 1.0)
    for (s0, g0), (s1, g1) in zip(keys, keys[1:]):
        if s <= s1:
            return g0.lerp(g1, (s - s0) / (s1 - s0) if s1 > s0 else 1.0)
    return keys[-1][1]


def _box_verts(box):
    x0, x1, y0, y1 = box
    return [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]


class Motion:
    """The motion engine's state: the settled stance or the running transition."""

    def __init__(self, cfg: BodyConfig, stance: str = "stand") -> None:
        self.cfg = cfg
        self.stance = stance          # reported stance (target during a transition)
        self.settled = stance         # where the running transition ends
        self.keys: Optional[list[tuple[float, Geom]]] = None
        self.dive_side = 0
        self.t0 = 0.0
        self.dur = 0.0
        self.after: Optional[str] = None   # stance reported once the transition ends
        self.just_dived = False            # set once when a dive lands (localisation reset)
        self.kick_due: Optional[float] = None

    def busy(self, t: float) -> bool:
        return self.keys is not None and t < self.t0 + self.dur

    def geom(self, t: float) -> Geom:
        if self.dive_side:
            p = (t - self.t0) / self.dur if self.dur > 0 else 1.0
            return dive_geom(self.dive_side, p, self.cfg.dive_reach_mm)
        if self.keys is not None:
            s = (t - self.t0) / self.dur if self.dur > 0 else 1.0
            return keyed(self.keys, s)
        return STATIC_GEOM.get(self.settled, STAND)

    def _go(self, t: float, target: str, dur: float, keys=None, reported: Optional[str] = None) -> None:
        start = self.geom(t)
        self.keys = keys or [(0.0, start), (1.0, STATIC_GEOM.get(target, STAND))]
        self.t0, self.dur = t, max(dur, 1e-6)
        self.dive_side = 0
        self.settled = target
        self.stance = reported or target

    def place(self, stance: str) -> None:
        """Teleport into a settled stance (a referee placing the robot)."""
        self.keys, self.dive_side, self.after, self.kick_due = None, 0, None, None
        self.stance = self.settled = stance

    def update(self, t: float) -> None:
        """Finish a transition whose time is up."""
        if self.keys is not None and t >= self.t0 + self.dur:
            if self.dive_side:
                self.just_dived = True
                self.keys = None  # lying: dive_geom at p = 1 stays (dive_side kept)
                self.dur = 0.0
                return
            self.keys = None
            if self.after:
                self.stance = self.settled = self.after
                self.after = None
            else:
                self.stance = self.settled

    def request(self, action: str, t: float) -> None:
        """Apply a GoalieDecision action (or a scripted agent's) at time t."""
        c = self.cfg
        if action == "none":
            return
        if self.busy(t):
            # a block (dive, squat) may cut a posture change short; nothing else interrupts
            interruptible = self.dive_side == 0 and self.stance in ("stand", "sit", "tall", "walk")
            if not (interruptible and action in ("dive_left", "dive_right", "squat")):
                return
        s = self.settled
        lying = self.dive_side != 0 or s == "fallen"
        if lying:
            if action not in ("dive_left", "dive_right"):
                self.dive_side = 0
                self.keys = [(0.0, GETUP), (1.0, STAND)]
                self.t0, self.dur, self.settled, self.stance = t, c.t_getup, "stand", "getup"
            return
        if action in ("dive_left", "dive_right"):
            self._go(t, action, c.t_dive)
            self.dive_side = 1 if action == "dive_left" else -1
            return
        if action == "squat":
            if s != "squat":
                self._go(t, "squat", c.t_squat)
            return
        if action in ("sit",):
            if s == "squat":
                self._go(t, "sit", c.t_squat_return, squat_return_keys(c.squat_return))
            elif s != "sit":
                self._go(t, "sit", c.t_stand_sit)
            return
        if action in ("stand", "walk"):
            if s == "squat":
                keys = [(0.7 * f, g) for f, g in squat_return_keys(c.squat_return)] + [(1.0, STAND)]
                self._go(t, "stand", c.t_squat_return + c.t_sit_stand, keys)
            elif s == "sit":
                self._go(t, "stand", c.t_sit_stand)
            elif s == "tall":
                self._go(t, "stand", c.t_tall)
            else:
                self.settled = "stand"
                self.stance = "walk" if action == "walk" else "stand"
            return
        if action == "tall":
            if s != "tall":
                self._go(t, "tall", c.t_tall if s != "sit" else c.t_sit_stand)
            return
        if action in ("kick_forward", "kick_side"):
            if s in ("stand", "walk"):
                self._go(t, "stand", c.t_kick, reported="kick")
                self.kick_due = t + 0.4 * c.t_kick
            return

    def lying(self, t: float) -> bool:
        """Down after a landed dive (or a fall), no transition running."""
        return (self.dive_side != 0 or self.settled == "fallen") and not self.busy(t)

    @property
    def can_walk(self) -> bool:
        return self.keys is None and self.dive_side == 0 and self.settled == "stand"


class RobotBody:
    """The three kinematic pymunk bodies of one robot and their per-frame drive."""

    def __init__(self, space: pymunk.Space, uid: int, cfg: BodyConfig, x: float, y: float,
                 theta: float, stance: str = "stand") -> None:
        self.uid = uid
        self.motion = Motion(cfg, stance)
        self.x, self.y, self.theta = float(x), float(y), float(theta)
        flt = pymunk.ShapeFilter(group=uid, categories=ROBOT_CATEGORY)
        self.base = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        self.lfoot = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        self.rfoot = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        g = self.motion.geom(0.0)
        self.base_shape = pymunk.Poly(self.base, _box_verts(g.box))
        foot = _box_verts((-FOOT_HALF_X, FOOT_HALF_X, -FOOT_HALF_Y, FOOT_HALF_Y))
        self.lshape = pymunk.Poly(self.lfoot, foot)
        self.rshape = pymunk.Poly(self.rfoot, foot)
        for sh in (self.base_shape, self.lshape, self.rshape):
            sh.elasticity = cfg.robot_elasticity
            sh.friction = 0.0
            sh.filter = flt
        space.add(self.base, self.lfoot, self.rfoot, self.base_shape, self.lshape, self.rshape)
        self._geom = g
        self._shape_box = g.box
        self.part_speed = 0.0
        self.snap()

    def _part_pose(self, off: tuple[float, float], x: float, y: float, th: float):
        return to_field(off[0], off[1], x, y, th)

    def snap(self) -> None:
        """Put every part exactly where the pose and current geometry say. Velocities are
        ``drive``'s: it sets every part's before each physics step, the only place they act
        (zeroing them here too was ~4 % of a simulation: docs/performance.md, "Tenth pass")."""
        g = self._geom
        for body, off in ((self.base, (0.0, 0.0)), (self.lfoot, g.lfoot), (self.rfoot, g.rfoot)):
            body.position = self._part_pose(off, self.x, self.y, self.theta)
            body.angle = self.theta

    def drive(self, t_end: float, x1: float, y1: float, th1: float, dt: float) -> None:
        """Set velocities so every part reaches its end-of-frame pose over dt; reshape the base."""
        g = self.motion.geom(t_end)
        if self.motion.keys is None:
            self.reshape(t_end)
        dth = wrap(th1 - self.theta)
        speeds = []
        for body, off in ((self.base, (0.0, 0.0)), (self.lfoot, g.lfoot), (self.rfoot, g.rfoot)):
            px, py = self._part_pose(off, x1, y1, th1)
            bx, by = body.position
            vx, vy = (px - bx) / dt, (py - by) / dt
            body.velocity = (vx, vy)
            body.angular_velocity = dth / dt
            speeds.append(math.sqrt(vx ** 2 + vy ** 2))   # pymunk's Vec2d.length of what was set, not read back
        self._geom = g
        self.part_speed = max(speeds)
        self.part_speed += abs(dth / dt) * 650.0  # a dived body's far end sweeps when turning
        self.x, self.y, self.theta = x1, y1, wrap(th1)

    def reshape(self, t: float) -> None:
        """Update the base box to the geometry at time t (sub-step resolution in transitions)."""
        box = self.motion.geom(t).box
        if box != self._shape_box:
            self.base_shape.unsafe_set_vertices(_box_verts(box))
            self._shape_box = box

    def teleport(self, x: float, y: float, theta: float, stance: Optional[str] = None) -> None:
        if stance is not None:
            self.motion.place(stance)
        self.x, self.y, self.theta = float(x), float(y), float(theta)
        g = self.motion.geom(0.0)
        self._geom = g
        self.reshape(0.0)
        self.snap()

    def to_robot(self, wx: float, wy: float) -> tuple[float, float]:
        """A field point in this robot's (true) frame."""
        return to_robot(wx, wy, self.x, self.y, self.theta)
