"""The IMM's arithmetic as scalar loops over small arrays, compiled by ``filters.jit`` (ours).

Why: on 4x4 and 2x2 matrices numpy spends its time in call overhead, not arithmetic. The
IMM's tick was 270 us, nearly all of it numpy calls (docs/performance.md, "Third pass"); the
same arithmetic as loops, compiled once by numba, is a few microseconds. These functions are
plain Python as well: ``OFFNAO_JIT=0`` (and mutation testing, which rewrites them) runs them
uncompiled, with the same results (tests/test_kernels.py checks both, bit for bit).

One tick of ``filters.imm`` is two calls:

* ``imm_predict``: the Markov mixing, then each model's time update through odometry
  (§3.2.3) and head motion (§3.2.4): the moving model by the unscented transform of the
  rolling model (§3.1, ``filters.models.fx_moving``), the stationary one by holding its position;
* ``imm_update``: each model's innovation fit (squared Mahalanobis distance, log-likelihood)
  and its linear Kalman update for ``h(x) = (x, y)``.

Cholesky factorisation and the eigenvalue repair of a covariance that lost definiteness
(``repair_psd``: eigenvalues clipped at ``max(1e-12 max|l|, 1e-9)``, as ``filters.ukf``) are
written out too: numba's ``np.linalg`` would need SciPy. A covariance that cannot be factored
even after the repair (NaN) gives a NaN result, which ``imm_step`` refuses (it keeps the last
sound state), instead of raising.

``prm`` packs the configuration (``filters.imm.packed``): q_acc, q_stat, odo_trans_frac,
odo_turn_frac, head_pitch_gain, head_yaw_gain, friction, decel, the kick variance, the UKF's
n + lambda, then its 9 mean weights and its 9 covariance weights (one argument, not three: each
argument of a compiled call costs about 0.3 us to pass).
"""

from __future__ import annotations

import math

import numpy as np

from filters import jit

LOG_2PI = math.log(2.0 * math.pi)
Q_ACC, Q_STAT, ODO_TRANS, ODO_TURN, HEAD_PITCH, HEAD_YAW, FRICTION, DECEL, KICK_VAR, UKF_C = range(10)
WM, WC = 10, 19
N_PRM = 28


def cholesky(A):
    """Lower factor L of the symmetric matrix A (its lower triangle is read) and whether A is
    positive definite; L is incomplete when it is not."""
    n = A.shape[0]
    L = np.zeros((n, n))
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:                       # not positive definite, or NaN
            return L, False
        d = math.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, n):
            t = A[i, j]
            for k in range(j):
                t -= L[i, k] * L[j, k]
            L[i, j] = t / d
    return L, True


def sym_eig(S):
    """Eigenvalues and eigenvectors (columns) of the symmetric matrix S, by cyclic Jacobi
    rotations (a 4x4 converges in a handful of sweeps)."""
    n = S.shape[0]
    A = S.copy()
    V = np.eye(n)
    for _sweep in range(60):
        off, scale = 0.0, 0.0
        for p in range(n):
            scale += A[p, p] * A[p, p]
            for q in range(p + 1, n):
                off += A[p, q] * A[p, q]
        if not off > 1e-36 * scale:           # diagonal to working precision (or NaN: give up)
            break
        for p in range(n - 1):
            for q in range(p + 1, n):
                apq = A[p, q]
                if apq == 0.0:
                    continue
                theta = (A[q, q] - A[p, p]) / (2.0 * apq)
                t = 1.0 / (abs(theta) + math.sqrt(theta * theta + 1.0))
                if theta < 0.0:
                    t = -t
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for k in range(n):            # A <- A J, then J^T A, J the rotation in (p, q)
                    akp, akq = A[k, p], A[k, q]
                    A[k, p] = c * akp - s * akq
                    A[k, q] = s * akp + c * akq
                for k in range(n):
                    apk, aqk = A[p, k], A[q, k]
                    A[p, k] = c * apk - s * aqk
                    A[q, k] = s * apk + c * aqk
                for k in range(n):
                    vkp, vkq = V[k, p], V[k, q]
                    V[k, p] = c * vkp - s * vkq
                    V[k, q] = s * vkp + c * vkq
    lam = np.empty(n)
    for i in range(n):
        lam[i] = A[i, i]
    return lam, V


def repair_psd(P):
    """The symmetric part of P with its eigenvalues clipped at max(1e-12 max|l|, 1e-9)."""
    n = P.shape[0]
    S = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            S[i, j] = 0.5 * (P[i, j] + P[j, i])
    lam, V = sym_eig(S)
    top = 0.0
    for i in range(n):
        top = max(top, abs(lam[i]))
    floor = max(1e-12 * top, 1e-9)
    R = np.zeros((n, n))
    for i in range(n):
        for j in range(i + 1):
            t = 0.0
            for k in range(n):
                t += V[i, k] * max(lam[k], floor) * V[j, k]
            R[i, j] = t
            R[j, i] = t
    return R


def _symmetrise(P):
    n = P.shape[0]
    for i in range(n):
        for j in range(i):
            m = 0.5 * (P[i, j] + P[j, i])
            P[i, j] = m
            P[j, i] = m


def mix(X, P, mu, Pi):
    """Each model's mixed starting point and the predicted probabilities c:
    c_j = sum_i Pi_ij mu_i, W_ij = Pi_ij mu_i / c_j (the identity column where c_j = 0),
    m_j = sum_i W_ij x_i, P0_j = sum_i W_ij (P_i + (x_i - m_j)(x_i - m_j)^T)."""
    c = np.zeros(2)
    W = np.zeros((2, 2))
    for j in range(2):
        c[j] = Pi[0, j] * mu[0] + Pi[1, j] * mu[1]
        for i in range(2):
            if c[j] > 0.0:
                W[i, j] = Pi[i, j] * mu[i] / c[j]
            else:
                W[i, j] = 1.0 if i == j else 0.0
    M = np.zeros((2, 4))
    S = np.zeros((2, 4, 4))
    for j in range(2):
        for d in range(4):
            M[j, d] = W[0, j] * X[0, d] + W[1, j] * X[1, d]
        for i in range(2):
            w = W[i, j]
            for a in range(4):
                da = X[i, a] - M[j, a]
                for b in range(4):
                    S[j, a, b] += w * (P[i, a, b] + da * (X[i, b] - M[j, b]))
        _symmetrise(S[j])
    return M, S, c


def _odometry(x, P, Q, fwd, left, turn, prm):
    """§3.2.3 in place: x and P into the new robot frame (translate by (-fwd, -left), rotate by
    -turn), and the odometry noise (translation sd odo_trans * |(fwd, left)|, turn sd
    odo_turn * |turn| through the rotation's Jacobian) added to Q."""
    c, s = math.cos(turn), math.sin(turn)
    px, py = x[0] - fwd, x[1] - left
    nx, ny = c * px + s * py, -s * px + c * py
    vx, vy = c * x[2] + s * x[3], -s * x[2] + c * x[3]
    x[0], x[1], x[2], x[3] = nx, ny, vx, vy
    st = prm[ODO_TRANS] * math.sqrt(fwd * fwd + left * left)      # (not math.hypot, nor **: _head)
    st2 = st * st
    sth = prm[ODO_TURN] * abs(turn)
    J = np.array([ny * sth, -nx * sth, vy * sth, -vx * sth])
    for a in range(4):
        for b in range(4):
            Q[a, b] += J[a] * J[b]
    Q[0, 0] += st2
    Q[1, 1] += st2
    T = np.array([[c, s, 0.0, 0.0], [-s, c, 0.0, 0.0], [0.0, 0.0, c, s], [0.0, 0.0, -s, c]])
    TP = np.zeros((4, 4))
    for a in range(4):
        for b in range(4):
            for k in range(4):
                TP[a, b] += T[a, k] * P[k, b]
    for a in range(4):
        for b in range(4):
            t = 0.0
            for k in range(4):
                t += TP[a, k] * T[b, k]
            P[a, b] = t
    _symmetrise(P)


def _head(Q, px, py, dyaw, dpitch, prm):
    """§3.2.4 in place: the head's motion as a polar position covariance at (px, py), into Q."""
    # Compiled and uncompiled kernels must agree bit for bit, so no math.hypot (CPython's and
    # numba's, the C library's, differ in the last bit for about 1 in 200 arguments) and no
    # x ** n for an integer n (numba multiplies, CPython calls pow: 1 in 4 of dt ** 3 differ)
    d = math.sqrt(px * px + py * py)
    if not d > 0.0:
        return
    h = math.atan2(py, px)
    sd, sh = prm[HEAD_PITCH] * abs(dpitch) * d, prm[HEAD_YAW] * abs(dyaw)
    c, s = math.cos(h), math.sin(h)
    a, b = sd * sd, (d * sh) * (d * sh)
    Q[0, 0] += a * c * c + b * s * s
    Q[0, 1] += (a - b) * c * s
    Q[1, 0] += (a - b) * c * s
    Q[1, 1] += a * s * s + b * c * c


def _roll(p, dt, friction, decel):
    """filters.models.fx_moving for one point (x, y, vx, vy), in place."""
    vx, vy = p[2], p[3]
    if decel > 0.0:
        speed = math.sqrt(vx * vx + vy * vy)
        inv = 1.0 / max(speed, 1e-12)
        t = min(dt, speed / decel)
        f = t - 0.5 * decel * t * t * inv
        p[0] += vx * f
        p[1] += vy * f
        g = max(0.0, 1.0 - decel * dt * inv)
        vx, vy = vx * g, vy * g
    else:
        p[0] += vx * dt
        p[1] += vy * dt
    if friction != 1.0:
        k = friction ** dt
        vx, vy = vx * k, vy * k
    p[2], p[3] = vx, vy


def ukf_predict(x, P, Q, dt, prm):
    """The unscented time update of the rolling model: sigma points x +- columns of
    chol((n + lambda) P), each rolled for dt, their weighted mean and covariance plus Q.
    Returns (x, P, repairs): 1 repair when (n + lambda) P had to be made positive definite."""
    A = prm[UKF_C] * P
    L, ok = cholesky(A)
    repairs = 0
    if not ok:
        L, ok = cholesky(repair_psd(A))
        repairs = 1
    if not ok:                                # NaN: the caller keeps its last sound state
        return np.full(4, np.nan), np.full((4, 4), np.nan), repairs
    sig = np.empty((9, 4))
    for d in range(4):
        sig[0, d] = x[d]
        for k in range(4):
            sig[1 + k, d] = x[d] + L[d, k]
            sig[5 + k, d] = x[d] - L[d, k]
    for i in range(9):
        _roll(sig[i], dt, prm[FRICTION], prm[DECEL])
    m = np.zeros(4)
    for i in range(9):
        for d in range(4):
            m[d] += prm[WM + i] * sig[i, d]
    Pn = Q.copy()
    for i in range(9):
        for a in range(4):
            da = sig[i, a] - m[a]
            for b in range(4):
                Pn[a, b] += prm[WC + i] * da * (sig[i, b] - m[b])
    _symmetrise(Pn)
    return m, Pn, repairs


def imm_predict(X, P, mu_moving, mu_stationary, Pi, dt, extra, fwd, left, turn, dyaw, dpitch, prm, Xn, Pn, c):
    """One IMM time update: mixing by the chain Pi of the mode probabilities (mu_moving,
    mu_stationary), then each model through odometry (fwd, left, turn; all 0: none) and head
    motion (dyaw, dpitch; both 0: none), plus ``extra`` mm^2 of position noise (an unstable
    stance). Writes the predicted X, P and the predicted mode probabilities into Xn (2, 4),
    Pn (2, 4, 4), c (2,); returns the number of repairs r, or -1 - r when the prediction is
    not finite (NaN or infinite).

    (Outputs are written, not returned: a compiled function that returns arrays runs Python
    code to box each one, about 1 us, and a signal arriving there surfaces as a SystemError
    instead of KeyboardInterrupt. The probabilities and motions are numbers, not arrays: the
    caller built three small arrays a tick for them, ~1.5 us; docs/performance.md, "Ninth
    pass".)"""
    mu = np.empty(2)
    mu[0], mu[1] = mu_moving, mu_stationary
    X0, P0, c0 = mix(X, P, mu, Pi)
    c[0], c[1] = c0[0], c0[1]
    has_odo = fwd != 0.0 or left != 0.0 or turn != 0.0
    has_head = dyaw != 0.0 or dpitch != 0.0
    Xn[:, :] = 0.0
    Pn[:, :, :] = 0.0
    repairs = 0
    for j in range(2):
        x, Pj = X0[j], P0[j]
        Q = np.zeros((4, 4))
        if j == 0:                            # white-noise acceleration
            q = prm[Q_ACC]
            a, b, cc = q * (dt * dt * dt) / 3.0, q * dt * dt / 2.0, q * dt
            Q[0, 0] = Q[1, 1] = a
            Q[0, 2] = Q[2, 0] = Q[1, 3] = Q[3, 1] = b
            Q[2, 2] = Q[3, 3] = cc
            Q[0, 0] += extra
            Q[1, 1] += extra
        else:                                 # a position random walk
            Q[0, 0] = Q[1, 1] = prm[Q_STAT] * dt + extra
        if has_odo:
            _odometry(x, Pj, Q, fwd, left, turn, prm)
        if has_head:
            _head(Q, x[0], x[1], dyaw, dpitch, prm)
        if j == 0:
            xm, Pm, rep = ukf_predict(x, Pj, Q, dt, prm)
            Xn[0, :] = xm
            Pn[0] = Pm
            repairs += rep
        else:                                 # position holds, velocity 0, its kick covariance kept
            Xn[1, 0], Xn[1, 1] = x[0], x[1]
            for a in range(2):
                for b in range(2):
                    Pn[1, a, b] = Pj[a, b] + Q[a, b]
            Pn[1, 2, 2] = Pn[1, 3, 3] = prm[KICK_VAR]
    total = 0.0
    for j in range(2):
        for a in range(4):
            total += Xn[j, a]
            for b in range(4):
                total += Pn[j, a, b]
    return repairs if math.isfinite(total) else -1 - repairs


def imm_update(X, P, z, R, Xn, Pn, fit):
    """Each model's fit to the detection z (noise R) and its Kalman update for h(x) = (x, y).

    Writes the updated X and P into Xn and Pn, and into ``fit`` (4,): m2_0, m2_1, the squared
    Mahalanobis distances of the innovations under S_j = P_j[:2, :2] + R, then loglik_0,
    loglik_1 = log N(y; 0, S_j) (inf and -inf when S_j is not positive definite: that model is
    then left as it was). Returns the number of updated covariances that lost definiteness and
    were repaired."""
    Xn[:, :] = X
    Pn[:, :, :] = P
    m2 = fit[0:2]
    ll = fit[2:4]
    m2[:] = np.inf
    ll[:] = -np.inf
    repairs = 0
    for j in range(2):
        a, b, d = P[j, 0, 0] + R[0, 0], P[j, 0, 1] + R[0, 1], P[j, 1, 1] + R[1, 1]
        y0, y1 = z[0] - X[j, 0], z[1] - X[j, 1]
        det = a * d - b * b
        if not det > 0.0:
            continue
        q = (d * y0 * y0 - 2.0 * b * y0 * y1 + a * y1 * y1) / det
        if math.isfinite(q):
            m2[j] = q
            ll[j] = -0.5 * (q + math.log(det)) - LOG_2PI
        s00, s01, s11 = d / det, -b / det, a / det
        K = np.empty((4, 2))
        for r in range(4):
            K[r, 0] = P[j, r, 0] * s00 + P[j, r, 1] * s01
            K[r, 1] = P[j, r, 0] * s01 + P[j, r, 1] * s11
        for r in range(4):
            Xn[j, r] = X[j, r] + K[r, 0] * y0 + K[r, 1] * y1
            for k in range(4):
                Pn[j, r, k] = P[j, r, k] - (K[r, 0] * P[j, k, 0] + K[r, 1] * P[j, k, 1])
        _symmetrise(Pn[j])
        _, ok = cholesky(Pn[j])
        if not ok:
            Pn[j] = repair_psd(Pn[j])
            repairs += 1
    return repairs


KERNELS = ["cholesky", "sym_eig", "repair_psd", "_symmetrise", "mix", "_odometry", "_head", "_roll", "ukf_predict",
           "imm_predict", "imm_update"]
SIGNATURES = {
    "imm_predict": ("ro2", "ro3", "f8", "f8", "ro2", "f8", "f8", "f8", "f8", "f8", "f8", "f8", "ro1", "rw2", "rw3", "rw1"),
    "imm_update": ("ro2", "ro3", "ro1", "ro2", "rw2", "rw3", "rw1"),
    "mix": ("ro2", "ro3", "ro1", "ro2"),          # the filterpy baseline's mixing (offnao/bench)
}
RETURNS = {"mix": ("rw2", "rw3", "rw1")}          # the others return an integer
BACKEND = "python"       # compile_in sets it: "aot" (filters.aot), "jit" or "python" (OFFNAO_JIT=0)
UNCHECKED: dict = {}     # compile_in sets it: the entry points, unchecked (filters.imm's calls)
COMPILED = jit.compile_in(globals(), KERNELS, SIGNATURES, RETURNS)
