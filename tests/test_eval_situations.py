"""offnao/eval/situations.py: each tick's match situation (kick, re-acquired, deflected,
smooth) on hand-made truth, with every threshold checked on both of its sides."""

import math

import numpy as np

from offnao.eval.situations import SITUATIONS, situations

DT = 1 / 30


def _labels(speed_v, seen=None, n=None):
    """speed_v: per tick (vx, vy) of the true ball, field frame; ticks every DT."""
    v = np.asarray(speed_v, dtype=float)
    n = len(v)
    t = np.arange(n) * DT
    seen = np.ones(n, dtype=bool) if seen is None else np.asarray(seen, dtype=bool)
    lab = situations(t, np.hypot(v[:, 0], v[:, 1]), v[:, 0], v[:, 1], seen)
    return [SITUATIONS[k] for k in lab]


def test_a_freely_rolling_ball_in_view_is_smooth():
    assert set(_labels([(800.0, 300.0)] * 60)) == {"smooth"}


def test_kick_labels_the_half_second_after_the_last_still_tick():
    v = [(0.0, 0.0)] * 10 + [(49.9, 0.0)] + [(1000.0, 0.0)] * 40       # still until tick 10
    lab = _labels(v)
    # tick 10 is still (49.9 < 50); tick 25 is 0.5 s (15 DT) after it, the boundary
    assert lab[:25] == ["kick"] * 25
    assert lab[26:] == ["smooth"] * (len(v) - 26)
    # 50 mm/s is not still: no kick (the jump to 1000 mm/s is a push, "deflected")
    lab = _labels([(50.0, 0.0)] * 11 + [(1000.0, 0.0)] * 20)
    assert "kick" not in lab and lab[11] == "deflected"


def test_reacquired_after_half_a_second_unseen_for_one_second():
    n = 90
    seen = np.ones(n, dtype=bool)
    seen[10:26] = False            # the last detection before the gap is tick 9
    lab = _labels([(900.0, 0.0)] * n, seen)
    # tick 23 is 14 DT (0.47 s) after it, tick 25 16 DT (0.53 s)
    assert lab[:24] == ["smooth"] * 24 and lab[25] == "reacquired"
    # for one second after tick 25 (30 DT: tick 55 the boundary)
    assert lab[25:55] == ["reacquired"] * 30 and lab[56:] == ["smooth"] * (n - 56)
    # a gap of 0.4 s never counts
    seen2 = np.ones(n, dtype=bool)
    seen2[10:22] = False
    assert set(_labels([(900.0, 0.0)] * n, seen2)) == {"smooth"}


def test_deflected_by_a_turn_of_more_than_60_degrees_for_half_a_second():
    def turned(deg, k=20, after=30):
        a = math.radians(deg)
        return [(1000.0, 0.0)] * k + [(1000.0 * math.cos(a), 1000.0 * math.sin(a))] * after

    lab = _labels(turned(180))                            # a bounce straight back at tick 20
    assert lab[:20] == ["smooth"] * 20
    # while the old course (tick 19) is within 0.5 s: tick 34 is the boundary
    assert lab[20:34] == ["deflected"] * 14
    assert lab[35:] == ["smooth"] * 15
    assert set(_labels(turned(61))) == {"smooth", "deflected"}
    assert set(_labels(turned(59))) == {"smooth"}
    # a ball slower than 100 mm/s has no course to turn from
    slow = [(90.0, 0.0)] * 20 + [(-140.0, 0.0)] * 10
    assert "deflected" not in _labels(slow)[20:]


def test_deflected_by_a_speed_jump_of_more_than_150_mm_s():
    lab = _labels([(600.0, 0.0)] * 20 + [(751.0, 0.0)] * 30)  # pushed from behind at tick 20: +151 mm/s
    assert lab[19] == "smooth" and lab[20:35] == ["deflected"] * 15 and lab[36:] == ["smooth"] * 14
    assert set(_labels([(600.0, 0.0)] * 20 + [(749.0, 0.0)] * 30)) == {"smooth"}
    # slowing down (rolling friction, a block) is not a deflection
    assert set(_labels([(900.0, 0.0)] * 20 + [(400.0, 0.0)] * 30)) == {"smooth"}


def test_first_match_wins_kick_then_reacquired_then_deflected():
    n = 80
    v = [(0.0, 0.0)] * 5 + [(1000.0, 0.0)] * 30 + [(-1000.0, 0.0)] * 45
    seen = np.ones(n, dtype=bool)
    seen[5:40] = False                                        # kicked and bounced while unseen
    lab = _labels(v, seen)
    assert lab[:19] == ["kick"] * 19                          # within 0.5 s of tick 4 (still)
    # unseen for >= 0.5 s from tick 20 to 39, so re-acquired to tick 39 + 30; the bounce at
    # tick 35 (deflected to tick 49) is inside it
    assert lab[20:69] == ["reacquired"] * 49
    assert lab[70:] == ["smooth"] * 10
    # unseen while still (ticks 0-24), kicked at tick 30: a kick first, re-acquired after it
    v = [(0.0, 0.0)] * 30 + [(1000.0, 0.0)] * 40
    seen = np.arange(70) >= 25
    lab = _labels(v, seen)
    assert lab[30:44] == ["kick"] * 14 and lab[46:54] == ["reacquired"] * 8 and lab[56:] == ["smooth"] * 14


def test_no_ticks():
    assert situations(*(np.zeros(0),) * 4, np.zeros(0, dtype=bool)).size == 0
