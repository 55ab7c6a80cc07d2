"""§4.1.3 localise: the localised threshold, each of the four trigger rules, the scan and
the 10 s rescan."""

from __future__ import annotations

import pytest

from behaviour import behaviour_preset, goalie_step
from behaviour.localise import localise_trigger, localised, pose_sd

import goalie_kit as k

SEED = behaviour_preset("seed")
LOST = 400.0    # pose sd well above the 300 mm threshold


@pytest.mark.parametrize("sd_mm, sd_rad, ok", [
    (299.0, 0.1, True), (300.0, 0.1, False), (100.0, 0.299, True), (100.0, 0.3, False), (400.0, 0.5, False),
])
def test_localised_threshold(sd_mm, sd_rad, ok):
    p = k.pose(sd_mm=sd_mm, sd_rad=sd_rad)
    pos, th = pose_sd(p)
    assert pos == pytest.approx(sd_mm) and th == pytest.approx(sd_rad)
    assert localised(SEED, pos, th)[0] is ok


def test_no_pose_is_not_localised():
    assert pose_sd(None) == (float("inf"), float("inf"))
    assert localised(SEED, *pose_sd(None))[0] is False


BASE = dict(is_localised=False, seen_streak=0, frames_unseen=0, sure_stationary=False, stationary=False,
            patrolling=False, reached_region=False, since_scan_s=None)


@pytest.mark.parametrize("changes, rule", [
    ({}, 0),
    # rule 1: seen a while and surely stationary (at its boundary: 30 frames)
    (dict(seen_streak=30, sure_stationary=True), 1),
    (dict(seen_streak=29, sure_stationary=True), 0),
    (dict(seen_streak=30, sure_stationary=False, stationary=True), 0),
    (dict(seen_streak=30, sure_stationary=True, is_localised=True), 0),
    # rule 2: unseen a while (90 frames) and 10 s since the last scan (or never)
    (dict(frames_unseen=90), 2),
    (dict(frames_unseen=89), 0),
    (dict(frames_unseen=90, since_scan_s=10.0), 2),
    (dict(frames_unseen=90, since_scan_s=9.99), 0),
    (dict(frames_unseen=90, is_localised=True), 0),
    # rule 3: patrol region not reached and the ball not moving
    (dict(patrolling=True, stationary=True), 3),
    (dict(patrolling=True, stationary=False), 0),
    (dict(patrolling=True, reached_region=True, stationary=True), 0),
    (dict(patrolling=True, stationary=True, is_localised=True), 0),
    # rule 4: at the region, seen a while and surely stationary
    (dict(patrolling=True, reached_region=True, seen_streak=30, sure_stationary=True, stationary=True), 4),
    (dict(patrolling=True, reached_region=True, seen_streak=29, sure_stationary=True, stationary=True), 0),
])
def test_trigger_table(changes, rule):
    got, why = localise_trigger(SEED, **{**BASE, **changes})
    assert got == rule
    assert (why.startswith(f"rule {rule}:") if rule else why == "")


def _run(n, pose_at, ball_at, cfg=SEED):
    m, out = None, []
    for f in range(n):
        p = pose_at(f)
        m, d = goalie_step(m, k.tick(f, at=p), ball_at(f, p), k.team(), cfg)
        out.append((m, d))
    return out


def _first_localise(out):
    return next((i for i, (_, d) in enumerate(out) if d.state == "localise"), None)


def test_rule_1_far_half_ball_seen_and_stationary():
    # ball on the far half (not patrolling): only rule 1 can fire; seen streak reaches 30 at frame 29
    out = _run(40, lambda f: k.pose(sd_mm=LOST), lambda f, p: k.ball_at_field(1500.0, 0.0, p, frame=f))
    i = _first_localise(out)
    assert i == 29
    d = out[i][1]
    assert d.reason.startswith("localise rule 1:") and d.head.mode == "localise_scan"
    assert out[i - 1][1].state == "track_ball"


def test_rule_1_waits_for_sure_stationary():
    # seen from frame 0, moving until frame 19, stationary from 20: sure at frame 34
    def ball(f, p):
        return k.ball_at_field(1500.0, 0.0, p, frame=f, mode="moving" if f < 20 else "stationary")
    out = _run(40, lambda f: k.pose(sd_mm=LOST), ball)
    assert _first_localise(out) == 34


def test_rule_2_and_10s_rescan():
    # a ball estimate on the far half that is never seen: unseen f frames at frame f
    ball = lambda f, p: k.ball_at_field(1500.0, 0.0, p, frame=f, seen=False, frames_since_seen=f)
    out = _run(400, lambda f: k.pose(sd_mm=LOST), ball)
    starts = [i for i, (_, d) in enumerate(out) if d.reason.startswith("localise rule 2")]
    # 90 unseen frames; then 10 s after the first start (frame 90 + 301: 300 frames of
    # 33333333 ns are 1 ns short of 10 s)
    assert starts == [90, 391]
    # a scan runs for localise_scan_s = 4 s (120 frames) and then times out
    assert all(out[i][1].state == "localise" for i in range(90, 211))  # 120 frames are 1 ns short of 4 s
    assert out[211][1].state == "find_ball" and out[390][1].state == "find_ball"


def test_rule_2_no_estimate_counts_as_unseen_a_while():
    out = _run(2, lambda f: k.pose(sd_mm=LOST), lambda f, p: k.lost_ball(frames=0, frame=f))
    assert out[0][1].reason.startswith("localise rule 2:") and "never scanned" in out[0][1].reason


def test_rule_3_region_not_reached_and_ball_stationary():
    away = lambda f: k.pose(-2900.0, 300.0, sd_mm=LOST)
    out = _run(2, away, lambda f, p: k.ball_at_field(-1500.0, 0.0, p, frame=f))
    assert out[0][1].reason.startswith("localise rule 3:")
    # moving ball: no rule 3, the goalie walks to its target instead
    out = _run(2, away, lambda f, p: k.ball_at_field(-1500.0, 0.0, p, frame=f, mode="moving"))
    assert out[0][1].state == "patrol" and out[0][1].action == "walk"


def test_rule_4_at_region_seen_and_stationary():
    # localised for 5 frames (reaches the centre region), then loses localisation
    pose_at = lambda f: k.pose(-2600.0, 0.0, sd_mm=50.0 if f < 5 else LOST)
    out = _run(40, pose_at, lambda f, p: k.ball_at_field(-1000.0, 0.0, p, frame=f))
    i = _first_localise(out)
    assert i == 29 and out[i][1].reason.startswith("localise rule 4:")


def test_scan_ends_when_localised_and_side_from_region():
    pose_at = lambda f: k.pose(-2670.0, -520.0, sd_mm=50.0 if f < 3 or f > 32 else LOST)
    out = _run(36, pose_at, lambda f, p: k.ball_at_field(-1500.0, -1800.0, p, frame=f))
    i = _first_localise(out)
    assert i == 29                          # rule 4 at the right region
    assert out[i][1].head.yaw_rad < 0       # right region: look right (near post) first
    assert out[33][1].state != "localise" and "localise" not in out[33][1].reason.split(";")[0]
    assert out[33][0].localise_start_ns is None
