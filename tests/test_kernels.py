"""filters.kernels (the IMM's compiled arithmetic) against numpy and filters.ukf, and compiled
against uncompiled (OFFNAO_JIT=0), bit for bit."""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from filters import imm, jit, kernels, ukf
from filters.config import filter_preset
from filters.models import fx_moving, linear_update
from offnao.bench.filterpy_pipeline import numpy_imm_predict, numpy_model_predict, with_filterpy_ukf

IMM = filter_preset("imm")
SEED = filter_preset("seed")
ROOT = Path(__file__).resolve().parents[1]


def spd(rng, n, scale=100.0):
    A = rng.normal(size=(n, n))
    return A @ A.T * scale + np.eye(n)


def predict_k(X, P, mu, Pi, dt, extra, odo, dhead, prm):
    """kernels.imm_predict, mu (2,), odo (3,) and dhead (2,) passed as its numbers, its outputs
    returned: (X, P, c, repairs)."""
    Xn, Pn, c = np.full((2, 4), np.nan), np.full((2, 4, 4), np.nan), np.full(2, np.nan)
    r = kernels.imm_predict(X, P, *map(float, mu), Pi, dt, extra, *map(float, odo), *map(float, dhead), prm, Xn, Pn, c)
    assert (r >= 0) == (np.isfinite(Xn).all() and np.isfinite(Pn).all())
    return Xn, Pn, c, r


def update_k(X, P, z, R):
    """kernels.imm_update, its outputs returned: (X, P, m2, loglik, repairs)."""
    Xn, Pn, fit = np.full((2, 4), np.nan), np.full((2, 4, 4), np.nan), np.full(4, np.nan)
    rep = kernels.imm_update(X, P, z, R, Xn, Pn, fit)
    return Xn, Pn, fit[:2], fit[2:], rep


def test_the_kernels_are_compiled_unless_switched_off():
    """make test runs the kernels compiled ahead of time (where there is a C compiler, else by
    the JIT); OFFNAO_JIT=0 and mutation testing run the Python."""
    off = os.environ.get("OFFNAO_JIT", "1") == "0" or "MUTANT_UNDER_TEST" in os.environ
    assert kernels.COMPILED is (not off)
    if off:
        assert kernels.BACKEND == "python" and kernels.UNCHECKED["imm_predict"] is kernels.imm_predict
    elif jit.backend() == "aot" and shutil.which("cc"):
        assert kernels.BACKEND == "aot"
        assert kernels.imm_predict.unchecked is kernels.UNCHECKED["imm_predict"]
    else:
        assert kernels.BACKEND == "jit" and hasattr(kernels.imm_predict, "py_func")


def test_jit_is_off_when_asked_or_under_mutation(monkeypatch):
    def f():
        return 1

    monkeypatch.delenv("OFFNAO_JIT", raising=False)
    monkeypatch.delenv("MUTANT_UNDER_TEST", raising=False)
    assert jit.enabled({"f": f})
    monkeypatch.setenv("OFFNAO_JIT", "0")
    assert not jit.enabled({"f": f})
    monkeypatch.delenv("OFFNAO_JIT")
    monkeypatch.setenv("MUTANT_UNDER_TEST", "filters.kernels.x_mix__mutmut_1")
    assert not jit.enabled({"f": f})
    monkeypatch.delenv("MUTANT_UNDER_TEST")
    f.__wrapped__ = f                                   # a trampoline (functools.wraps)
    assert not jit.enabled({"f": f})
    ns = {"f": f}
    assert jit.compile_in(ns, ["f"]) is False and ns["f"] is f


def test_cholesky_matches_numpy_and_fails_where_it_does():
    rng = np.random.default_rng(3)
    for _ in range(50):
        A = spd(rng, 4)
        L, ok = kernels.cholesky(A)
        assert ok
        np.testing.assert_allclose(L, np.linalg.cholesky(A), rtol=1e-12, atol=1e-12)
    for bad in (np.diag([1.0, -1.0, 1.0, 1.0]), np.diag([1.0, 1.0, 0.0, 1.0])):
        assert kernels.cholesky(bad)[1] is False
        assert not ukf.is_pd(bad)
    assert kernels.cholesky(np.full((4, 4), np.nan))[1] is False      # (numpy's returns NaN without raising)


def test_sym_eig_and_the_repair_match_numpy():
    rng = np.random.default_rng(4)
    for _ in range(50):
        A = rng.normal(size=(4, 4)) * 100.0
        S = 0.5 * (A + A.T)
        lam, V = kernels.sym_eig(S)
        np.testing.assert_allclose(np.sort(lam), np.linalg.eigvalsh(S), rtol=1e-10, atol=1e-10 * np.abs(lam).max())
        np.testing.assert_allclose(V @ np.diag(lam) @ V.T, S, atol=1e-9 * np.abs(S).max())
        np.testing.assert_allclose(V.T @ V, np.eye(4), atol=1e-12)
        R = kernels.repair_psd(A)                   # the symmetric part, eigenvalues clipped
        np.testing.assert_allclose(R, ukf.repair_psd(A), rtol=1e-9, atol=1e-9 * np.abs(A).max())
        assert kernels.cholesky(R)[1]
    # the floor: max(1e-12 max|l|, 1e-9)
    R = kernels.repair_psd(np.diag([4.0, -1.0, 0.0, 1e-20]))
    np.testing.assert_allclose(np.diag(R), [4.0, 1e-9, 1e-9, 1e-9], rtol=1e-12)
    big = kernels.repair_psd(np.diag([4e6, -1.0, 1.0, 2.0]))
    assert big[1, 1] == pytest.approx(4e-6, rel=1e-12)


def test_mixing_takes_the_identity_column_of_an_unreachable_model():
    X = np.array([[1.0, 2.0, 3.0, 4.0], [5.0, 6.0, 0.0, 0.0]])
    P = np.stack([np.eye(4), 2 * np.eye(4)])
    M, S, c = kernels.mix(X, P, np.array([1.0, 0.0]), np.array([[1.0, 0.0], [0.0, 1.0]]))
    np.testing.assert_array_equal(c, [1.0, 0.0])
    np.testing.assert_array_equal(M, X)                 # model 1 (c = 0) starts from itself
    np.testing.assert_array_equal(S, P)


def old_predict(x, P, Q, dt, cfg):
    wm, wc, c = ukf.merwe_weights(4, cfg.ukf_alpha, cfg.ukf_beta, cfg.ukf_kappa)
    return ukf.predict(x, P, Q, fx_moving, dt, wm, wc, c, friction_per_s=cfg.friction_per_s,
                       decel_mm_s2=cfg.decel_mm_s2)


@pytest.mark.parametrize("cfg", [IMM, SEED], ids=["rolling", "friction"])
def test_ukf_predict_matches_filters_ukf(cfg):
    rng = np.random.default_rng(5)
    prm = imm.packed(cfg)
    for k in range(40):
        x = np.array([*rng.normal(size=2) * 2000, *rng.normal(size=2) * (0.1 if k % 5 == 0 else 800.0)])
        P, Q = spd(rng, 4, 1000.0), spd(rng, 4, 10.0)
        dt = float(rng.uniform(0.0, 0.2))
        xk, Pk, rep = kernels.ukf_predict(x.copy(), P, Q, dt, prm)
        xo, Po, rep_o = old_predict(x, P, Q, dt, cfg)
        assert rep == rep_o == 0
        np.testing.assert_allclose(xk, xo, rtol=1e-10, atol=1e-9)
        np.testing.assert_allclose(Pk, Po, rtol=1e-9, atol=1e-9 * np.abs(Po).max())


def test_ukf_predict_repairs_an_indefinite_covariance_and_never_raises():
    prm = imm.packed(IMM)
    P = np.diag([100.0, -5.0, 1e4, 1e4])
    x = np.array([1000.0, 0.0, 300.0, 0.0])
    xk, Pk, rep = kernels.ukf_predict(x, P, np.eye(4), 1 / 30, prm)
    xo, Po, rep_o = old_predict(x, P, np.eye(4), 1 / 30, IMM)
    assert rep == rep_o == 1
    np.testing.assert_allclose(xk, xo, rtol=1e-9)
    np.testing.assert_allclose(Pk, Po, rtol=1e-8, atol=1e-6)
    xn, Pn, _ = kernels.ukf_predict(x, np.full((4, 4), np.nan), np.eye(4), 1 / 30, prm)
    assert np.isnan(xn).all() and np.isnan(Pn).all()    # imm_step then keeps its last sound state


@pytest.mark.parametrize("dodo,dhead,extra", [(None, None, 0.0), ((40.0, -15.0, 0.2), None, 0.0),
                                              (None, (0.1, -0.05), 0.0), ((-30.0, 5.0, -0.4), (-0.2, 0.02), 250.0)],
                         ids=["plain", "odometry", "head", "all"])
def test_imm_predict_matches_the_numpy_models(dodo, dhead, extra):
    rng = np.random.default_rng(6)
    prm = imm.packed(IMM)
    for _ in range(20):
        X = np.array([[*rng.normal(size=2) * 2000, *rng.normal(size=2) * 600], [*rng.normal(size=2) * 2000, 0, 0]])
        P = np.stack([spd(rng, 4, 1000.0), spd(rng, 4, 1000.0)])
        mu = rng.dirichlet([1.0, 1.0])
        Pi = imm._transitions(1 / 30, IMM, 500.0)
        X0, P0, c = kernels.mix(X, P, mu, Pi)
        np.testing.assert_allclose(c, Pi.T @ mu, rtol=1e-14)
        odo = np.zeros(3) if dodo is None else np.array(dodo)
        dh = np.zeros(2) if dhead is None else np.array(dhead)
        Xn, Pn, cn, rep = predict_k(X, P, mu, Pi, 1 / 30, extra, odo, dh, prm)
        np.testing.assert_array_equal(cn, c)
        assert rep == 0
        for j in range(2):
            xo, Po, _ = numpy_model_predict(j, X0[j].copy(), P0[j].copy(), 1 / 30, extra, dodo, dhead, IMM)
            np.testing.assert_allclose(Xn[j], xo, rtol=1e-10, atol=1e-8)
            np.testing.assert_allclose(Pn[j], Po, rtol=1e-9, atol=1e-9 * np.abs(Po).max())


def test_the_filterpy_baseline_serves_the_imms_time_update_and_agrees():
    """offnao bench's filterpy pipeline: inside with_filterpy_ukf() the IMM's moving-model step
    is filterpy's (one call per tick) and the replayed estimates stay those of our kernels."""
    import filterpy.kalman

    from filters.ball import ball_step
    from offnao.eval.synth import trajectory

    ticks, _ = trajectory("kicked", 1, seconds=3.0, cfg=IMM)
    calls = []
    real = filterpy.kalman.UnscentedKalmanFilter.predict

    def counted(self, *a, **k):
        calls.append(1)
        return real(self, *a, **k)

    def run():
        s, out = None, []
        for t in ticks:
            s, e = ball_step(s, t, IMM)
            out.append((e.x_mm, e.y_mm, e.vx_mm_s, e.mode_probability))
        return np.array(out)

    ours = run()
    filterpy.kalman.UnscentedKalmanFilter.predict = counted
    try:
        with with_filterpy_ukf(IMM.ukf_alpha, IMM.ukf_beta, IMM.ukf_kappa):
            assert imm.predict is numpy_imm_predict
            theirs = run()
    finally:
        filterpy.kalman.UnscentedKalmanFilter.predict = real
    assert len(calls) == len(ticks) - 1                 # every tick after the first predicts once
    np.testing.assert_allclose(theirs, ours, rtol=1e-7, atol=1e-6)
    assert imm.predict.__module__ == "filters.imm"      # and it is put back


def test_a_prediction_that_is_not_finite_says_so_with_its_repairs():
    """imm_predict returns -1 - repairs for a NaN or infinite result (imm_step then keeps its
    last sound state and counts one more repair)."""
    X = np.zeros((2, 4))
    P = np.stack([np.diag([100.0, -5.0, 1e4, 1e4]), np.eye(4)])     # the moving model: repaired
    Pi = imm._transitions(1 / 30, IMM, 0.0)
    mu = np.array([1.0, 0.0])
    *_, r = predict_k(X, P, mu, Pi, 1 / 30, 0.0, np.zeros(3), np.zeros(2), imm.packed(IMM))
    assert r == 1
    X[1, 0] = np.inf                                                # 0 x inf in the mixing: NaN
    *_, r = predict_k(X, P, mu, Pi, 1 / 30, 0.0, np.zeros(3), np.zeros(2), imm.packed(IMM))
    assert r == -2


def test_imm_update_matches_the_linear_update_and_the_likelihood():
    rng = np.random.default_rng(7)
    for _ in range(40):
        X = rng.normal(size=(2, 4)) * 1000
        P = np.stack([spd(rng, 4, 1000.0), spd(rng, 4, 1000.0)])
        z, R = rng.normal(size=2) * 1000, spd(rng, 2, 50.0)
        Xn, Pn, m2, ll, rep = update_k(X, P, z, R)
        assert rep == 0
        for j in range(2):
            S = P[j][:2, :2] + R
            xo, Po = linear_update(X[j], P[j], z, S)
            np.testing.assert_allclose(Xn[j], xo, rtol=1e-10, atol=1e-8)
            np.testing.assert_allclose(Pn[j], Po, rtol=1e-9, atol=1e-9 * np.abs(Po).max())
            y = z - X[j][:2]
            q = float(y @ np.linalg.solve(S, y))
            assert m2[j] == pytest.approx(q, rel=1e-10)
            assert ll[j] == pytest.approx(-0.5 * q - 0.5 * math.log(np.linalg.det(S)) - math.log(2 * math.pi),
                                          rel=1e-10)


def test_imm_update_leaves_a_model_with_a_singular_innovation_alone_and_repairs_lost_definiteness():
    X = np.array([[100.0, 0.0, 0.0, 0.0], [100.0, 0.0, 0.0, 0.0]])
    P = np.zeros((2, 4, 4))
    P[1] = np.diag([100.0, 100.0, 1.0, 1.0])
    z, R = np.array([110.0, 5.0]), np.zeros((2, 2))
    Xn, Pn, m2, ll, rep = update_k(X, P, z, R)
    np.testing.assert_array_equal(Xn[0], X[0])          # S = 0: no likelihood, no update
    np.testing.assert_array_equal(Pn[0], P[0])
    assert m2[0] == math.inf and ll[0] == -math.inf
    assert math.isfinite(ll[1]) and rep == 1            # R = 0 makes P[:2, :2] exactly 0: repaired
    assert kernels.cholesky(Pn[1])[1]
    np.testing.assert_allclose(Xn[1][:2], z)


SCRIPT = r"""
import json, sys
import numpy as np
from filters import imm, kernels
from filters.config import filter_preset
rng = np.random.default_rng(11)
out = []
for cfg in (filter_preset("imm"), filter_preset("seed")):
    prm = imm.packed(cfg)
    for k in range(300):
        X = rng.normal(size=(2, 4)) * 1000
        A = rng.normal(size=(2, 4, 4))
        P = np.einsum("jab,jcb->jac", A, A) * 500 + np.eye(4)
        if k % 7 == 0:
            P[0, 1, 1] = -3.0                            # indefinite: the repair path
        mu = rng.dirichlet([1.0, 1.0])
        Pi = imm._transitions(1 / 30, cfg, 300.0)
        odo = rng.normal(size=3) * (k % 2)
        dh = rng.normal(size=2) * 0.1 * (k % 3 == 0)
        Xn, Pn, c = np.empty((2, 4)), np.empty((2, 4, 4)), np.empty(2)
        rep = kernels.imm_predict(X, P, *mu.tolist(), Pi, 0.02 + 0.001 * k, 10.0 * (k % 4), *odo.tolist(), *dh.tolist(),
                                  prm, Xn, Pn, c)
        Xu, Pu, fit = np.empty((2, 4)), np.empty((2, 4, 4)), np.empty(4)
        rep2 = kernels.imm_update(Xn, Pn, rng.normal(size=2) * 1000, np.eye(2) * 80.0, Xu, Pu, fit)
        res = (Xn, Pn, c, rep, Xu, Pu, fit, rep2)
        out.append([np.asarray(a, dtype=float).tobytes().hex() for a in res])
print(json.dumps([kernels.BACKEND, out]))
"""


def _run(mode: str):
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OFFNAO_JIT": mode}
    env.pop("MUTANT_UNDER_TEST", None)
    p = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert p.returncode == 0, p.stderr[-2000:]
    return json.loads(p.stdout)


@pytest.mark.skipif("MUTANT_UNDER_TEST" in os.environ, reason="compares compiled code with the original source")
def test_compiled_and_uncompiled_kernels_agree_bit_for_bit():
    """One implementation: numba must not change a bit (no fast-math, no reassociation), ahead
    of time or by the JIT, so OFFNAO_JIT=0, and mutation testing, run exactly what a replay runs."""
    ahead, on, off = _run("1"), _run("jit"), _run("0")
    assert (ahead[0], on[0], off[0]) == ("aot" if shutil.which("cc") else "jit", "jit", "python")
    assert len(on[1]) == 600
    assert on[1] == off[1]
    assert ahead[1] == on[1]


def test_signals_that_arrive_while_the_kernels_load_are_handled_after_it():
    """LLVM calls back into Python while numba loads or compiles, and ctypes drops what a
    callback raises: a SIGTERM there was lost (the command finished with exit 0). Held, it is
    handed to its own handler when the block ends."""
    import signal

    class Stop(Exception):
        pass

    def stop(signum, _frame):
        raise Stop(signum)

    before = signal.signal(signal.SIGTERM, stop)
    try:
        ran = []
        with pytest.raises(Stop):
            with jit.signals_held():
                os.kill(os.getpid(), signal.SIGTERM)
                ran.append("after the signal")            # the block is not cut short
        assert ran == ["after the signal"]
        assert signal.getsignal(signal.SIGTERM) is stop     # the handler is put back
        with jit.signals_held():                            # nothing arrived: nothing raised
            pass
    finally:
        signal.signal(signal.SIGTERM, before)


def test_compile_in_loads_the_kernels_with_signals_held(monkeypatch):
    import contextlib

    entered = []

    @contextlib.contextmanager
    def recorded():
        entered.append(1)
        yield

    monkeypatch.delenv("OFFNAO_JIT", raising=False)
    monkeypatch.delenv("MUTANT_UNDER_TEST", raising=False)
    monkeypatch.setattr(jit, "signals_held", recorded)

    def f(x):
        return x

    ns = {"f": f}
    assert jit.compile_in(ns, ["f"]) is True and entered == [1]
    assert ns["f"](3) == 3 and ns["f"].py_func is f
