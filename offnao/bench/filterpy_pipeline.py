"""The same pipeline with filterpy's UKF in place of ours: the baseline our filter's speed is
measured against. The ball models call ``filters.ukf.predict`` (a pure time update); inside
``with_filterpy_ukf()`` that call is served by filterpy 2.0's ``UnscentedKalmanFilter`` with
Merwe sigma points of the same parameters, one sigma point at a time as filterpy does it."""

from __future__ import annotations

import contextlib
from typing import Callable, Iterator

import numpy as np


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

    from filters import ukf

    ours = ukf.predict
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

    ukf.predict = predict
    try:
        yield
    finally:
        ukf.predict = ours
