"""filters.imm: the IMM's equations in closed form, and its behaviour as a step."""

from __future__ import annotations

import dataclasses
import math

import msgspec
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from filters import imm, kernels
from filters.ball import ball_step, observation
from filters.config import filter_preset
from replay.core import records as r
from replay.core.tick import Tick

IMM = filter_preset("imm")
FRAME = 33_333_333


def tick(i, d=None, h=None, stance=None, game=None):
    v = r.VisionBall(frame=i, seen=d is not None, distance_mm=d, heading_rad=h)
    motion = r.MotionState(stance=stance) if stance else None
    g = r.GameState(state=game) if game else None
    return Tick(robot=1, frame=i, time_ns=i * FRAME, vision=v, motion=motion, game=g)


def run(ticks, cfg=IMM):
    s, out = None, []
    for t in ticks:
        s, e = ball_step(s, t, cfg)
        out.append((s, e))
    return out


def test_imm_preset_is_the_physical_config_with_the_imm_model():
    phys = filter_preset("physical")
    assert IMM.model == "imm" and phys.model == "dual" and filter_preset("seed").model == "dual"
    same = {f.name for f in dataclasses.fields(phys)} - {"model", "preset"}
    assert all(getattr(IMM, k) == getattr(phys, k) for k in same)


def test_transitions_are_an_exact_continuous_time_chain():
    cfg = IMM
    for speed in (0.0, 1000.0):
        P1 = imm._transitions(1 / 30, cfg, speed)
        P2 = imm._transitions(2 / 30, cfg, speed)
        np.testing.assert_allclose(P1 @ P1, P2, rtol=0, atol=1e-15)   # a dropped frame changes nothing
        np.testing.assert_allclose(P1.sum(axis=1), [1.0, 1.0], atol=1e-15)
    # rolled out (under stopped_mm_s): stops at the fast rate; rolling: the slow one
    slow, fast = imm._transitions(0.1, cfg, 1000.0), imm._transitions(0.1, cfg, 10.0)
    a, b = cfg.imm_stop_rate_per_s, cfg.imm_kick_rate_per_s
    e = math.exp(-(a + b) * 0.1)
    assert slow[0, 1] == pytest.approx(a / (a + b) * (1 - e), rel=1e-12)
    assert fast[0, 1] > slow[0, 1] * 10
    own = imm._transitions(0.1, cfg, 0.0, own_kick=True)
    assert own[1, 0] > imm._transitions(0.1, cfg, 0.0)[1, 0] * 10


def test_mixing_in_closed_form():
    x = (np.array([100.0, 0.0, 500.0, 0.0]), np.array([120.0, 10.0, 0.0, 0.0]))
    P = (np.diag([100.0, 100.0, 1e4, 1e4]), np.diag([50.0, 50.0, 4e6, 4e6]))
    mu = (0.3, 0.7)
    Pi = np.array([[0.9, 0.1], [0.05, 0.95]])
    x0, P0, c = kernels.mix(np.array(x), np.array(P), np.array(mu), Pi)
    c_ = [0.3 * 0.9 + 0.7 * 0.05, 0.3 * 0.1 + 0.7 * 0.95]
    np.testing.assert_allclose(c, c_, rtol=1e-14)
    for j in range(2):
        w = [Pi[0, j] * 0.3 / c_[j], Pi[1, j] * 0.7 / c_[j]]
        m = w[0] * x[0] + w[1] * x[1]
        np.testing.assert_allclose(x0[j], m, rtol=1e-14)
        S = sum(w[i] * (P[i] + np.outer(x[i] - m, x[i] - m)) for i in range(2))
        np.testing.assert_allclose(P0[j], S, rtol=1e-12)


def test_unseen_mode_probability_follows_the_chain_alone():
    outs = run([tick(i, 1500.0, 0.3) for i in range(30)] + [tick(i) for i in range(30, 60)])
    for k in range(31, 60):
        prev, now = outs[k - 1][0], outs[k][0]
        speed = imm.rolling_speed(msgspec.structs.replace(prev, unseen_s=prev.unseen_s + 1 / 30 * FRAME * 30e-9), IMM)
        Pi = imm._transitions(FRAME * 1e-9, IMM, speed)
        expect = np.asarray(prev.mu) @ Pi
        np.testing.assert_allclose(now.mu, expect, rtol=1e-12)
    # and the estimate says so: the probability, and the more probable model as the mode
    for _, e in outs:
        assert e.mode == ("moving" if e.mode_probability > 0.5 else "stationary")


def test_detection_reweights_by_the_innovation_likelihoods():
    prev = run([tick(i, 1500.0, 0.3) for i in range(9)])[-1][0]
    t = tick(9, 1520.0, 0.31)
    z, R = observation(t.vision, 0.0, IMM)
    Pi = imm._transitions(FRAME * 1e-9, IMM, imm.rolling_speed(msgspec.structs.replace(prev, unseen_s=FRAME * 1e-9),
                                                                 IMM))
    from filters.models import tick_inputs
    inp = tick_inputs(t, prev.time_ns, prev.odometry, prev.head, IMM)
    xp, Pp, c, _, finite = imm.predict(prev.x, prev.P, prev.mu, Pi, inp, IMM)
    assert finite
    lik = []
    for j in range(2):
        S = Pp[j][:2, :2] + R
        y = z - xp[j][:2]
        lik.append(math.exp(-0.5 * float(y @ np.linalg.solve(S, y))) / (2 * math.pi * math.sqrt(np.linalg.det(S))))
    post = np.array([c[0] * lik[0], c[1] * lik[1]])
    np.testing.assert_allclose(ball_step(prev, t, IMM)[0].mu, post / post.sum(), rtol=1e-9)


def test_stationary_model_holds_position_with_its_kick_covariance():
    s, _ = run([tick(i, 1500.0, 0.0) for i in range(10)])[-1]
    xs, Ps = s.x[imm.STATIONARY], s.P[imm.STATIONARY]
    assert xs[2:].tolist() == [0.0, 0.0]
    assert Ps[2, 2] == Ps[3, 3] == IMM.imm_kick_sd_mm_s ** 2
    assert Ps[0, 2] == Ps[1, 3] == 0.0


def test_game_state_change_relocates_at_the_first_detection():
    """The referee places the ball: after a change of game state the first detection
    outside every gate re-initialises at once."""
    ticks = [tick(i, 1500.0, 0.0, game="playing") for i in range(20)]
    ticks += [tick(i, game="ready") for i in range(20, 40)]
    ticks += [tick(40, 3000.0, -1.0, game="set")]
    e = run(ticks)[-1][1]
    assert e.seen and math.hypot(e.x_mm - 3000 * math.cos(-1.0), e.y_mm - 3000 * math.sin(-1.0)) < 1.0
    # without a game-state change the same detection is held as an outlier first
    ticks = [tick(i, 1500.0, 0.0, game="playing") for i in range(20)] + [tick(i) for i in range(20, 40)]
    ticks += [tick(40, 3000.0, -1.0)]
    assert not run(ticks)[-1][1].seen


def test_far_false_positive_after_a_long_unseen_stretch_needs_a_second_detection():
    """imm_clutter_per_m2: the covariance grown while the robot lay fallen for 3 s (position
    sd ~900 mm) cannot swallow one detection 3.4 m away (more likely one of the simulator's
    false positives than the ball: beyond ~3.5 sd); two agreeing ones re-initialise. A chi-square
    gate alone (no clutter) takes it at once."""
    ticks = [tick(i, 4000.0, 0.0) for i in range(20)] + [tick(i, stance="fallen") for i in range(20, 110)]
    ticks += [tick(110, 600.0, 0.3), tick(111, 600.0, 0.3)]
    outs = run(ticks)
    assert outs[109][0].P[imm.STATIONARY][0, 0] > 800.0 ** 2                     # grown while fallen
    assert not outs[110][1].seen and outs[110][0].outliers == 1
    assert outs[111][1].seen and abs(outs[111][1].x_mm - 600 * math.cos(0.3)) < 1.0
    no_clutter = run(ticks, dataclasses.replace(IMM, imm_clutter_per_m2=1e-12))
    assert no_clutter[110][1].seen
    # near the ball, a detection is taken at once whatever the spread
    near = run(ticks[:110] + [tick(110, 3500.0, 0.05)])
    assert near[-1][1].seen


def test_non_finite_and_implausible_detections_are_rejected():
    outs = run([tick(i, 1500.0, 0.0) for i in range(5)] + [tick(5, float("nan"), 0.0), tick(6, -5.0, 0.0)])
    assert outs[-1][0].rejected == 2 and outs[-1][1].x_mm == pytest.approx(outs[4][1].x_mm, abs=1.0)


def test_deterministic_and_checkpointable():
    rng = np.random.default_rng(3)
    ticks = [tick(i, 1500.0 + 30 * rng.standard_normal(), 0.2 + 0.01 * rng.standard_normal()) if i % 7 else tick(i)
             for i in range(60)]
    a = [e for _, e in run(ticks)]
    b_ = [e for _, e in run(ticks)]
    assert a == b_
    mid = run(ticks[:30])[-1][0]
    s, rest = mid, []
    for t in ticks[30:]:
        s, e = ball_step(s, t, IMM)
        rest.append(e)
    assert rest == a[30:]


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.booleans(), st.floats(100.0, 8000.0), st.floats(-3.1, 3.1),
                          st.sampled_from([None, "walk", "fallen", "kick"])), min_size=1, max_size=40))
def test_property_covariances_stay_symmetric_positive_definite(steps):
    s = None
    for i, (seen, d, h, stance) in enumerate(steps):
        s, e = ball_step(s, tick(i, d if seen else None, h if seen else None, stance=stance), IMM)
        assert 0.0 <= e.mode_probability <= 1.0
        if s.x is not None:
            for P in s.P:
                assert np.array_equal(P, P.T)
                np.linalg.cholesky(P)
            assert math.isclose(sum(s.mu), 1.0, rel_tol=1e-12)


def test_an_improbable_wide_model_cannot_catch_a_false_positive():
    """A still ball unseen for 3 s: the moving model (probability ~5 %) has grown wider than
    the stationary one. The gate weighs the models by their probability, so a detection
    1.1 m to the side is an outlier, where the moving model alone would have taken it as a
    ball that rolled there."""
    ticks = [tick(i, 2000.0, 0.0) for i in range(30)] + [tick(i) for i in range(30, 120)]
    ticks += [tick(120, 2000.0, 0.56)]
    outs = run(ticks)
    s = outs[119][0]
    assert s.mu[imm.MOVING] < 0.1 and s.P[imm.MOVING][0, 0] > 1.5 * s.P[imm.STATIONARY][0, 0]
    assert not outs[120][1].seen and outs[120][0].outliers == 1
    z, R = observation(ticks[120].vision, 0.0, IMM)
    _, _, fits, _ = imm.update(s.x, s.P, z, R)
    assert fits[imm.MOVING][0] <= IMM.gate_chi2                      # inside the moving model's chi-square gate
    assert imm._weigh(fits, (1.0, 0.0), IMM)[0]                         # the moving model alone would take it
    assert not imm._weigh(fits, (0.0, 1.0), IMM)[0]


def test_a_mode_probability_that_is_nan_puts_a_detection_outside_the_gate():
    """The gate takes a detection only when the ball's density is known to exceed the false
    positives': a NaN (a hand-made state, a broken checkpoint) is not such evidence, and mu
    is left as it was rather than made NaN."""
    fits = [(1.0, -10.0), (1.0, -12.0)]
    inside, mu = imm._weigh(fits, (0.5, math.nan), IMM)
    assert not inside and mu[0] == 0.5 and math.isnan(mu[1])
    inside, mu = imm._weigh(fits, (0.5, 0.5), IMM)
    assert inside and mu[0] > 0.5 and math.isclose(mu[0] + mu[1], 1.0)
    assert imm._weigh([(1.0, math.nan), (1.0, -12.0)], (0.5, 0.5), IMM)[0] is False


def test_the_gate_takes_a_detection_within_either_model_and_at_its_edge():
    """``_weigh``'s chi-square part: a detection within ``gate_chi2`` of *either* model passes
    it (the moving model alone after a kick, the stationary alone for a still ball), and one
    exactly at ``gate_chi2`` is within it."""
    g, ll = IMM.gate_chi2, -10.0
    assert imm._weigh([(1.0, ll), (g * 50.0, ll)], (0.5, 0.5), IMM)[0]
    assert imm._weigh([(g * 50.0, ll), (1.0, ll)], (0.5, 0.5), IMM)[0]
    assert imm._weigh([(g, ll), (g * 50.0, ll)], (0.5, 0.5), IMM)[0]
    assert imm._weigh([(g * 50.0, ll), (g, ll)], (0.5, 0.5), IMM)[0]
    assert not imm._weigh([(g * 1.0001, ll), (g * 50.0, ll)], (0.5, 0.5), IMM)[0]


def test_the_clutter_test_weighs_the_mixture_density_and_keeps_its_edge():
    """The ball's log-density is log(sum_j mu_j N_j): with two equal models at mu (0.5, 0.5)
    that is log N + log(0.5 + 0.5) = log N; a log-density exactly at the false positives' is
    inside."""
    thr = math.log(IMM.imm_clutter_per_m2) + math.log(1e-6)
    # two equal models: log(0.5) + ll each, summed: ll. Just above and just below the line
    assert imm._weigh([(1.0, thr + 0.01), (1.0, thr + 0.01)], (0.5, 0.5), IMM)[0]
    assert not imm._weigh([(1.0, thr - 0.01), (1.0, thr - 0.01)], (0.5, 0.5), IMM)[0]
    # at the line exactly: the stationary model has no weight, so the density is the moving one's
    assert imm._weigh([(1.0, thr), (1.0, thr)], (1.0, 0.0), IMM)[0]
