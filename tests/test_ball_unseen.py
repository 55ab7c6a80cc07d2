"""Issue 12, deliverable 1: being unseen is not evidence of stopping.

The same scenarios run through the ``physical`` (dual, w rule with the unseen hold and the
two-point re-initialisation) and ``imm`` presets; ``seed`` keeps the report's behaviour, whose
weakness the first test pins down.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from filters.ball import ball_step
from filters.config import filter_preset
from replay.core import records as r
from replay.core.tick import Tick

FRAME = 33_333_333
DT = FRAME * 1e-9
OURS = ("physical", "imm")


def roll(x, y, vx, vy, n, decel=400.0):
    """Truth (n, 4) of a ball rolling with the simulator's linear deceleration."""
    out = np.zeros((n, 4))
    for i in range(n):
        out[i] = (x, y, vx, vy)
        s = math.hypot(vx, vy)
        if s > 0.0:
            f = max(0.0, s - decel * DT) / s
            x, y = x + 0.5 * (vx + vx * f) * DT, y + 0.5 * (vy + vy * f) * DT
            vx, vy = vx * f, vy * f
    return out


def ticks_of(truth, seen, seed=0, sd_frac=0.02, start=0):
    """Detections of the truth (polar noise, seeded) where ``seen(i)``."""
    rng = np.random.default_rng(seed)
    out = []
    for i, (x, y, _, _) in enumerate(truth):
        nd, nh = rng.standard_normal(2)
        k = start + i
        if seen(i):
            d = math.hypot(x, y)
            v = r.VisionBall(frame=k, seen=True, distance_mm=d * (1 + sd_frac * nd),
                             heading_rad=math.atan2(y, x) + 0.01 * nh)
        else:
            v = r.VisionBall(frame=k, seen=False)
        out.append(Tick(robot=1, frame=k, time_ns=k * FRAME, vision=v))
    return out


def run(ticks, preset):
    cfg = filter_preset(preset) if isinstance(preset, str) else preset
    st, outs = None, []
    for t in ticks:
        st, e = ball_step(st, t, cfg)
        outs.append(e)
    return outs


def err(e, truth_row):
    return math.hypot(e.x_mm - truth_row[0], e.y_mm - truth_row[1])


# the failure: a rolling ball, seen for 1.5 s, then unseen for 1 s, by when it rolls at
# ~430 mm/s (the simulator's deceleration, 400 mm/s^2)
ROLLING = roll(1200.0, -900.0, 0.0, 1400.0, 120)
SEEN_THEN_LOST = (lambda i: i < 45 or i >= 75)


def test_the_w_rule_alone_decays_while_unseen():
    """The report's w rule at our threshold (physical without the unseen hold): while
    unseen, Sigma grows, w falls and the mode drops to stationary: the estimate freezes where
    the ball was last seen (the issue's 500-700 mm)."""
    cfg = dataclasses.replace(filter_preset("physical"), unseen_hold=False, reinit_velocity=False)
    outs = run(ticks_of(ROLLING, SEEN_THEN_LOST), cfg)
    assert outs[44].mode == "moving"
    assert any(e.mode == "stationary" for e in outs[45:75])
    assert err(outs[74], ROLLING[74]) > 300.0


@pytest.mark.parametrize("preset", OURS)
def test_rolling_ball_unseen_stays_moving_and_is_tracked(preset):
    outs = run(ticks_of(ROLLING, SEEN_THEN_LOST), preset)
    assert 380.0 < math.hypot(*ROLLING[74, 2:]) < 480.0              # the issue's ~430 mm/s ball
    assert outs[44].mode == "moving"
    assert all(e.mode == "moving" for e in outs[45:75])              # unseen is not stopped
    assert err(outs[74], ROLLING[74]) < 200.0                        # predicted, not frozen
    # seen again: moving at once, and on the ball, not lagging 150-250 mm behind it
    assert outs[75].mode == "moving"
    assert max(err(outs[i], ROLLING[i]) for i in range(75, 90)) < 100.0


@pytest.mark.parametrize("preset", OURS)
def test_unseen_ball_that_rolls_out_becomes_stationary_where_it_stopped(preset):
    """The one transition while unseen: the moving model's ball rolls out (under
    stopped_mm_s) and stops there."""
    truth = roll(1500.0, 0.0, 0.0, 1200.0, 150)                     # stops after 3 s
    outs = run(ticks_of(truth, lambda i: i < 20), preset)
    assert outs[19].mode == "moving"
    assert outs[-1].mode == "stationary"
    assert err(outs[-1], truth[-1]) < 250.0                          # where it stopped, not where last seen
    assert math.hypot(*(truth[19, :2] - truth[-1, :2])) > 300.0


@pytest.mark.parametrize("preset", OURS)
def test_ball_moved_by_hand_while_unseen_is_found_at_once(preset):
    still = np.tile([1500.0, 300.0, 0.0, 0.0], (40, 1))
    moved = np.tile([600.0, -1800.0, 0.0, 0.0], (20, 1))
    truth = np.vstack([still, moved])
    outs = run(ticks_of(truth, lambda i: i < 30 or i >= 40), preset)
    # found within the two agreeing detections that re-initialise, and stationary
    assert err(outs[41], truth[41]) < 100.0
    assert all(e.mode == "stationary" for e in outs[41:])


@pytest.mark.parametrize("preset", OURS)
def test_ball_passing_close_and_behind_is_found_again(preset):
    """A ball rolls past the robot's side (250 mm) and behind it; seen only in front of it."""
    truth = roll(1500.0, 250.0, -1500.0, 0.0, 75)
    in_front = [i for i in range(75) if truth[i, 0] > 300.0]
    behind = [i for i in range(75) if truth[i, 0] < -300.0 and math.hypot(*truth[i, :2]) < 3000.0]
    assert in_front and behind
    outs = run(ticks_of(truth, lambda i: truth[i, 0] > 300.0 or truth[i, 0] < -300.0), preset)
    first = behind[0]
    assert outs[first + 1].seen and err(outs[first + 1], truth[first + 1]) < 150.0
    assert outs[first + 3].mode == "moving"


@pytest.mark.parametrize("preset", OURS)
def test_kick_that_leaves_the_gate_is_moving_within_a_few_frames(preset):
    """Two-point re-initialisation: a still ball kicked at 2 m/s across the view."""
    still = np.tile([800.0, 0.0, 0.0, 0.0], (30, 1))
    kicked = roll(800.0, 0.0, 0.0, 2000.0, 30)
    truth = np.vstack([still, kicked])
    outs = run(ticks_of(truth, lambda i: True), preset)
    assert all(e.mode == "stationary" for e in outs[:30])
    moving_at = next(i for i in range(30, 60) if outs[i].mode == "moving")
    assert moving_at - 30 <= 3                                       # 100 ms at 30 Hz
    assert err(outs[40], truth[40]) < 100.0


@pytest.mark.parametrize("preset", OURS)
def test_still_ball_seen_throughout_is_never_moving(preset):
    for seed in range(5):
        truth = np.tile([1000.0 + 400 * seed, -200.0 * seed, 0.0, 0.0], (90, 1))
        outs = run(ticks_of(truth, lambda i: True, seed=seed), preset)
        assert all(e.mode == "stationary" for e in outs)


def _with(t, pose=None, game=None):
    return Tick(robot=t.robot, frame=t.frame, time_ns=t.time_ns, vision=t.vision, pose=pose,
                game=r.GameState(state=game) if game else None)


@pytest.mark.parametrize("preset", OURS)
def test_kick_off_puts_the_ball_on_the_centre_mark(preset):
    """After a goal the game enters "set": the referee has put the ball on the centre mark,
    so the estimate is there (through the pose) although the robot has not seen it since."""
    cov = [[400.0, 0.0, 0.0], [0.0, 400.0, 0.0], [0.0, 0.0, 0.0004]]
    pose = r.RobotPose(x_mm=-2900.0, y_mm=300.0, theta_rad=0.3, cov=cov)
    rolling = roll(1500.0, 200.0, 1500.0, 0.0, 30)                  # the ball rolls into their goal
    ticks = [_with(t, pose, "playing") for t in ticks_of(rolling, lambda i: i < 20)]
    ticks += [_with(t, pose, "set") for t in ticks_of(np.zeros((10, 4)), lambda i: False, start=30)]
    outs = run(ticks, preset)
    mark = (math.cos(-0.3) * 2900.0 - math.sin(-0.3) * -300.0, math.sin(-0.3) * 2900.0 + math.cos(-0.3) * -300.0)
    e = outs[30]
    assert e.mode == "stationary" and not e.seen
    assert math.hypot(e.x_mm - mark[0], e.y_mm - mark[1]) < 1e-6
    assert math.hypot(e.field_x_mm, e.field_y_mm) < 1e-6
    assert e.cov[0][0] > PLACEMENT_SD ** 2                             # the pose's and the placement's doubt
    # in playing, a lone far detection (a false positive) does not move it off the mark
    fp = ticks_of(np.array([[600.0, -900.0, 0.0, 0.0]]), lambda i: True, start=40)[0]
    later = run(ticks + [_with(fp, pose, "playing")], preset)[-1]
    assert math.hypot(later.x_mm - mark[0], later.y_mm - mark[1]) < 50.0
    # the report's filter knows nothing of kick-offs
    seed = run(ticks, "seed")[30]
    assert math.hypot(seed.x_mm - mark[0], seed.y_mm - mark[1]) > 1000.0


PLACEMENT_SD = filter_preset("physical").placement_sd_mm
