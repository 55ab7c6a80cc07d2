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
    w.place_ball(-2500.0, 700.0, -1500.0, 0.0)
    for _ in range(45):
        w.step(1 / 30)
    assert w.ball_v[0] > 0.0 and w.ball_xy[0] > -2900.0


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
