"""The same pipeline with filterpy's UKF in place of ours: the baseline our filter's speed is
measured against. Inside ``with_filterpy_ukf()`` every UKF time update is served by filterpy
2.0's ``UnscentedKalmanFilter`` with Merwe sigma points of the same parameters, one sigma point
at a time as filterpy does it:

* the dual-mode models (``seed``, ``physical``) call ``filters.ukf.predict``, which is swapped;
* the IMM (the default) does its time update in compiled code (``filters.kernels``), so its
  ``filters.imm.predict`` is swapped for ``numpy_imm_predict``: the same mixing (ours), then
  each model's process noise, odometry and head motion in numpy (``filters.models``), as a
  filterpy user would write them, and the moving model's UKF step by ``filters.ukf.predict``,
  that is, by filterpy. tests/test_kernels.py checks this numpy IMM against the kernels."""

from __future__ import annotations

import contextlib
from typing import Callable, Iterator

import numpy as np

from filters import imm, kernels, ukf
from filters.config import FilterConfig
from filters.models import add_head_noise, fx_moving, odometry_transform, process_noise


def filterpy_missing() -> str:
    """Why filterpy cannot be used here, or "" when it can."""
    try:
        from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter  # noqa: F401
    except ImportError as e:
        return f"filterpy not installed ({e}); it is in the test extra"
    return ""


@contextlib.contextmanager
def with_filterpy_ukf(alpha: float, beta: float, kappa: float) -> Iterator[None]:
    from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

    ours, ours_imm = ukf.predict, imm.predict
    filters: dict[tuple[int, Callable], UnscentedKalmanFilter] = {}

    def predict(x, P, Q, fx, dt, wm, wc, c, **fx_args):
        n = len(x)
        kf = filters.get((n, fx))
        if kf is None:
            def one(s, dt, **kw):
                return fx(np.asarray(s)[None, :], dt, **kw)[0]
            kf = UnscentedKalmanFilter(n, 2, dt, lambda s: s[:2], one, MerweScaledSigmaPoints(n, alpha, beta, kappa))
            filters[(n, fx)] = kf
        kf.x, kf.P, kf.Q = np.array(x, dtype=float), np.array(P, dtype=float), Q
        kf.predict(dt=dt, **fx_args)
        return kf.x.copy(), 0.5 * (kf.P + kf.P.T), 0

    ukf.predict, imm.predict = predict, numpy_imm_predict
    try:
        yield
    finally:
        ukf.predict, imm.predict = ours, ours_imm


def numpy_model_predict(j: int, x: np.ndarray, P: np.ndarray, dt: float, extra: float, dodo, dhead,
                        cfg: FilterConfig) -> tuple[np.ndarray, np.ndarray, int]:
    """One IMM model's time update (j = 0 moving, 1 stationary) from a mixed start, in numpy."""
    if j == 0:
        Q = process_noise(4, dt, cfg, extra)
    else:
        Q = np.zeros((4, 4))
        Q[0, 0] = Q[1, 1] = cfg.q_stat_mm2_s * dt + extra
    if dodo is not None:
        x, P, Qo = odometry_transform(x, P, *dodo, cfg)
        Q = Q + Qo
    add_head_noise(Q, float(x[0]), float(x[1]), dhead, cfg)
    if j == 0:
        wm, wc, c = ukf.merwe_weights(4, cfg.ukf_alpha, cfg.ukf_beta, cfg.ukf_kappa)
        return ukf.predict(x, P, Q, fx_moving, dt, wm, wc, c, friction_per_s=cfg.friction_per_s,
                           decel_mm_s2=cfg.decel_mm_s2)
    Pn = np.zeros((4, 4))
    Pn[:2, :2] = P[:2, :2] + Q[:2, :2]
    Pn[2, 2] = Pn[3, 3] = cfg.imm_kick_sd_mm_s ** 2
    return np.array([x[0], x[1], 0.0, 0.0]), Pn, 0


def numpy_imm_predict(X: np.ndarray, P: np.ndarray, mu, Pi: np.ndarray, inp, cfg: FilterConfig):
    """``filters.imm.predict`` with the models in numpy and the UKF step by ``ukf.predict``."""
    extra = cfg.unstable_var_mm2_s * inp.dt if inp.unstable else 0.0
    X0, P0, c = kernels.mix(X, P, np.asarray(mu, dtype=float), Pi)
    out = [numpy_model_predict(j, X0[j], P0[j], inp.dt, extra, inp.dodo, inp.dhead, cfg) for j in range(2)]
    Xn, Pn = np.stack([o[0] for o in out]), np.stack([o[1] for o in out])
    return Xn, Pn, c, out[0][2] + out[1][2], bool(np.isfinite(Xn).all() and np.isfinite(Pn).all())
