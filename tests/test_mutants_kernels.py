"""filters.kernels: the behaviours its mutation-testing survivors showed untested (mutmut with
only_mutate = filters/kernels.py, tests test_kernels.py and test_imm.py). Expected values are
worked out independently: closed forms, hand-worked numbers, numpy."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_kernels import predict_k, spd, update_k

from filters import imm, kernels
from filters.config import filter_preset

IMM = filter_preset("imm")
PRM = imm.packed(IMM)
DT = 1 / 30


# ---------------------------------------------------------------- cholesky


def test_cholesky_reports_a_singular_matrix_as_not_positive_definite():
    """A zero pivot is not positive (kills x_cholesky__mutmut_12: `s >= 0`)."""
    assert kernels.cholesky(np.diag([1.0, 2.0, 3.0, 0.0]))[1] is False
    assert kernels.cholesky(np.array([[4.0, 2.0], [2.0, 1.0]]))[1] is False     # rank 1: the second pivot is exactly 0


def test_cholesky_factor_is_exactly_zero_above_the_diagonal():
    """A lower factor: nothing written above the diagonal, and L L^T = A (kills x_cholesky__mutmut_20
    and _22, which also fill the upper triangle, with rounding noise)."""
    rng = np.random.default_rng(21)
    for _ in range(20):
        A = spd(rng, 4)
        L, ok = kernels.cholesky(A)
        assert ok
        np.testing.assert_array_equal(np.triu(L, 1), np.zeros((4, 4)))
        np.testing.assert_allclose(L @ L.T, A, rtol=1e-12)


# ---------------------------------------------------------------- sym_eig


def test_sym_eig_returns_a_matrix_already_diagonal_to_working_precision_as_it_is():
    """Off-diagonal energy under 1e-36 of the diagonal's: no rotation, so the diagonal itself and
    V = I exactly (kills x_sym_eig__mutmut_9, _12, _13, _14, _17, _18, _19, _26: a wrong stopping test
    rotates it)."""
    S = np.diag([4e6, 3e6, 2e6, 1.0])
    S[0, 1] = S[1, 0] = 1e-13            # off = 1e-26, 1e-36 * scale = 2.9e-23
    lam, V = kernels.sym_eig(S)
    np.testing.assert_array_equal(lam, [4e6, 3e6, 2e6, 1.0])
    np.testing.assert_array_equal(V, np.eye(4))


def test_sym_eig_is_scale_free_down_to_tiny_matrices():
    """The stopping test is relative: a matrix of 1e-20 entries is diagonalised like its 1e20
    multiple (kills x_sym_eig__mutmut_10: scale starting at 1 stops at once)."""
    rng = np.random.default_rng(22)
    A = rng.normal(size=(4, 4))
    S = (A + A.T) * 1e-20
    lam, V = kernels.sym_eig(S)
    np.testing.assert_allclose(np.sort(lam), np.linalg.eigvalsh(S * 1e20) * 1e-20, rtol=1e-10)
    np.testing.assert_allclose(V @ np.diag(lam) @ V.T, S, atol=1e-33)


def test_sym_eig_diagonalises_couplings_next_to_a_zero_diagonal():
    """Zero diagonal, only neighbouring couplings: eigenvalues -2, -1, 1, 2 (kills x_sym_eig__mutmut_14:
    0/0 in its scale stops at once; _20: the superdiagonal left out of the stopping test; _40: an
    exact 0 coupling between equal diagonals rotated, 0/0)."""
    S = np.array([[0.0, 1.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 2.0], [0.0, 0.0, 2.0, 0.0]])
    lam, V = kernels.sym_eig(S)
    np.testing.assert_allclose(np.sort(lam), [-2.0, -1.0, 1.0, 2.0], atol=1e-14)
    np.testing.assert_allclose(V @ np.diag(lam) @ V.T, S, atol=1e-14)


def test_sym_eig_skips_a_zero_coupling_and_still_rotates_the_next_one():
    """Couplings (0, 1) = 0 and (0, 2) = 1: the block [[1, 1], [1, 1]] has eigenvalues 0 and 2, so
    0, 2, 2, 3 (kills x_sym_eig__mutmut_41: `break` leaves row 0 alone; _40: a coupling of exactly 1
    skipped)."""
    S = np.array([[1.0, 0.0, 1.0, 0.0], [0.0, 2.0, 0.0, 0.0], [1.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 3.0]])
    lam, V = kernels.sym_eig(S)
    np.testing.assert_allclose(np.sort(lam), [0.0, 2.0, 2.0, 3.0], atol=1e-14)
    np.testing.assert_allclose(V @ np.diag(lam) @ V.T, S, atol=1e-14)


def test_sym_eig_keeps_its_eigenvectors_orthonormal_to_a_few_ulps():
    """Each exact Jacobi rotation zeroes its coupling, so a 4x4 converges in a handful of sweeps and
    V^T V = I to within 20 eps (these 100 matrices: at most 8 eps). Kills x_sym_eig__mutmut_46: theta
    over 3 apq, a wrong angle, only halves the coupling per rotation, ~60 sweeps, ~40 eps."""
    rng = np.random.default_rng(24)
    worst = 0.0
    for _ in range(100):
        A = rng.normal(size=(4, 4))
        _, V = kernels.sym_eig((A + A.T) * 100.0)
        worst = max(worst, float(np.abs(V.T @ V - np.eye(4)).max()))
    assert worst < 20 * np.finfo(float).eps


# ---------------------------------------------------------------- mixing


def test_mixing_two_nearly_coincident_point_estimates_gives_their_spread():
    """P0_j = sum_i W_ij (P_i + (x_i - m_j)(x_i - m_j)^T); with P_i = 0 and two models that closed form
    is W_0j W_1j d d^T, d = x_0 - x_1. Estimates 5 m out and a micrometre apart: the spread must not
    drown in the rounding of m_j (kills x_mix__mutmut_58 and _66, (x + m)(x - m)^T: equal in exact
    arithmetic, off by 0.1-5 % here)."""
    X = np.array([[5000.123, -3000.7, 0.0, 0.0], [5000.124, -3000.702, 0.0, 0.0]])
    P = np.zeros((2, 4, 4))
    mu = np.array([0.3, 0.7])
    Pi = np.array([[0.9, 0.1], [0.2, 0.8]])
    M, S, c = kernels.mix(X, P, mu, Pi)
    cj = np.array([0.9 * 0.3 + 0.2 * 0.7, 0.1 * 0.3 + 0.8 * 0.7])
    W = np.array([[0.9 * 0.3 / cj[0], 0.1 * 0.3 / cj[1]], [0.2 * 0.7 / cj[0], 0.8 * 0.7 / cj[1]]])
    d = np.array([-1e-3, 2e-3, 0.0, 0.0])
    np.testing.assert_allclose(c, cj, rtol=1e-15)
    for j in range(2):
        np.testing.assert_allclose(S[j], W[0, j] * W[1, j] * np.outer(d, d), rtol=1e-6, atol=1e-20)


# ---------------------------------------------------------------- head motion, rolling


def test_head_motion_noise_reaches_a_ball_closer_than_a_millimetre():
    """§3.2.4 at d = 0.5 mm: J diag(sd^2, sh^2) J^T with sd = pitch gain |dpitch| d, sh = yaw gain |dyaw|,
    J = d(x, y)/d(d, h) (kills x__head__mutmut_8: `d > 1`)."""
    Q = np.zeros((4, 4))
    kernels._head(Q, 0.3, 0.4, 0.2, -0.1, PRM)
    d, h = 0.5, math.atan2(0.4, 0.3)
    sd, sh = IMM.head_pitch_gain * 0.1 * d, IMM.head_yaw_gain * 0.2
    J = np.array([[math.cos(h), -d * math.sin(h)], [math.sin(h), d * math.cos(h)]])
    np.testing.assert_allclose(Q[:2, :2], J @ np.diag([sd * sd, sh * sh]) @ J.T, rtol=1e-12)
    assert Q[0, 0] > 0.0 and not Q[2:].any()


def test_a_gentle_deceleration_still_slows_the_ball():
    """0.5 mm/s^2 (the config allows any decel >= 0) over 1 s from 500 mm/s along (0.6, 0.8): it
    travels 500 - 0.25 mm and keeps 499.5 mm/s (kills x__roll__mutmut_5: `decel > 1`)."""
    p = np.array([0.0, 0.0, 300.0, 400.0])
    kernels._roll(p, 1.0, 1.0, 0.5)
    np.testing.assert_allclose(p, [0.6 * 499.75, 0.8 * 499.75, 0.6 * 499.5, 0.8 * 499.5], rtol=1e-14)


# ---------------------------------------------------------------- the unscented transform's weights


def test_ukf_predict_weights_the_spread_by_the_covariance_weights():
    """prm carries 9 mean weights and 9 covariance weights; with any such weights (not only
    Merwe's, whose covariance weights past the first all equal the mean weights) the covariance is
    Q + sum_i wc_i (s_i - m)(s_i - m)^T over the sigma points x, x +- columns of chol(c P); dt = 0 rolls
    nothing (kills x_ukf_predict__mutmut_77: weight index WC - i)."""
    prm = PRM.copy()
    wm = np.array([0.2, 0.05, 0.1, 0.15, 0.05, 0.1, 0.1, 0.15, 0.1])
    wc = np.array([0.5, 0.01, 0.02, 0.03, 0.04, 0.05, 0.06, 0.07, 0.08])
    prm[kernels.WM:kernels.WM + 9], prm[kernels.WC:kernels.WC + 9] = wm, wc
    rng = np.random.default_rng(23)
    x = np.array([1000.0, -500.0, 300.0, 200.0])
    P, Q = spd(rng, 4, 1000.0), spd(rng, 4, 10.0)
    m, Pn, rep = kernels.ukf_predict(x, P, Q, 0.0, prm)
    L = np.linalg.cholesky(prm[kernels.UKF_C] * P)
    sig = np.vstack([x, x + L.T, x - L.T])
    mo = wm @ sig
    Po = Q + (sig - mo).T @ np.diag(wc) @ (sig - mo)
    assert rep == 0
    np.testing.assert_allclose(m, mo, rtol=1e-12)
    np.testing.assert_allclose(Pn, Po, rtol=1e-10, atol=1e-9 * np.abs(Po).max())


# ---------------------------------------------------------------- imm_predict: which inputs count as motion


def _stationary_alone(odo, dhead):
    """imm_predict with each model kept to itself (mu = (0, 1), Pi = I), the stationary model at
    (1000, 500) with P = diag(100, 200, 1, 1)."""
    X = np.array([[1000.0, 500.0, 0.0, 0.0], [1000.0, 500.0, 0.0, 0.0]])
    P = np.stack([np.diag([100.0, 200.0, 1e4, 1e4]), np.diag([100.0, 200.0, 1.0, 1.0])])
    Xn, Pn, c, rep = predict_k(X, P, np.array([0.0, 1.0]), np.eye(2), DT, 0.0, np.array(odo, dtype=float),
                               np.array(dhead, dtype=float), PRM)
    np.testing.assert_array_equal(c, [0.0, 1.0])
    assert rep == 0
    return Xn[1], Pn[1]


@pytest.mark.parametrize("odo", [(1.0, 0.0, 0.0), (40.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, -15.0, 0.0),
                                 (0.0, 0.0, 1.0), (0.0, 0.0, 0.3)])
def test_odometry_with_one_nonzero_component_moves_the_ball_into_the_new_frame(odo):
    """Any one of forward, left, turn is odometry: (x - fwd, y - left) rotated by -turn (kills
    x_imm_predict__mutmut_21 to _29, the has_odo test: each misses a one-component step, some only
    a step of exactly 1)."""
    fwd, left, turn = odo
    x, _ = _stationary_alone(odo, (0.0, 0.0))
    px, py = 1000.0 - fwd, 500.0 - left
    c, s = math.cos(turn), math.sin(turn)
    np.testing.assert_allclose(x, [c * px + s * py, -s * px + c * py, 0.0, 0.0], rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("dhead", [(1.0, 0.0), (0.2, 0.0), (0.0, 1.0), (0.0, -0.05)], ids=["yaw1", "yaw", "pitch1", "pitch"])
def test_head_motion_with_one_nonzero_component_adds_its_noise(dhead):
    """Yaw alone or pitch alone is head motion: P[:2, :2] + q_stat dt I + the polar covariance at the
    ball (kills x_imm_predict__mutmut_30 to _35, the has_head test)."""
    dyaw, dpitch = dhead
    _, P = _stationary_alone((0.0, 0.0, 0.0), dhead)
    d, h = math.hypot(1000.0, 500.0), math.atan2(500.0, 1000.0)
    sd, sh = IMM.head_pitch_gain * abs(dpitch) * d, IMM.head_yaw_gain * abs(dyaw)
    J = np.array([[math.cos(h), -d * math.sin(h)], [math.sin(h), d * math.cos(h)]])
    expect = np.diag([100.0, 200.0]) + IMM.q_stat_mm2_s * DT * np.eye(2) + J @ np.diag([sd * sd, sh * sh]) @ J.T
    np.testing.assert_allclose(P[:2, :2], expect, rtol=1e-12)


# ---------------------------------------------------------------- imm_update


def test_update_with_sub_millimetre_covariances_still_updates():
    """An innovation covariance of determinant under 1 (P and R of 0.1 mm^2) is positive definite:
    the linear Kalman update x + K y, P - K H P with K = P H^T S^-1 (kills x_imm_update__mutmut_45:
    `det > 1`)."""
    X = np.array([[10.0, 20.0, 0.0, 0.0], [10.0, 20.0, 0.0, 0.0]])
    P = np.stack([np.diag([0.1, 0.1, 1.0, 1.0]), np.diag([0.1, 0.1, 1.0, 1.0])])
    z, R = np.array([10.3, 19.8]), 0.1 * np.eye(2)
    Xn, Pn, m2, ll, rep = update_k(X, P, z, R)
    H = np.hstack([np.eye(2), np.zeros((2, 2))])
    for j in range(2):
        S = H @ P[j] @ H.T + R
        K = P[j] @ H.T @ np.linalg.inv(S)
        y = z - X[j, :2]
        np.testing.assert_allclose(Xn[j], X[j] + K @ y, rtol=1e-12)
        np.testing.assert_allclose(Pn[j], P[j] - K @ H @ P[j], rtol=1e-12, atol=1e-15)
        assert m2[j] == pytest.approx((0.3 ** 2 + 0.2 ** 2) / 0.2, rel=1e-12)
        assert ll[j] == pytest.approx(-0.5 * m2[j] - 0.5 * math.log(0.04) - math.log(2 * math.pi), rel=1e-12)
    assert rep == 0


def test_update_counts_every_repaired_model():
    """Both models exact in position (R = 0 leaves P[:2, :2] = 0): two repairs (kills
    x_imm_update__mutmut_119: `repairs = 1`)."""
    X = np.array([[100.0, 0.0, 0.0, 0.0], [100.0, 0.0, 0.0, 0.0]])
    P = np.stack([np.diag([100.0, 100.0, 1.0, 1.0]), np.diag([50.0, 80.0, 2.0, 2.0])])
    Xn, Pn, m2, ll, rep = update_k(X, P, np.array([110.0, 5.0]), np.zeros((2, 2)))
    assert rep == 2
    for j in range(2):
        assert kernels.cholesky(Pn[j])[1]
        np.testing.assert_allclose(Xn[j, :2], [110.0, 5.0])
