"""filters.ukf: agreement with filterpy, vectorisation, and numerical guards."""

from __future__ import annotations

import os
import sys
import warnings
from decimal import Decimal

import filterpy.kalman as fp_ukf  # a test dependency: its absence is a failure, not a skip
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from filters import ukf
from filters.ukf import NonFiniteMeasurement, UnscentedKalmanFilter

# ---------------------------------------------------------------- three problems (batched fx/hx)

def fx_cv(s, dt):
    """Constant velocity, state (x, vx, y, vy)."""
    out = s.copy()
    out[:, 0] += s[:, 1] * dt
    out[:, 2] += s[:, 3] * dt
    return out


def hx_pos(s):
    return s[:, [0, 2]]


def hx_range(s, station=(0.0, -500.0)):
    return np.hypot(s[:, 0] - station[0], s[:, 2] - station[1])[:, None]


def hx_polar(s):
    return np.stack((np.hypot(s[:, 0], s[:, 2]), np.arctan2(s[:, 2], s[:, 0])), axis=1)


def _single(f):
    """filterpy calls fx/hx one sigma point at a time."""
    return lambda x, *a, **k: f(np.asarray(x)[None, :], *a, **k)[0]


PROBLEMS = {
    "linear_cv": (hx_pos, 2, lambda x: x[[0, 2]] + 0.0, np.diag([25.0, 25.0])),
    "range_only": (hx_range, 1, lambda x: np.array([np.hypot(x[0], x[2] + 500.0)]), np.array([[100.0]])),
    "polar": (hx_polar, 2, lambda x: np.array([np.hypot(x[0], x[2]), np.arctan2(x[2], x[0])]),
              np.diag([400.0, 1e-4])),
}


def _pair(hx, dim_z, R, alpha, beta, kappa):
    ours = UnscentedKalmanFilter(4, dim_z, fx_cv, hx, alpha=alpha, beta=beta, kappa=kappa, batched=True)
    pts = fp_ukf.MerweScaledSigmaPoints(4, alpha=alpha, beta=beta, kappa=kappa)
    theirs = fp_ukf.UnscentedKalmanFilter(dim_x=4, dim_z=dim_z, dt=1 / 30, hx=_single(hx), fx=_single(fx_cv),
                                          points=pts)
    x0 = np.array([1000.0, 300.0, 400.0, -200.0])
    P0 = np.diag([400.0, 1e4, 400.0, 1e4])
    P0[0, 1] = P0[1, 0] = 50.0
    Q = np.diag([1.0, 50.0, 1.0, 50.0])
    for f in (ours, theirs):
        f.x, f.P, f.Q, f.R = x0.copy(), P0.copy(), Q.copy(), R.copy()
    return ours, theirs


def _rel(a, b):
    return float(np.linalg.norm(np.asarray(a) - np.asarray(b)) / max(np.linalg.norm(b), 1e-300))


@pytest.mark.parametrize("name", sorted(PROBLEMS))
@pytest.mark.parametrize("params", [(1.0, 2.0, 0.0), (0.5, 2.0, 0.0), (0.3, 2.0, 1.0)])
def test_agrees_with_filterpy(name, params):
    hx, dim_z, h_true, R = PROBLEMS[name]
    ours, theirs = _pair(hx, dim_z, R, *params)
    rng = np.random.default_rng(7)
    truth = np.array([1000.0, 300.0, 400.0, -200.0])
    for k in range(60):
        dt = [1 / 30, 1 / 15, 0.0, 0.2][k % 4]
        truth = fx_cv(truth[None, :], dt)[0]
        z = h_true(truth) + rng.normal(0.0, np.sqrt(np.diag(R)))
        ours.predict(dt)
        theirs.predict(dt=dt)
        assert _rel(ours.x, theirs.x) < 1e-9 and _rel(ours.P, theirs.P) < 1e-9
        ours.update(z)
        theirs.update(z)
        assert _rel(ours.x, theirs.x) < 1e-9, (name, k)
        assert _rel(ours.P, theirs.P) < 1e-9, (name, k)
        assert _rel(ours.K, theirs.K) < 1e-9
    assert ours.repairs == 0 and ours.rejected == 0


def test_weights_and_sigma_points_match_filterpy():
    for n, a, b, k in [(4, 1.0, 2.0, 0.0), (2, 0.5, 2.0, 0.0), (4, 1e-3, 2.0, -1.0)]:
        wm, wc, c = ukf.merwe_weights(n, a, b, k)
        pts = fp_ukf.MerweScaledSigmaPoints(n, alpha=a, beta=b, kappa=k)
        np.testing.assert_allclose(wm, pts.Wm, rtol=1e-12)
        np.testing.assert_allclose(wc, pts.Wc, rtol=1e-12)
        assert abs(wm.sum() - 1.0) < 1e-6
        x = np.arange(n, dtype=float)
        P = np.eye(n) * 4.0 + 0.5
        sig, rep = ukf.sigma_points(x, P, c)
        np.testing.assert_allclose(sig, pts.sigma_points(x, P), rtol=1e-12, atol=1e-12)
        assert not rep and not wm.flags.writeable


def test_fx_called_once_with_all_sigma_points():
    calls = []

    def fx(s, dt):
        calls.append(s.shape)
        return s

    f = UnscentedKalmanFilter(3, 1, fx, lambda s: s[:, :1], batched=True)
    f.predict(0.1)
    assert calls == [(7, 3)]


def test_filterpy_style_per_point_models_drop_in():
    """The class takes filterpy's own one-point fx/hx unchanged and tracks filterpy's filter."""
    calls = []

    def fx_point(x, dt):
        calls.append(np.shape(x))
        return _single(fx_cv)(x, dt)

    ours = UnscentedKalmanFilter(4, 2, fx_point, _single(hx_polar), alpha=0.5, beta=2.0, kappa=0.0)
    pts = fp_ukf.MerweScaledSigmaPoints(4, alpha=0.5, beta=2.0, kappa=0.0)
    theirs = fp_ukf.UnscentedKalmanFilter(dim_x=4, dim_z=2, dt=1 / 30, hx=_single(hx_polar), fx=_single(fx_cv),
                                          points=pts)
    for f in (ours, theirs):
        f.x, f.P = np.array([1000.0, 300.0, 400.0, -200.0]), np.diag([400.0, 1e4, 400.0, 1e4])
        f.Q, f.R = np.diag([1.0, 50.0, 1.0, 50.0]), np.diag([400.0, 1e-4])
    for k in range(15):
        ours.predict(1 / 30)
        theirs.predict(1 / 30)
        z = np.array([1080.0 + 10 * k, 0.36 - 0.01 * k])
        ours.update(z)
        theirs.update(z)
        assert _rel(ours.x, theirs.x) < 1e-9 and _rel(ours.P, theirs.P) < 1e-9
    assert set(calls) == {(4,)}


def test_symmetric_after_every_step():
    ours, _ = _pair(hx_polar, 2, np.diag([400.0, 1e-4]), 1.0, 2.0, 0.0)
    for k in range(20):
        ours.predict(0.05)
        assert np.array_equal(ours.P, ours.P.T)
        ours.update(np.array([1200.0 + k, 0.35]))
        assert np.array_equal(ours.P, ours.P.T)


def test_non_finite_measurement_is_rejected_and_counted():
    ours, _ = _pair(hx_pos, 2, np.diag([25.0, 25.0]), 1.0, 2.0, 0.0)
    ours.predict(0.1)
    x, P = ours.x.copy(), ours.P.copy()
    for bad in ([np.nan, 1.0], [np.inf, 0.0]):
        with pytest.warns(NonFiniteMeasurement):
            assert ours.update(np.array(bad)) is False
    with pytest.warns(NonFiniteMeasurement):
        assert ours.update(np.array([1.0, 2.0]), R=np.diag([np.nan, 1.0])) is False
    assert ours.rejected == 3
    assert np.array_equal(ours.x, x) and np.array_equal(ours.P, P)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert ours.update(np.array([1010.0, 395.0])) is True
    assert ours.rejected == 3


def test_failed_cholesky_is_repaired_and_counted():
    f = UnscentedKalmanFilter(2, 1, lambda s, dt: s, lambda s: s[:, :1], batched=True)
    f.P = np.array([[1.0, 2.0], [2.0, 1.0]])        # indefinite: eigenvalues 3 and -1
    f.Q = np.zeros((2, 2))
    f.predict(0.1)
    assert f.repairs == 1
    assert np.all(np.linalg.eigvalsh(f.P) > 0)
    assert np.array_equal(f.P, f.P.T)


def test_repair_psd_clips_only_bad_eigenvalues():
    good = np.array([[4.0, 1.0], [1.0, 3.0]])
    np.testing.assert_allclose(ukf.repair_psd(good), good, rtol=1e-12)
    bad = np.array([[1.0, 0.0], [0.0, -5.0]])
    fixed = ukf.repair_psd(bad)
    assert fixed[0, 0] == pytest.approx(1.0) and 0 < fixed[1, 1] < 1e-6


def test_update_loses_no_definiteness_when_R_is_tiny():
    """P - K S K^T with R << P cancels; the repair keeps P positive definite."""
    f = UnscentedKalmanFilter(2, 2, lambda s, dt: s, lambda s: s, batched=True)
    f.x, f.P, f.Q = np.zeros(2), np.diag([1e16, 1e16]), np.zeros((2, 2))
    f.update(np.array([1.0, 2.0]), R=np.diag([1e-12, 1e-12]))
    np.linalg.cholesky(f.P)
    assert f.x == pytest.approx([1.0, 2.0])


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.sampled_from([0.0, 1 / 30, 1.0, 1e3]),
                          st.floats(-1e6, 1e6), st.floats(-1e6, 1e6),
                          st.sampled_from([1e-9, 1.0, 1e6])), min_size=1, max_size=25))
def test_property_P_symmetric_positive_definite(seq):
    f = UnscentedKalmanFilter(4, 2, fx_cv, hx_pos, batched=True)
    f.Q = np.diag([1.0, 10.0, 1.0, 10.0])
    for dt, zx, zy, r in seq:
        f.predict(dt)
        f.update(np.array([zx, zy]), R=np.eye(2) * r)
        assert np.array_equal(f.P, f.P.T)
        np.linalg.cholesky(f.P)
        assert np.isfinite(f.x).all()


# ---------------------------------------------------------------- survivors of the run at fa56c97 (docs/testing.md)

def hx_far_range(s, station=(3.0e3, -2.0e7)):
    """The range from a station 20,000 km off (a satellite's pseudo-range, in metres): the
    measurement is huge against its spread over the sigma points."""
    return np.hypot(s[:, 0] - station[0], s[:, 2] - station[1])[:, None]


def test_a_range_from_a_distant_station_keeps_filterpys_precision():
    """P_xz = sum_k Wc_k (X_k - x)(Z_k - z_pred)^T: the deviations from the predicted
    measurement, not the measurement itself (whose weighted sum of deviations X_k - x is 0
    only up to rounding, which a 2e7 m range would multiply). Agreement with filterpy to
    1e-11 (the arithmetic is the same: ~1e-15). Kills ukf.update 26."""
    ours, theirs = _pair(hx_far_range, 1, np.array([[100.0]]), 1.0, 2.0, 0.0)
    rng = np.random.default_rng(3)
    truth = np.array([1000.0, 300.0, 400.0, -200.0])
    for _ in range(30):
        truth = fx_cv(truth[None, :], 1 / 30)[0]
        z = hx_far_range(truth[None, :])[0] + rng.normal(0.0, 10.0, 1)
        ours.predict(1 / 30)
        theirs.predict(dt=1 / 30)
        ours.update(z)
        theirs.update(z)
        assert _rel(ours.x, theirs.x) < 1e-11 and _rel(ours.P, theirs.P) < 1e-11 and _rel(ours.K, theirs.K) < 1e-11


def test_the_non_finite_warning_names_the_line_that_called_update():
    """warnings.warn(stacklevel=2): the NonFiniteMeasurement points at the caller's own line
    (here, this test), not at filters/ukf.py nor further up. Kills UnscentedKalmanFilter.update 34
    in a plain run; under `make mutate` the caller of every mutated method is mutmut's
    trampoline, so the line cannot be checked there (docs/testing.md)."""
    if "MUTANT_UNDER_TEST" in os.environ:       # set ("" for its clean run) whenever mutmut runs the tests
        pytest.skip("under mutmut the warning's calling frame is mutmut's trampoline")
    f = UnscentedKalmanFilter(2, 1, lambda s, dt: s, lambda s: s[:, :1], batched=True)
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        line = sys._getframe().f_lineno + 1
        f.update(np.array([np.nan]))
    assert [(x.category, x.filename, x.lineno) for x in w] == [(NonFiniteMeasurement, __file__, line)]


def test_the_filter_records_whether_its_models_are_batched():
    f = UnscentedKalmanFilter(2, 1, lambda x, dt: x, lambda x: x[:1])
    g = UnscentedKalmanFilter(2, 1, lambda s, dt: s, lambda s: s[:, :1], batched=True)
    assert f.batched is False and g.batched is True                # kills UnscentedKalmanFilter.__init__ 8, 9


def _cv_point(x, dt):
    return [x[0] + x[1] * dt, x[1]]


def _x_point(x):
    return [x[0]]


def _kalman(x, P, z, R):
    """The Kalman update of h(x) = x[0], written out: S = P00 + R, K = P[:, 0] / S."""
    s = P[0, 0] + R
    k = P[:, 0] / s
    return x + k * (z - x[0]), P - np.outer(k, k) * s, k, s


def test_numbers_given_as_decimals_are_used_as_float64():
    """x, P, Q, R and z may be any real numbers numpy converts to float, here Decimals (as read
    by json.loads(parse_float=Decimal)): the filter converts them and computes in float64, as
    the closed-form Kalman filter of a linear model (its unscented transform is exact).
    Kills UnscentedKalmanFilter.update 7, 9, 18, 20, 55, 57 and .predict 20, 22, 28, 30."""
    D = Decimal
    f = UnscentedKalmanFilter(2, 1, _cv_point, _x_point)
    f.x, f.P, f.R = [D("1"), D("-2")], [[D("4"), D("1")], [D("1"), D("3")]], [[D("2")]]
    assert f.update([D("3")]) is True                             # update before any predict: x is Decimals
    x, P, k, s = _kalman(np.array([1.0, -2.0]), np.array([[4.0, 1.0], [1.0, 3.0]]), 3.0, 2.0)
    np.testing.assert_allclose(f.x, x, rtol=1e-12)
    np.testing.assert_allclose(f.P, P, rtol=1e-12)
    np.testing.assert_allclose(f.K[:, 0], k, rtol=1e-12)
    assert f.S[0, 0] == pytest.approx(s, rel=1e-12) and f.y[0] == pytest.approx(2.0, rel=1e-12)
    f.x, f.Q = [D("1"), D("2")], [[D("0.5"), D("0")], [D("0"), D("0.25")]]
    f.predict(0.5)
    F = np.array([[1.0, 0.5], [0.0, 1.0]])
    np.testing.assert_allclose(f.x, [2.0, 2.0], rtol=1e-12)
    np.testing.assert_allclose(f.P, F @ P @ F.T + np.diag([0.5, 0.25]), rtol=1e-12)
    for name in ("x", "P", "x_prior", "P_prior", "x_post", "P_post", "K", "y", "S", "z"):
        assert getattr(f, name).dtype == np.float64, name


def test_models_computing_in_extended_precision_are_read_as_float64():
    """fx and hx (filterpy's per-point form) may return another float type, here numpy's
    longdouble: their values are taken as float64 (filterpy stores them in float64 arrays
    too), so x and P stay float64 and the update's linear algebra (which has no longdouble)
    works; the result is the closed-form Kalman filter. (Where longdouble is float64, as on
    some platforms, the test still holds.) Kills ukf._per_point 6, 8, 18, 20."""
    def fx(x, dt):
        return np.array(_cv_point(x, dt), dtype=np.longdouble)

    def hx(x):
        return np.array(_x_point(x), dtype=np.longdouble)

    f = UnscentedKalmanFilter(2, 1, fx, hx)
    f.x, f.P, f.Q, f.R = np.array([1.0, 2.0]), np.array([[4.0, 1.0], [1.0, 3.0]]), np.diag([0.5, 0.25]), np.eye(1) * 2.0
    f.predict(0.5)
    F = np.array([[1.0, 0.5], [0.0, 1.0]])
    P1 = F @ np.array([[4.0, 1.0], [1.0, 3.0]]) @ F.T + np.diag([0.5, 0.25])
    assert f.x.dtype == np.float64 and f.P.dtype == np.float64 and f.x_prior.dtype == np.float64
    np.testing.assert_allclose(f.x, [2.0, 2.0], rtol=1e-12)
    np.testing.assert_allclose(f.P, P1, rtol=1e-12)
    assert f.update([3.0]) is True
    x, P, _, _ = _kalman(np.array([2.0, 2.0]), P1, 3.0, 2.0)
    np.testing.assert_allclose(f.x, x, rtol=1e-12)
    np.testing.assert_allclose(f.P, P, rtol=1e-12)
    assert f.x.dtype == np.float64 and f.P.dtype == np.float64
