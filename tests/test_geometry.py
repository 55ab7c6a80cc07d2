"""replay.core.geometry against closed forms: the report's formulas and values worked by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from replay.core import geometry as g

angles = st.floats(-50.0, 50.0, allow_nan=False)
coords = st.floats(-1e5, 1e5, allow_nan=False)


def test_rotate_quarter_turns():
    assert g.rotate(1.0, 0.0, math.pi / 2) == pytest.approx((0.0, 1.0), abs=1e-15)   # CCW positive
    assert g.rotate(0.0, 1.0, math.pi / 2) == pytest.approx((-1.0, 0.0), abs=1e-15)
    assert g.rotate(2.0, 3.0, math.pi) == pytest.approx((-2.0, -3.0), abs=1e-15)


@pytest.mark.parametrize("theta", [0.0, 0.7, -1.2, math.pi / 2, 3.0])
def test_to_robot_is_the_reports_walk_formula(theta):
    """§4.1.2: move_x = dx cos(-t) - dy sin(-t), move_y = dx sin(-t) + dy cos(-t)."""
    px, py, tx, ty = -2900.0, 100.0, -2600.0, -50.0
    dx, dy = tx - px, ty - py
    mx, my = g.to_robot(tx, ty, px, py, theta)
    assert mx == pytest.approx(dx * math.cos(-theta) - dy * math.sin(-theta), abs=1e-9)
    assert my == pytest.approx(dx * math.sin(-theta) + dy * math.cos(-theta), abs=1e-9)


def test_to_field_is_the_reports_absolute_ball():
    """§4.1.4 step 1: x_abs = x_robot + cos(t) x_rr - sin(t) y_rr, y_abs = y_robot + sin(t) x_rr + cos(t) y_rr."""
    t, xr, yr = 0.4, 1000.0, -200.0
    assert g.to_field(xr, yr, -2600.0, 300.0, t) == pytest.approx(
        (-2600.0 + math.cos(t) * xr - math.sin(t) * yr, 300.0 + math.sin(t) * xr + math.cos(t) * yr), abs=1e-9)


def test_a_robot_facing_its_own_goal():
    # at (-1000, 0) facing -x: a ball at the field origin is 1000 mm behind it
    assert g.to_robot(0.0, 0.0, -1000.0, 0.0, math.pi) == pytest.approx((-1000.0, 0.0), abs=1e-9)
    # and its left (robot +y) is the field's -y
    assert g.to_field(0.0, 500.0, -1000.0, 0.0, math.pi) == pytest.approx((-1000.0, -500.0), abs=1e-9)


@given(coords, coords, coords, coords, angles)
def test_round_trip(x, y, px, py, th):
    rx, ry = g.to_robot(x, y, px, py, th)
    fx, fy = g.to_field(rx, ry, px, py, th)
    assert fx == pytest.approx(x, abs=1e-6 * (1 + abs(x) + abs(px))) and fy == pytest.approx(y, abs=1e-6 * (1 + abs(y) + abs(py)))


@given(angles)
def test_wrap_range_and_equivalence(a):
    w = g.wrap(a)
    assert -math.pi <= w <= math.pi
    assert math.cos(w) == pytest.approx(math.cos(a), abs=1e-9) and math.sin(w) == pytest.approx(math.sin(a), abs=1e-9)


def test_wrap_values():
    assert g.wrap(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert g.wrap(-3 * math.pi / 2) == pytest.approx(math.pi / 2)
    assert g.wrap(0.25) == 0.25                     # in range: unchanged, bit for bit
    assert g.wrap(-0.25 - 4 * math.pi) == pytest.approx(-0.25)


def test_polar():
    assert g.polar_to_xy(2.0, math.pi / 2) == pytest.approx((0.0, 2.0), abs=1e-15)
    assert g.xy_to_polar(-3.0, 0.0) == pytest.approx((3.0, math.pi))


def test_stacked_versions_match_the_scalar_ones():
    rng = np.random.default_rng(1)
    pose = rng.uniform(-3000, 3000, (50, 3))
    pose[:, 2] = rng.uniform(-4, 4, 50)
    rel = rng.uniform(-2000, 2000, (50, 2))
    many = g.to_field_many(pose, rel)
    for i in range(50):
        assert tuple(many[i]) == g.to_field(rel[i, 0], rel[i, 1], *pose[i])   # same formula, same order: exact
        assert tuple(g.rotate_many(pose[:, 2], rel)[i]) == g.rotate(rel[i, 0], rel[i, 1], pose[i, 2])
    k = g.to_field_many(pose, np.stack([rel, -rel], 1))          # (N, K, 2)
    assert np.array_equal(k[:, 0], many)
    cov = np.array([[[4.0, 0.0], [0.0, 1.0]]] * 2)
    out = g.rotate_cov_many(np.array([0.0, math.pi / 2]), cov)
    assert out[1] == pytest.approx(np.array([[1.0, 0.0], [0.0, 4.0]]), abs=1e-12)   # axes swap
    assert g.polar_to_xy_many(np.array([2.0]), np.array([math.pi / 2]))[0] == pytest.approx([0.0, 2.0], abs=1e-15)
