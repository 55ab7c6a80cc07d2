"""The IMM's transition model knows where the teammates are: a ball at a teammate's feet (its
position from its team packets) is more likely to be kicked (docs/filters.md, "Robots at the
ball")."""

from __future__ import annotations

import math

import pytest

from filters import imm
from filters.ball import ball_step
from filters.config import filter_preset
from filters.mates import ball_at_a_mate, held_mates
from filters.team import team_packet
from replay.core import records as r
from replay.core.tick import Tick

from kick_kit import frames_to_moving

IMM = filter_preset("imm")
FRAME = 33_333_333
POSE = r.RobotPose(x_mm=0.0, y_mm=0.0, theta_rad=0.0, cov=[[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1e-4]])


def packet(sender=2, x=1800.0, y=0.0, sent_ns=0, with_position=True):
    return r.TeamPacket(sender=sender, ball_x_mm=1500.0, ball_y_mm=0.0, ball_var_mm2=1e4, sent_ns=sent_ns,
                        sender_x_mm=x if with_position else None, sender_y_mm=y if with_position else None)


def tick(i, ball_x=None, rx=(), robot=1):
    v = r.VisionBall(frame=i, seen=ball_x is not None, distance_mm=abs(ball_x) if ball_x is not None else None,
                     heading_rad=0.0 if ball_x is not None else None)
    return Tick(robot=robot, frame=i, time_ns=i * FRAME, vision=v, pose=POSE, team_rx=tuple(rx))


def kicked_at(mate: bool):
    """The kicked ball of kick_kit; a teammate stands beside it (200 mm behind, its packets
    every 6 frames) or nobody does. The first frame called moving."""
    return frames_to_moving(lambda i, x: tick(i, x, [packet(sent_ns=i * FRAME)] if mate and i % 6 == 0 else []), IMM)


def test_a_teammate_at_the_ball_makes_its_kick_found_sooner():
    with_mate, alone = kicked_at(True), kicked_at(False)
    assert with_mate is not None and alone is not None
    assert with_mate < alone, (with_mate, alone)


def test_the_near_kick_rate_is_the_chain_s_kick_rate_and_the_own_kick_comes_first():
    dt = 0.1
    a = IMM.imm_stopped_rate_per_s            # speed 0: rolled out
    for near, own, b in ((False, False, IMM.imm_kick_rate_per_s), (True, False, IMM.imm_near_kick_rate_per_s),
                         (True, True, IMM.imm_own_kick_rate_per_s)):
        Pi = imm._transitions(dt, IMM, 0.0, own_kick=own, near=near)
        assert Pi[1, 0] == pytest.approx(b / (a + b) * (1 - math.exp(-(a + b) * dt)), rel=1e-12)


def test_a_ball_is_at_a_mate_within_reach_of_its_position():
    import numpy as np
    reach = IMM.imm_near_reach_mm
    mate = ((2, 1000.0 + reach - 1.0, 0.0, 0),)
    assert ball_at_a_mate((1000.0, 0.0), mate, POSE, IMM)
    assert not ball_at_a_mate((1000.0, 0.0), ((2, 1000.0 + reach + 1.0, 0.0, 0),), POSE, IMM)
    # at the robot's own feet is not a case (its kicks have their own rate): a ball 100 mm ahead
    # of the robot, its teammate 5 m away
    assert not ball_at_a_mate((100.0, 0.0), ((2, 5000.0, 0.0, 0),), POSE, IMM)
    # the ball goes into the field frame through the robot's own pose
    turned = r.RobotPose(x_mm=0.0, y_mm=0.0, theta_rad=math.pi / 2, cov=POSE.cov)
    assert ball_at_a_mate((1000.0, 0.0), ((2, 0.0, 1000.0, 0),), turned, IMM)
    assert not ball_at_a_mate((1000.0, 0.0), mate, turned, IMM)
    moved = r.RobotPose(x_mm=500.0, y_mm=-200.0, theta_rad=0.0, cov=POSE.cov)
    assert ball_at_a_mate((1000.0, 0.0), ((2, 1500.0, -200.0, 0),), moved, IMM)
    assert not ball_at_a_mate((1000.0, 0.0), mate, None, IMM)
    # the IMM asks with its combined position, weighted by the mode probabilities
    split = np.array([[1000.0, 0.0, 0.0, 0.0], [3000.0, 0.0, 0.0, 0.0]])
    assert imm._combined(split[0], split[1], (0.9, 0.1)) == pytest.approx((1200.0, 0.0))
    assert imm._combined(split[0], split[1], (0.1, 0.9)) == pytest.approx((2800.0, 0.0))
    assert imm._combined([0.0, 100.0, 0.0, 0.0], [0.0, 300.0, 0.0, 0.0], (0.5, 0.5)) == \
        pytest.approx((0.0, 200.0))
    # the distance is in both axes, and the reach itself is out
    assert not ball_at_a_mate((1000.0, 0.0), ((2, 1000.0, reach + 1.0, 0),), POSE, IMM)
    assert ball_at_a_mate((1000.0, 0.0), ((2, 1000.0, reach - 1.0, 0),), POSE, IMM)
    assert not ball_at_a_mate((1000.0, 0.0), ((2, 1000.0 + reach, 0.0, 0),), POSE, IMM)


def test_teammates_positions_are_the_newest_and_expire():
    age_ns = int(IMM.imm_mate_age_s * 1e9)
    held = held_mates((), tick(0, rx=[packet(2, 100.0, 0.0, 0), packet(3, 200.0, 0.0, 0)]), IMM)
    assert held == ((2, 100.0, 0.0, 0), (3, 200.0, 0.0, 0))
    # an older packet does not replace a newer one; one without a position, a NaN, our own echo: ignored
    t = Tick(robot=1, frame=1, time_ns=FRAME, vision=tick(1).vision,
             team_rx=(packet(2, 999.0, 0.0, -5), packet(3, with_position=False, sent_ns=FRAME),
                      packet(3, math.nan, 0.0, FRAME), packet(1, 5.0, 5.0, FRAME), packet(2, 150.0, 1.0, FRAME)))
    held = held_mates(held, t, IMM)
    assert held == ((2, 150.0, 1.0, FRAME), (3, 200.0, 0.0, 0))
    late = Tick(robot=1, frame=2, time_ns=age_ns + 1, vision=tick(2).vision)
    assert held_mates(held, late, IMM) == ((2, 150.0, 1.0, FRAME),)       # 3's packet is too old now
    assert held_mates((), tick(3), IMM) == ()
    # exactly imm_mate_age_s old is still held, a nanosecond more is not: without packets and with
    at_edge = Tick(robot=1, frame=3, time_ns=FRAME + age_ns, vision=tick(3).vision)
    assert held_mates(((2, 150.0, 1.0, FRAME),), at_edge, IMM) == ((2, 150.0, 1.0, FRAME),)
    assert held_mates(((2, 150.0, 1.0, FRAME), (3, 1.0, 1.0, FRAME - 1)), at_edge, IMM) == ((2, 150.0, 1.0, FRAME),)
    with_rx = Tick(robot=1, frame=3, time_ns=FRAME + age_ns, vision=tick(3).vision, team_rx=(packet(4, 7.0, 7.0, FRAME),))
    assert held_mates(((2, 150.0, 1.0, FRAME),), with_rx, IMM) == ((2, 150.0, 1.0, FRAME), (4, 7.0, 7.0, FRAME))
    # an older packet arriving after a newer one does not replace it; one as new as it does
    t = Tick(robot=1, frame=4, time_ns=2 * FRAME, vision=tick(4).vision,
             team_rx=(packet(2, 150.0, 1.0, 2 * FRAME), packet(2, 999.0, 0.0, FRAME), packet(5, 1.0, 0.0, FRAME),
                      packet(5, 2.0, 0.0, FRAME)))
    assert held_mates((), t, IMM) == ((2, 150.0, 1.0, 2 * FRAME), (5, 2.0, 0.0, FRAME))


def test_the_packet_carries_where_the_sender_is():
    est = ball_step(None, tick(0, 1500.0), IMM)[1]
    t = Tick(robot=1, frame=0, time_ns=0, vision=tick(0, 1500.0).vision,
             pose=r.RobotPose(x_mm=-2000.0, y_mm=300.0, theta_rad=0.1, cov=POSE.cov))
    p = team_packet(t, est, None, IMM)
    assert (p.sender_x_mm, p.sender_y_mm) == (-2000.0, 300.0)
    no_pose = team_packet(Tick(robot=1, frame=0, time_ns=0, vision=t.vision), est, None, IMM)
    assert (no_pose.sender_x_mm, no_pose.sender_y_mm) == (None, None)
    bad = Tick(robot=1, frame=0, time_ns=0, vision=t.vision,
               pose=r.RobotPose(x_mm=math.inf, y_mm=0.0, theta_rad=0.0, cov=POSE.cov))
    assert team_packet(bad, est, None, IMM).sender_x_mm is None


def test_without_positions_in_the_packets_nothing_changes():
    """Logs recorded before packets carried positions replay as before: the same estimates."""
    def run(with_position):
        s, out = None, []
        for i in range(120):
            x = 1500.0 + max(0, i - 60) * 30.0
            rx = [packet(sent_ns=i * FRAME, with_position=with_position)] if i % 6 == 0 else []
            s, e = ball_step(s, tick(i, x, rx), IMM)
            out.append(e)
        return out
    plain = run(False)
    silent = []
    s = None
    for i in range(120):
        x = 1500.0 + max(0, i - 60) * 30.0
        s, e = ball_step(s, tick(i, x), IMM)
        silent.append(e)
    assert plain == silent
    assert run(True) != plain


def test_a_packet_stamped_in_the_future_does_not_hold_its_position_for_good():
    """Its time is min(sent_ns, now), as for the team ball: it expires, and later packets of
    the same sender replace it."""
    ahead = Tick(robot=1, frame=0, time_ns=FRAME, vision=tick(0).vision, team_rx=(packet(2, 1500.0, 0.0, 2 ** 62),))
    held = held_mates((), ahead, IMM)
    assert held == ((2, 1500.0, 0.0, FRAME),)
    later = Tick(robot=1, frame=6, time_ns=6 * FRAME, vision=tick(6).vision,
                 team_rx=(packet(2, -3000.0, 2000.0, 6 * FRAME),))
    assert held_mates(held, later, IMM) == ((2, -3000.0, 2000.0, 6 * FRAME),)
    gone = Tick(robot=1, frame=99, time_ns=FRAME + round(IMM.imm_mate_age_s * 1e9) + 1, vision=tick(99).vision)
    assert held_mates(held, gone, IMM) == ()
