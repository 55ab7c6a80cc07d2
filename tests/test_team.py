"""filters.team: §3.2.5 inverse-variance fusion, pose variance, packet ages, positivity."""

from __future__ import annotations

import math

import pytest
from ball_kit import est
from hypothesis import given, settings
from hypothesis import strategies as st

from filters.config import filter_preset
from filters.team import TeamState, own_variance, team_packet, team_step
from replay.core import records as r
from replay.core.tick import Tick

CFG = filter_preset("physical")
S = 1_000_000_000




def pose(var_xy=0.0, var_th=0.0):
    return r.RobotPose(x_mm=0.0, y_mm=0.0, theta_rad=0.0, cov=[[var_xy, 0, 0], [0, var_xy, 0], [0, 0, var_th]])


def tk(t_ns=10 * S, rx=(), p=None, robot=1):
    return Tick(robot=robot, frame=7, time_ns=t_ns, vision=r.VisionBall(frame=7, seen=False), pose=p,
                team_rx=tuple(rx))


def pkt(sender, x, y, var, sent_ns=10 * S):
    return r.TeamPacket(sender=sender, ball_x_mm=x, ball_y_mm=y, ball_var_mm2=var, sent_ns=sent_ns)


def test_inverse_variance_fusion_formulas():
    own = est(0.0, 0.0, var=100.0)
    _, tb = team_step(None, tk(rx=[pkt(2, 300.0, 600.0, 200.0), pkt(3, -90.0, 30.0, 400.0)]), own, CFG)
    xs, vs = [(0.0, 0.0), (300.0, 600.0), (-90.0, 30.0)], [100.0, 200.0, 400.0]
    sw = sum(1 / v for v in vs)
    assert tb.x_mm == pytest.approx(sum(x / v for (x, _), v in zip(xs, vs)) / sw)
    assert tb.y_mm == pytest.approx(sum(y / v for (_, y), v in zip(xs, vs)) / sw)
    assert tb.var_mm2 == pytest.approx(1 / sw)
    assert tb.contributors == [1, 2, 3] and tb.valid and tb.frame == 7


def test_own_variance_includes_pose_variance():
    e = est(1000.0, 0.0, var=100.0, x=2000.0, y=0.0)
    assert own_variance(tk(), e) == pytest.approx(100.0)
    assert own_variance(tk(p=pose(50.0)), e) == pytest.approx(150.0)
    assert own_variance(tk(p=pose(50.0, 1e-3)), e) == pytest.approx(150.0 + 1e-3 * 2000.0 ** 2)
    p = team_packet(tk(p=pose(50.0), robot=4), e, None, CFG)
    assert (p.sender, p.sent_ns, p.ball_x_mm, p.ball_var_mm2) == (4, 10 * S, 1000.0, pytest.approx(150.0))


def test_packet_age_limit_and_inflation():
    own = est(0.0, 0.0, valid=False)
    fresh = pkt(2, 100.0, 0.0, 100.0, sent_ns=10 * S)
    st_, tb = team_step(None, tk(rx=[fresh]), own, CFG)
    assert tb.var_mm2 == pytest.approx(100.0) and tb.contributors == [2]
    # the packet is remembered across ticks, its variance inflated with age ...
    st_, tb = team_step(st_, tk(t_ns=11 * S), own, CFG)
    assert tb.var_mm2 == pytest.approx(100.0 + CFG.team_age_var_mm2_s * 1.0)
    # ... and dropped once older than the limit
    st_, tb = team_step(st_, tk(t_ns=10 * S + int((CFG.team_max_age_s + 0.01) * S)), own, CFG)
    assert not tb.valid and tb.contributors == [] and st_.packets == ()
    assert tb.var_mm2 > 0 and math.isfinite(tb.x_mm)


def test_newest_packet_per_sender_and_own_echo_ignored():
    own = est(0.0, 0.0, valid=False)
    st_, _ = team_step(None, tk(rx=[pkt(2, 100.0, 0.0, 100.0, sent_ns=9 * S)]), own, CFG)
    before = st_.packets
    st2, tb = team_step(st_, tk(rx=[pkt(2, 500.0, 0.0, 100.0, sent_ns=10 * S), pkt(2, 900.0, 0.0, 1.0, sent_ns=8 * S),
                                    pkt(1, 7e3, 7e3, 1.0)]), own, CFG)
    assert tb.x_mm == pytest.approx(500.0) and tb.contributors == [2]
    assert st_.packets == before and isinstance(st2, TeamState)          # old state untouched


def test_invalid_own_estimate_sends_no_ball():
    p = team_packet(tk(), est(5.0, 5.0, valid=False), None, CFG)
    assert p.ball_var_mm2 == CFG.team_invalid_var_mm2
    echoed = r.TeamPacket(sender=3, ball_x_mm=p.ball_x_mm, ball_y_mm=p.ball_y_mm,
                          ball_var_mm2=p.ball_var_mm2, sent_ns=p.sent_ns)
    _, tb = team_step(None, tk(rx=[echoed]), est(0.0, 0.0, valid=False), CFG)
    assert not tb.valid and tb.contributors == []


_num = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(-1e4, 1e4))
_var = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(-10.0, 1e7), st.sampled_from([0.0, 1e-300]))


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.integers(1, 6), _num, _num, _var, st.integers(-3 * S, 3 * S)), max_size=8),
       st.tuples(_num, _num, st.floats(0.0, 1e7), st.booleans()),
       st.tuples(st.floats(0.0, 1e6), st.floats(0.0, 1.0)))
def test_property_variance_positive_and_mean_inside_contributors(packets, own_in, pose_var):
    own = est(own_in[0], own_in[1], var=own_in[2], valid=own_in[3])
    rx = [pkt(s, x, y, v, sent_ns=10 * S - age) for s, x, y, v, age in packets]
    tick = tk(rx=rx, p=pose(*pose_var))
    state, tb = team_step(None, tick, own, CFG)
    assert type(tb.var_mm2) is float and math.isfinite(tb.var_mm2) and tb.var_mm2 > 0.0
    assert math.isfinite(tb.x_mm) and math.isfinite(tb.y_mm)
    assert tb.valid == bool(tb.contributors) and tb.contributors == sorted(set(tb.contributors))
    if tb.valid:
        xs = [p.ball_x_mm for p in state.packets if p.sender in tb.contributors]
        if 1 in tb.contributors:
            xs.append(own.field_x_mm)
        assert min(xs) - 1e-6 * (1 + abs(min(xs))) <= tb.x_mm <= max(xs) + 1e-6 * (1 + abs(max(xs)))
        assert tb.var_mm2 < CFG.team_invalid_var_mm2                        # below the 'no ball' value
        for p in state.packets:                                            # fusing never adds doubt
            if p.sender in tb.contributors:
                assert tb.var_mm2 <= max(p.ball_var_mm2, CFG.team_min_var_mm2) + CFG.team_age_var_mm2_s * 3.0
    pk = team_packet(tick, own, state, CFG)
    assert pk.ball_var_mm2 > 0.0 and math.isfinite(pk.ball_var_mm2 + pk.ball_x_mm + pk.ball_y_mm)


def test_a_packet_stamped_in_the_future_does_not_lock_its_senders_slot():
    """A sender whose clock runs 10 s ahead: its packet counts as sent when it arrived, and
    the next, fresh packet replaces it (it used to be ignored as 'older' for 5 s)."""
    own = est(0.0, 0.0, valid=False)
    st_, tb = team_step(None, tk(t_ns=10 * S, rx=[pkt(2, 100.0, 0.0, 100.0, sent_ns=20 * S)]), own, CFG)
    assert tb.x_mm == pytest.approx(100.0) and tb.var_mm2 == pytest.approx(100.0)   # age 0, not negative
    st_, tb = team_step(st_, tk(t_ns=10 * S + S // 3, rx=[pkt(2, 900.0, 0.0, 100.0, sent_ns=10 * S + S // 3)]),
                        own, CFG)
    assert tb.x_mm == pytest.approx(900.0)
    # and it ages from its arrival: gone team_max_age_s after it, not after its stamp
    st_, _ = team_step(None, tk(t_ns=10 * S, rx=[pkt(2, 100.0, 0.0, 100.0, sent_ns=20 * S)]), own, CFG)
    _, tb = team_step(st_, tk(t_ns=10 * S + int((CFG.team_max_age_s + 0.1) * S)), own, CFG)
    assert not tb.valid


def test_a_ball_unseen_for_5_s_loses_its_weight_and_is_broadcast_uncertain():
    """Own ball last seen 5 s ago (a stationary estimate with a small filter variance), a
    teammate seeing it now: the own share of the weight was 69-86 %; now it is below 1 %."""
    seen = est(0.0, 0.0, var=2000.0, seen=True)
    st_, _ = team_step(None, tk(t_ns=10 * S), seen, CFG)
    stale = est(0.0, 0.0, var=2000.0, seen=False)
    tick = tk(t_ns=15 * S, rx=[pkt(2, 1000.0, 0.0, 10000.0, sent_ns=15 * S)])
    st_, tb = team_step(st_, tick, stale, CFG)
    own_w = 1.0 / (2000.0 + CFG.team_age_var_mm2_s * 5.0)
    mate_w = 1.0 / 10000.0
    assert tb.x_mm == pytest.approx(1000.0 * mate_w / (own_w + mate_w))
    assert own_w / (own_w + mate_w) < 0.01 and tb.x_mm > 990.0
    pk = team_packet(tick, stale, st_, CFG)
    assert pk.ball_var_mm2 == pytest.approx(2000.0 + CFG.team_age_var_mm2_s * 5.0)
    # a ball seen this tick goes out with its filter variance alone
    assert team_packet(tick, seen, team_step(st_, tick, seen, CFG)[0], CFG).ball_var_mm2 == pytest.approx(2000.0)


def test_held_packets_are_kept_by_sender_whatever_order_they_arrive_in():
    """TeamState.held is sorted by sender (the fusion sums in that order, so the same packets
    give the same bits however they arrived), and a tick with nothing received keeps them."""
    own = est(0.0, 0.0, valid=False)
    st_, _ = team_step(None, tk(rx=[pkt(4, 1.0, 0.0, 100.0), pkt(2, 2.0, 0.0, 100.0)]), own, CFG)
    assert [p.sender for p in st_.packets] == [2, 4]
    st_, _ = team_step(st_, tk(t_ns=10 * S + 1, rx=[pkt(3, 3.0, 0.0, 100.0)]), own, CFG)
    assert [p.sender for p in st_.packets] == [2, 3, 4]
    st2, tb = team_step(st_, tk(t_ns=10 * S + 2), own, CFG)
    assert st2.packets == st_.packets and tb.contributors == [2, 3, 4]
    _, tb2 = team_step(None, tk(t_ns=10 * S + 2, rx=[pkt(3, 3.0, 0.0, 100.0), pkt(4, 1.0, 0.0, 100.0),
                                                    pkt(2, 2.0, 0.0, 100.0)]), own, CFG)
    assert (tb2.x_mm, tb2.var_mm2) == (tb.x_mm, tb.var_mm2)
