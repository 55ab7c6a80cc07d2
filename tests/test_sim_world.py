"""sim2d physics and sensor models (no pipeline needed)."""

import math

import numpy as np
import pytest

from sim2d.config import SimConfig
from sim2d.sensors import Vision
from sim2d.world import World


def test_kicked_ball_stops_where_deceleration_says():
    w = World(SimConfig())
    w.place_ball(-2000.0, 1000.0, 2000.0, 0.0)
    for _ in range(200):
        w.step(1 / 30)
    travelled = w.ball_xy[0] + 2000.0
    assert w.ball_v == (0.0, 0.0)
    assert travelled == pytest.approx(2000.0 ** 2 / (2 * 400.0), rel=0.01)


def test_ball_at_post_rebounds():
    w = World(SimConfig())
    post_y = w.field.goal_post_y_mm + w.field.post_radius_mm  # the post's centre
    w.place_ball(-2500.0, post_y, -1500.0, 0.0)
    for _ in range(45):
        w.step(1 / 30)
    assert w.ball_v[0] > 0.0 and w.ball_xy[0] > -2900.0


def test_goal_mouth_is_the_reports_140_cm():
    """§5.2: the goal is 140 cm wide: a ball rolled just inside a post's inner edge scores."""
    w = World(SimConfig())
    inner = w.field.goal_post_y_mm - w.field.ball_radius_mm - 5.0
    w.place_ball(-2500.0, inner, -1500.0, 0.0)
    for _ in range(30):
        w.step(1 / 30)
    assert w.ball_in_goal(-1.0)


@pytest.mark.parametrize("y0", [0.0, 400.0, 600.0])
def test_rebounds_off_static_geometry_never_gain_speed(y0):
    """Off posts, nets and walls the ball leaves at most as fast as elasticity allows."""
    for x0 in np.arange(-2400.0, -1000.0, 100.0):
        w = World(SimConfig())
        w.place_ball(float(x0), y0, -2000.0, 0.0)
        prev = w.ball_v
        for _ in range(90):
            w.step(1 / 30)
            v = w.ball_v
            if v[0] > 0.0:  # reversed in this frame
                assert np.hypot(*v) <= np.hypot(*prev) * 0.8, (x0, y0, prev, v)
                break
            prev = v


def test_fast_ball_does_not_tunnel_through_a_leg():
    w = World(SimConfig())
    w.add_robot(1, -2900.0, 0.0, 0.0, "stand")
    w.place_ball(-2000.0, 0.0, -5000.0, 0.0)
    for _ in range(30):
        w.step(1 / 30)
    assert w.ball_xy[0] > -2800.0 and w.ball_v[0] > 0.0


def test_vision_noise_matches_config():
    cfg = SimConfig().vision
    v = Vision(cfg)
    rng = np.random.default_rng(1)
    d_true, ds, hs = 1500.0, [], []
    for _ in range(4000):
        det = v.detect(rng, rel_x=d_true, rel_y=0.0, stance="stand", yaw=0.0, pitch=0.0, yaw_rate=0.0,
                       cameras=("bottom", "top"), occluded=False)
        if det.seen and not det.false_positive:
            ds.append(det.distance_mm)
            hs.append(det.heading_rad)
    assert len(ds) > 3000
    assert np.std(ds) == pytest.approx(0.05 * d_true + 10.0, rel=0.08)
    assert np.mean(ds) == pytest.approx(d_true, abs=10.0)
    assert np.std(hs) == pytest.approx(0.02, rel=0.08)


def test_vision_respects_fov_and_occlusion():
    cfg = SimConfig().vision
    v = Vision(cfg)
    rng = np.random.default_rng(2)
    behind = [v.detect(rng, rel_x=-1000.0, rel_y=0.0, stance="stand", yaw=0.0, pitch=0.0, yaw_rate=0.0,
                       cameras=("bottom", "top"), occluded=False) for _ in range(500)]
    assert sum(d.seen and not d.false_positive for d in behind) == 0
    hidden = [v.detect(rng, rel_x=1000.0, rel_y=0.0, stance="stand", yaw=0.0, pitch=0.0, yaw_rate=0.0,
                       cameras=("bottom", "top"), occluded=True) for _ in range(500)]
    assert sum(d.seen and not d.false_positive for d in hidden) == 0
    w = World(SimConfig())
    w.add_robot(2, 0.0, 0.0, 0.0)
    assert w.occluded((-1000.0, 0.0), (1000.0, 0.0), own_uid=1)
    assert not w.occluded((-1000.0, 500.0), (1000.0, 500.0), own_uid=1)


def test_dive_extends_progressively_to_reach():
    from sim2d.bodies import Motion
    m = Motion(SimConfig().body, "sit")
    m.request("dive_left", 0.0)
    widths = [m.geom(t).box[3] for t in (0.1, 0.25, 0.45)]
    assert widths[0] < widths[1] < widths[2] == pytest.approx(630.0)
    m.update(0.5)
    assert m.just_dived and m.stance == "dive_left"


def _lying_goalie():
    from types import SimpleNamespace

    from sim2d.agents import Walk
    from sim2d.bodies import Motion
    m = Motion(SimConfig().body, "sit")
    m.request("dive_left", 0.0)
    m.update(0.5)                                   # landed: lying on its side
    return SimpleNamespace(head_cmd=None, body=SimpleNamespace(motion=m), walk=Walk())


def _decide(action):
    from types import SimpleNamespace

    from replay.core import records as r
    d = r.GoalieDecision(frame=0, state="defend", action=action, reason="test",
                         head=r.HeadCommand(mode="scan", camera="top"))
    return SimpleNamespace(decision=d)


def test_lying_goalie_gets_up_unless_the_decision_holds_the_dive():
    # behaviour answers a lying stance with "none" (not ready, keep); the motion's fall
    # manager must then run the get-up, else the goalie lay there for the rest of the
    # patrol run (seed 2: every trial after the first dive).
    from sim2d.agents import GoalieControl
    rob = _lying_goalie()
    assert rob.body.motion.lying(0.6)
    GoalieControl().act(rob, None, _decide("none"), 0.6)
    m = rob.body.motion
    assert m.stance == "getup" and not m.lying(0.7)
    m.update(0.6 + SimConfig().body.t_getup)
    assert m.stance == "stand" and m.can_walk
    held = _lying_goalie()                          # §4.3: the penalty goalie repeats its dive
    for t in (0.6, 1.0, 5.0):
        GoalieControl().act(held, None, _decide("dive_left"), t)
        held.body.motion.update(t)
    assert held.body.motion.stance == "dive_left" and held.body.motion.lying(5.0)


def test_false_positives_only_on_the_carpet():
    # sim2d patrol seed 2: a goalie facing its own goal "saw" a ball 1.8 m behind the goal
    # line and walked into the net to attack it. The 2011 vision searched below the field
    # edge only: a false positive off the carpet is no detection (same random draws).
    from dataclasses import replace
    cfg = replace(SimConfig().vision, false_positive_rate=1.0)
    v = Vision(cfg)
    kw = dict(rel_x=-1000.0, rel_y=0.0, stance="stand", yaw=0.0, pitch=0.0, yaw_rate=0.0,
              cameras=("bottom", "top"), occluded=False)
    a, b = np.random.default_rng(3), np.random.default_rng(3)
    anywhere = [v.detect(a, **kw) for _ in range(50)]
    assert all(d.seen and d.false_positive for d in anywhere)
    off = [v.detect(b, on_carpet=lambda x, y: False, **kw) for _ in range(50)]
    assert not any(d.seen for d in off)
    assert a.random() == b.random()                     # the stream is not disturbed
    from sim2d.engine import Simulation
    from sim2d.scenarios.common import add_goalie

    class _Rec:
        pass
    sim = Simulation(SimConfig(), lambda *x: None, None, _Rec(), 0)
    g = add_goalie(sim, x=-2920.0, theta=math.pi)       # facing its own goal from the goal mouth
    assert g._on_carpet(300.0, 0.0) and not g._on_carpet(1500.0, 0.0)
