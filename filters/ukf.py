"""A generic, vectorised, numerically guarded Unscented Kalman Filter (report §3.1).

Conventions follow filterpy's ``UnscentedKalmanFilter`` with van der Merwe scaled sigma
points, on purpose (tests/test_ukf.py runs the same problems through both):

* ``predict(dt, **fx_args)`` draws sigma points from (x, P), propagates them with ``fx``,
  takes the unscented transform and adds ``Q``.
* ``update(z, R=None, **hx_args)`` draws the sigma points afresh from the predicted mean and
  covariance (filterpy 2.0 does the same, at the end of ``predict()``), maps them with
  ``hx`` and applies the Kalman update ``x += K y``, ``P -= K S K^T``. (Two updates without a
  predict in between: filterpy reuses the stale points of the last predict, we draw them from
  the current x, P; for the usual predict/update alternation the two are identical.)

Differences from filterpy:

* The class takes filterpy's per-point ``fx(x, dt, **fx_args)`` and ``hx(x, **hx_args)``
  unchanged; with ``batched=True`` (and in the pure core below, which ``filters.ball`` calls)
  they receive *all* sigma points at once as an ``(n_sigma, dim)`` array and return
  ``(n_sigma, dim_out)``: no Python loop.
* ``P`` is kept exactly symmetric (``(P + P^T) / 2`` after every step).
* A failed Cholesky factorisation, or a ``P`` that is not positive definite after an update
  (``P - K S K^T`` can lose definiteness by cancellation when ``R << P``), is repaired by
  **eigenvalue clipping**: ``P = V diag(max(l, floor)) V^T`` with
  ``floor = max(1e-12 * max|l|, 1e-9)``; each repair is counted in ``repairs``.
* A non-finite ``z`` or ``R`` is rejected (state untouched), counted in ``rejected`` and
  reported with a ``NonFiniteMeasurement`` warning.

The functional core (``merwe_weights``, ``sigma_points``, ``unscented_transform``,
``predict``, ``update``) is pure and is what ``filters.ball`` calls; the class is a thin
stateful wrapper for filterpy users.
"""

from __future__ import annotations

import warnings
from functools import lru_cache
from typing import Callable, NamedTuple

import numpy as np

_chol = np.linalg.cholesky
_LinAlgError = np.linalg.LinAlgError


class NonFiniteMeasurement(RuntimeWarning):
    """A measurement (or its noise) contained NaN or infinity and was ignored."""


@lru_cache(maxsize=64)
def merwe_weights(n: int, alpha: float, beta: float, kappa: float) -> tuple[np.ndarray, np.ndarray, float]:
    """Van der Merwe weights ``(Wm, Wc, n + lambda)``; the arrays are read-only."""
    lam = alpha ** 2 * (n + kappa) - n
    c = n + lam
    if not c > 0:
        raise ValueError(f"alpha^2 (n + kappa) must be positive (got {c}) for n={n}")
    wm = np.full(2 * n + 1, 0.5 / c)
    wc = wm.copy()
    wm[0] = lam / c
    wc[0] = lam / c + (1.0 - alpha ** 2 + beta)
    wm.flags.writeable = False
    wc.flags.writeable = False
    return wm, wc, c


def repair_psd(P: np.ndarray) -> np.ndarray:
    """Nearest (in the eigenvalue sense) symmetric positive definite matrix: clip eigenvalues."""
    S = 0.5 * (P + P.T)
    lam, V = np.linalg.eigh(S)
    floor = max(1e-12 * float(np.max(np.abs(lam))), 1e-9)
    R = (V * np.maximum(lam, floor)) @ V.T
    return 0.5 * (R + R.T)


def safe_cholesky(A: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
    """Lower Cholesky factor of ``A``; on failure repair ``A`` first. Returns (L, A_used, repaired)."""
    try:
        return _chol(A), A, False
    except _LinAlgError:
        A = repair_psd(A)
        return _chol(A), A, True


def sigma_points(x: np.ndarray, P: np.ndarray, c: float) -> tuple[np.ndarray, bool]:
    """The 2n+1 scaled sigma points ``x, x + col_k(sqrt(cP)), x - col_k(sqrt(cP))`` as rows."""
    L, _, repaired = safe_cholesky(c * P)
    U = L.T                                   # rows of U = columns of L (filterpy's upper factor)
    return np.concatenate((x[None, :], x + U, x - U)), repaired


def unscented_transform(sigmas: np.ndarray, wm: np.ndarray, wc: np.ndarray,
                        noise: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Weighted mean and (symmetrised) covariance of the sigma points, plus ``noise``."""
    m = wm @ sigmas
    d = sigmas - m
    P = (d.T * wc) @ d
    if noise is not None:
        P = P + noise
    return m, 0.5 * (P + P.T)


def is_pd(P: np.ndarray) -> bool:
    try:
        _chol(P)
        return True
    except _LinAlgError:
        return False


def predict(x: np.ndarray, P: np.ndarray, Q: np.ndarray, fx: Callable, dt: float,
            wm: np.ndarray, wc: np.ndarray, c: float, **fx_args) -> tuple[np.ndarray, np.ndarray, int]:
    """Pure UKF time update. Returns (x, P, repairs)."""
    sig, rep = sigma_points(x, P, c)
    xf, Pf = unscented_transform(fx(sig, dt, **fx_args), wm, wc, Q)
    return xf, Pf, int(rep)


class Update(NamedTuple):
    x: np.ndarray
    P: np.ndarray
    y: np.ndarray          # innovation z - h(x)
    S: np.ndarray          # innovation covariance
    K: np.ndarray          # Kalman gain
    mahalanobis2: float    # y^T S^-1 y
    repairs: int


def update(x: np.ndarray, P: np.ndarray, z: np.ndarray, R: np.ndarray, hx: Callable,
           wm: np.ndarray, wc: np.ndarray, c: float, **hx_args) -> Update:
    """Pure UKF measurement update (caller has checked that z and R are finite)."""
    sig, rep = sigma_points(x, P, c)
    sh = hx(sig, **hx_args)
    zp, S = unscented_transform(sh, wm, wc, R)
    SI = np.linalg.inv(S)
    Pxz = ((sig - x).T * wc) @ (sh - zp)
    K = Pxz @ SI
    y = z - zp
    xn = x + K @ y
    Pn = P - K @ S @ K.T
    Pn = 0.5 * (Pn + Pn.T)
    if not is_pd(Pn):
        Pn = repair_psd(Pn)
        rep += 1
    return Update(xn, Pn, y, S, K, float(y @ SI @ y), int(rep))


def _per_point(f: Callable, n_args: int) -> Callable:
    """A filterpy-style model of one point (``fx(x, dt, **kw)`` or ``hx(x, **kw)``) applied to
    every sigma point (rows of an (n_sigma, dim) array)."""
    if n_args == 2:
        return lambda s, dt, **kw: np.stack([np.asarray(f(p, dt, **kw), dtype=float) for p in s])
    return lambda s, **kw: np.stack([np.atleast_1d(np.asarray(f(p, **kw), dtype=float)) for p in s])


class UnscentedKalmanFilter:
    """A drop-in for filterpy's ``UnscentedKalmanFilter`` (see the module docstring).

    ``fx(x, dt, **fx_args)`` and ``hx(x, **hx_args)`` are filterpy's: functions of one point,
    called for each sigma point. With ``batched=True`` they receive every sigma point at once
    as an ``(n_sigma, dim)`` array and return ``(n_sigma, dim_out)`` (no Python loop: what
    ``filters.ball`` uses)."""

    def __init__(self, dim_x: int, dim_z: int, fx: Callable, hx: Callable,
                 alpha: float = 1.0, beta: float = 2.0, kappa: float = 0.0, *, batched: bool = False):
        self._dim_x, self._dim_z = int(dim_x), int(dim_z)
        self.batched = bool(batched)
        self.fx_point, self.hx_point = fx, hx
        self.fx = fx if batched else _per_point(fx, 2)
        self.hx = hx if batched else _per_point(hx, 1)
        self.Wm, self.Wc, self._c = merwe_weights(self._dim_x, float(alpha), float(beta), float(kappa))
        self.x = np.zeros(dim_x)
        self.P = np.eye(dim_x)
        self.Q = np.eye(dim_x)
        self.R = np.eye(dim_z)
        self.x_prior, self.P_prior = self.x.copy(), self.P.copy()
        self.x_post, self.P_post = self.x.copy(), self.P.copy()
        self.K = np.zeros((dim_x, dim_z))
        self.y = np.zeros(dim_z)
        self.S = np.zeros((dim_z, dim_z))
        self.mahalanobis2 = 0.0
        self.z = None
        self.rejected = 0      # non-finite measurements ignored
        self.repairs = 0       # covariance repairs (failed Cholesky / lost definiteness)

    def predict(self, dt: float, **fx_args) -> None:
        self.x, self.P, rep = predict(np.asarray(self.x, float), np.asarray(self.P, float),
                                      np.asarray(self.Q, float), self.fx, dt,
                                      self.Wm, self.Wc, self._c, **fx_args)
        self.repairs += rep
        self.x_prior, self.P_prior = self.x.copy(), self.P.copy()

    def update(self, z, R=None, **hx_args) -> bool:
        """Measurement update; returns False (state untouched) if z is None or non-finite."""
        if z is None:
            self.x_post, self.P_post = self.x.copy(), self.P.copy()
            return False
        z = np.asarray(z, float).reshape(self._dim_z)
        if R is None:
            R = self.R
        elif np.isscalar(R):
            R = np.eye(self._dim_z) * R
        R = np.asarray(R, float)
        if not (np.isfinite(z).all() and np.isfinite(R).all()):
            self.rejected += 1
            warnings.warn(f"non-finite measurement ignored ({self.rejected} so far)",
                          NonFiniteMeasurement, stacklevel=2)
            return False
        u = update(np.asarray(self.x, float), np.asarray(self.P, float), z, R, self.hx,
                   self.Wm, self.Wc, self._c, **hx_args)
        self.x, self.P, self.y, self.S, self.K = u.x, u.P, u.y, u.S, u.K
        self.mahalanobis2 = u.mahalanobis2
        self.repairs += u.repairs
        self.z = z.copy()
        self.x_post, self.P_post = self.x.copy(), self.P.copy()
        return True
