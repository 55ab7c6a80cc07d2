"""offnao/eval/situations.py: each tick's match situation (kick, re-acquired, deflected,
smooth) on hand-made truth, with every threshold checked on both of its sides and every
window at its end tick (ticks on the simulator's clock, k * 10**9 // 30 ns)."""

import math

import numpy as np

from offnao.eval.situations import SITUATIONS, situations


def _labels(field_v, seen=None):
    """field_v: per tick (vx, vy) of the true ball, field frame; tick k at k * 10**9 // 30 ns."""
    v = np.asarray(field_v, dtype=float)
    n = len(v)
    t_s = (np.arange(n, dtype=np.int64) * 10**9 // 30) * 1e-9
    seen = np.ones(n, dtype=bool) if seen is None else np.asarray(seen, dtype=bool)
    return [SITUATIONS[k] for k in situations(t_s, v[:, 0], v[:, 1], seen)]


def test_a_freely_rolling_ball_in_view_is_smooth():
    assert set(_labels([(800.0, 300.0)] * 60)) == {"smooth"}


def test_kick_labels_the_half_second_after_the_last_still_tick():
    v = [(0.0, 0.0)] * 10 + [(49.9, 0.0)] + [(1000.0, 0.0)] * 40       # still until tick 10
    lab = _labels(v)
    # tick 10 is still (49.9 < 50); tick 25 is exactly 0.5 s after it: inside
    assert lab[:26] == ["kick"] * 26
    assert lab[26:] == ["smooth"] * (len(v) - 26)
    # 50 mm/s is not still: no kick (the jump to 1000 mm/s is a push, "deflected")
    lab = _labels([(50.0, 0.0)] * 11 + [(1000.0, 0.0)] * 20)
    assert "kick" not in lab and lab[11] == "deflected"


def test_a_kicks_own_speed_jump_is_not_a_deflection_after_the_kick():
    """The jump from still to rolling is the kick's onset: once the kick's window has passed
    (tick 24, 0.5 s after the last still tick 9), the roll is smooth, not 'deflected' for one
    more tick by the jump that started it."""
    lab = _labels([(0.0, 0.0)] * 10 + [(1000.0, 0.0)] * 30)
    assert lab[:25] == ["kick"] * 25 and lab[25:] == ["smooth"] * 15


def test_reacquired_after_half_a_second_unseen_for_one_second():
    n = 90
    seen = np.ones(n, dtype=bool)
    seen[10:26] = False            # the last detection before the gap is tick 9
    lab = _labels([(900.0, 0.0)] * n, seen)
    # tick 23 is 0.47 s after it, tick 24 exactly 0.5 s: counted
    assert lab[:24] == ["smooth"] * 24 and lab[24] == "reacquired"
    # for one second after the last such tick (25): tick 55 is exactly 1 s after it
    assert lab[24:56] == ["reacquired"] * 32 and lab[56:] == ["smooth"] * (n - 56)
    # a gap of 0.4 s never counts
    seen2 = np.ones(n, dtype=bool)
    seen2[10:22] = False
    assert set(_labels([(900.0, 0.0)] * n, seen2)) == {"smooth"}
    # the log's first 0.4 s without a detection is a gap of 0.4 s, counted from the first tick
    seen3 = np.arange(n) >= 12
    assert set(_labels([(900.0, 0.0)] * n, seen3)) == {"smooth"}


def test_deflected_by_a_turn_of_more_than_60_degrees_for_half_a_second():
    def turned(deg, k=20, after=30):
        a = math.radians(deg)
        return [(1000.0, 0.0)] * k + [(1000.0 * math.cos(a), 1000.0 * math.sin(a))] * after

    lab = _labels(turned(180))                            # a bounce straight back at tick 20
    assert lab[:20] == ["smooth"] * 20
    # while the old course (tick 19) is within 0.5 s: tick 34 is exactly 0.5 s after it
    assert lab[20:35] == ["deflected"] * 15
    assert lab[35:] == ["smooth"] * 15
    assert set(_labels(turned(61))) == {"smooth", "deflected"}
    assert set(_labels(turned(59))) == {"smooth"}
    # a ball slower than 100 mm/s has no course to turn from
    slow = [(90.0, 0.0)] * 20 + [(-140.0, 0.0)] * 10
    assert "deflected" not in _labels(slow)[20:]


def test_deflected_by_a_speed_jump_of_more_than_150_mm_s():
    lab = _labels([(600.0, 0.0)] * 20 + [(751.0, 0.0)] * 30)  # pushed from behind at tick 20: +151 mm/s
    # tick 35 is exactly 0.5 s after the jump
    assert lab[19] == "smooth" and lab[20:36] == ["deflected"] * 16 and lab[36:] == ["smooth"] * 14
    assert set(_labels([(600.0, 0.0)] * 20 + [(749.0, 0.0)] * 30)) == {"smooth"}
    # slowing down (rolling friction, a block) is not a deflection
    assert set(_labels([(900.0, 0.0)] * 20 + [(400.0, 0.0)] * 30)) == {"smooth"}


def test_first_match_wins_kick_then_reacquired_then_deflected():
    n = 80
    v = [(0.0, 0.0)] * 5 + [(1000.0, 0.0)] * 30 + [(-1000.0, 0.0)] * 45
    seen = np.ones(n, dtype=bool)
    seen[5:40] = False                                        # kicked and bounced while unseen
    lab = _labels(v, seen)
    assert lab[:20] == ["kick"] * 20                          # to tick 19, 0.5 s after tick 4 (still)
    # unseen for >= 0.5 s from tick 19 to 39, so re-acquired to tick 69 (1 s after 39); the
    # bounce at tick 35 (deflected to tick 49) is inside it
    assert lab[20:70] == ["reacquired"] * 50
    assert lab[70:] == ["smooth"] * 10
    # unseen while still (ticks 0-24), kicked at tick 30: a kick first (to tick 44), then
    # re-acquired (to tick 54, 1 s after tick 24)
    v = [(0.0, 0.0)] * 30 + [(1000.0, 0.0)] * 40
    seen = np.arange(70) >= 25
    lab = _labels(v, seen)
    assert lab[30:45] == ["kick"] * 15 and lab[45:55] == ["reacquired"] * 10 and lab[55:] == ["smooth"] * 15


def test_no_ticks():
    assert situations(*(np.zeros(0),) * 3, np.zeros(0, dtype=bool)).size == 0
