"""§4.1.4 intercept rule: each threshold at its boundary, the 7-frame confirmation, distances."""

from __future__ import annotations

import dataclasses
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from behaviour import behaviour_preset, goalie_step
from behaviour.intercept import Intercept, confirm_block, intercept_field, intercept_robot

import goalie_kit as k

SEED = behaviour_preset("seed")


def ic(x, y, vx, vy, cfg=SEED, min_speed=0.0):
    return intercept_robot(cfg, x, y, vx, vy, min_speed)


# A ball 1000 mm ahead coming straight back (vx = -1000) crosses x = 0 at POI_y = y - x vy / vx.
@pytest.mark.parametrize("poi, expected", [
    (0.0, "squat"),
    (100.0, "squat"),        # |POI_y| <= 100: centre squat
    (100.5, "dive_left"),    # > 100 dive left
    (-100.0, "squat"),
    (-100.5, "dive_right"),  # < -100 dive right
    (799.0, "dive_left"),
    (-799.0, "dive_right"),
    (800.0, None),           # |POI_y| < 800 blocks, 800 does not
    (-800.0, None),
    (1500.0, None),
])
def test_poi_thresholds(poi, expected):
    # ball at (1000, poi) moving straight at the robot line: POI_y = poi
    r = ic(1000.0, poi, -1000.0, 0.0)
    assert r.poi_y_mm == pytest.approx(poi)
    assert r.action == expected
    assert r.reason


@pytest.mark.parametrize("vx, vy", [(0.0, 500.0), (0.0, 0.0), (10.0, -300.0), (1000.0, 0.0)])
def test_not_approaching_is_no_block_and_no_division(vx, vy):
    r = ic(1000.0, 200.0, vx, vy)
    assert r.action is None and r.poi_y_mm is None
    assert "not coming" in r.reason


def test_vy_zero_is_straight_at_robot():
    r = ic(1200.0, 350.0, -800.0, 0.0)
    assert r.poi_y_mm == pytest.approx(350.0)
    assert r.action == "dive_left"


@settings(max_examples=200, deadline=None)
@given(st.floats(100, 3000), st.floats(-2000, 2000), st.floats(-3000, -1), st.floats(-3000, 3000).filter(lambda v: abs(v) > 1e-3),
       st.floats(0.05, 5.0))
def test_poi_equals_report_formula_and_is_independent_of_t(x, y, vx, vy, t):
    cfg = dataclasses.replace(SEED, intercept_t_s=t)
    r = intercept_robot(cfg, x, y, vx, vy, 0.0)
    x_new, y_new = x + vx * t, y + vy * t
    m = (x_new - x) / (y_new - y)
    b = x - m * y
    assert r.poi_y_mm == pytest.approx(-b / m, rel=1e-6, abs=1e-6)


def test_min_approach_speed():
    cfg = dataclasses.replace(SEED, min_approach_speed_mm_s=200.0)
    assert intercept_robot(cfg, 1000, 300, -199, 0, 200.0).action is None
    assert intercept_robot(cfg, 1000, 300, -201, 0, 200.0).action == "dive_left"


def _report_field_poi(rx, ry, th, xrr, yrr, vx, vy, t):
    x_abs = rx + math.cos(th) * xrr - math.sin(th) * yrr
    y_abs = ry + math.sin(th) * xrr + math.cos(th) * yrr
    x_new = x_abs + math.cos(th) * vx * t - math.sin(th) * vy * t
    y_new = y_abs + math.sin(th) * vx * t + math.cos(th) * vy * t
    A, B = y_new - y_abs, x_abs - x_new
    C = A * x_abs + B * y_abs
    return (C + 3000 * A) / B


@pytest.mark.parametrize("rx, ry, th, x, y, vx, vy", [
    (-2600, 0, 0.0, 1500, 200, -1000, -100),
    (-2670, 520, 0.3, 1200, -300, -900, 150),
    (-2670, -520, -0.4, 900, 100, -700, 300),
])
def test_field_rule_matches_report(rx, ry, th, x, y, vx, vy):
    r = intercept_field(SEED, rx, ry, th, x, y, vx, vy, 0.0)
    assert r.poi_y_mm == pytest.approx(_report_field_poi(rx, ry, th, x, y, vx, vy, SEED.intercept_t_s))


@pytest.mark.parametrize("poi, blocks", [(999.0, True), (1000.0, False), (-999.0, True), (-1000.0, False)])
def test_field_rule_posts_at_1000(poi, blocks):
    # robot on the goal line facing the field; ball straight down the field at y = poi
    r = intercept_field(SEED, -3000.0, 0.0, 0.0, 1000.0, poi, -1000.0, 0.0, 0.0)
    assert (r.action is not None) is blocks


def _ic(action, dist):
    return Intercept(action, 300.0, dist, "POI_y 300 mm > 100 mm")


def test_seven_frames_then_fire():
    prev_a, prev_c = None, 0
    for i in range(1, 8):
        c = confirm_block(_ic("dive_left", 1200.0), prev_a, prev_c, 7, 1400.0, 1000.0)
        assert c.count == i
        assert (c.fire == "dive_left") is (i == 7), i
        prev_a, prev_c = c.action, c.count
    assert "7/7 frames: dive_left" in c.text


def test_change_of_candidate_resets_count():
    c = confirm_block(_ic("dive_left", 1200.0), "dive_left", 6, 7, 1400.0, 1000.0)
    assert c.fire == "dive_left"
    c = confirm_block(_ic("squat", 900.0), "dive_left", 6, 7, 1400.0, 1000.0)
    assert c.count == 1 and c.fire is None
    c = confirm_block(Intercept(None, None, 900.0, "no"), "dive_left", 6, 7, 1400.0, 1000.0)
    assert c.count == 0 and c.fire is None


@pytest.mark.parametrize("action, dist, fires", [
    ("dive_left", 1399.0, True), ("dive_left", 1400.0, False),
    ("dive_right", 1399.0, True), ("dive_right", 1400.0, False),
    ("squat", 999.0, True), ("squat", 1000.0, False), ("squat", 1200.0, False),
])
def test_distance_gates(action, dist, fires):
    c = confirm_block(_ic(action, dist), action, 7, 7, 1400.0, 1000.0)
    assert (c.fire is not None) is fires
    if not fires:
        assert "wait" in c.text


def _run(seq, cfg=SEED):
    """Run goalie_step over (x, y, vx, vy) robot-relative balls; returns decisions."""
    p = k.pose()
    m, out = None, []
    for f, (x, y, vx, vy) in enumerate(seq):
        m, d = goalie_step(m, k.tick(f, at=p, stance="sit"), k.ball(x, y, vx, vy, frame=f, at=p), k.team(), cfg)
        out.append(d)
    return out


def test_goalie_fires_on_seventh_frame_not_sixth():
    seq = [(1300.0 - 30 * i, -400.0, -900.0, 0.0) for i in range(8)]
    ds = _run(seq)
    assert [d.action for d in ds[:6]] == ["sit"] * 6
    assert ds[6].action == "dive_right" and ds[6].state == "defend"
    assert ds[6].confirm_frames == 7
    assert ds[6].reason.startswith("POI_y -400 mm < -100 mm, ball ")
    assert ds[6].reason.endswith("7/7 frames: dive_right")


def test_goalie_ignores_stationary_and_far_balls():
    ds = _run([(1300.0, 300.0, 0.0, 0.0)] * 10)
    assert all(d.action not in ("dive_left", "dive_right", "squat") for d in ds)
    ds = _run([(2100.0, 300.0, -900.0, 0.0)] * 10)   # beyond the 2 m defend distance
    assert all(d.confirm_frames == 0 for d in ds)


def test_the_decision_says_which_frame_its_crossing_point_is_in():
    """robot rule: rel_intercept_y_mm only; field rule: the point on our goal line, in field
    coordinates, and no robot-frame y (renderers drew the field y as a robot y)."""
    p = k.pose(-2600.0, 0.0, 0.5)                    # at the centre target, turned: frames differ
    ball = k.ball(1000.0, -100.0, -1500.0, 0.0, at=p, mode="moving")
    _, d = goalie_step(None, k.tick(0, at=p), ball, k.team(), SEED)
    assert d.rel_intercept_y_mm is not None and d.field_intercept_x_mm is None
    assert d.rel_intercept_y_mm == pytest.approx(intercept_robot(SEED, 1000.0, -100.0, -1500.0, 0.0, 0.0).poi_y_mm)
    field = dataclasses.replace(SEED, intercept_frame="field")
    _, d = goalie_step(None, k.tick(0, at=p), ball, k.team(), field)
    assert d.rel_intercept_y_mm is None
    assert d.field_intercept_x_mm == field.goal_line_x_mm == -3000.0
    assert d.field_intercept_y_mm == pytest.approx(
        intercept_field(field, -2600.0, 0.0, 0.5, 1000.0, -100.0, -1500.0, 0.0, 0.0).poi_y_mm)
