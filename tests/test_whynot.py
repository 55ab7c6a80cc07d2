"""The "why not" line: for the nearest block that did not happen, each §4.1.4 condition with
its value, its limit and ✓/✗, and by how much the first failed one missed. The expected
numbers are worked by hand from the ball placed in each test."""

from __future__ import annotations

import dataclasses
import math

from behaviour import behaviour_preset, goalie_step

import goalie_kit as k

SEED = behaviour_preset("seed")
PHYS = behaviour_preset("physical")
AT = k.pose(-2600.0, 0.0, 0.0)


def run(balls, cfg=SEED, phase="normal", at=AT, stance="stand"):
    m, out = None, []
    for f, b in enumerate(balls):
        m, d = goalie_step(m, k.tick(f, at=at, phase=phase, stance=stance), b, k.team(), cfg)
        out.append(d)
    return out


def test_a_confirmed_dive_too_far_away_names_the_distance_and_by_how_much():
    # POI_y = y - x vy / vx = 435 (vy = 0); distance sqrt(1600^2 + 435^2) = 1658 mm: inside the
    # 2 m defend gate, outside the 1.4 m dive limit by 258 mm; 7 identical frames confirm it.
    d = run([k.ball(1600.0, 435.0, -1000.0, 0.0, frame=f) for f in range(8)])[-1]
    assert d.action != "dive_left"
    assert d.why_not == ("dive_left not taken: own ball ✓, ball 1.66 m < 2.00 m ✓, moving ✓, "
                         "approach 1000 mm/s > 0 mm/s ✓, |POI_y| 435 mm < 800 mm ✓, POI_y 435 mm > 100 mm ✓, "
                         "7/7 frames ✓, ball 1.66 m ≥ 1.40 m ✗ (258 mm too far)")


def test_while_confirming_it_counts_the_frames_still_missing():
    # the ball 1000 mm ahead, crossing at y = -300 + 1000 * 200 / 1000... : vy = -200, vx = -1000,
    # POI_y = y - x vy / vx = -300 - 1000 * (-200) / (-1000) = -500 -> dive_right; frame 2 of 7.
    ds = run([k.ball(1000.0, -300.0, -1000.0, -200.0, frame=f) for f in range(2)])
    assert ds[-1].why_not.startswith("dive_right not taken: ")
    assert "POI_y -500 mm < -100 mm ✓" in ds[-1].why_not
    assert "2/7 frames ✗ (5 more)" in ds[-1].why_not
    assert ds[-1].why_not.endswith("ball 1.04 m < 1.40 m ✓")     # sqrt(1000^2 + 300^2) = 1044


def test_a_block_taken_has_no_why_not():
    ds = run([k.ball(900.0, 30.0, -1500.0, 0.0, frame=f) for f in range(8)])
    fired = [d for d in ds if d.action == "squat"]
    assert fired, [d.reason for d in ds]
    assert fired[0].why_not == ""
    assert ds[0].why_not.startswith("squat not taken: ") and "|POI_y| 30 mm ≤ 100 mm ✓" in ds[0].why_not


def test_each_failed_condition_is_the_last_one_listed():
    stationary = run([k.ball(1000.0, 200.0)])[-1].why_not
    assert stationary == "dive_left not taken: own ball ✓, ball 1.02 m < 2.00 m ✓, moving ✗ (stationary mode)"
    lost = run([k.lost_ball(1000)])[-1].why_not
    assert lost == "squat not taken: own ball ✗ (unseen 1000 frames)"
    far = run([k.ball(2500.0, 0.0, -1000.0, 0.0)])[-1].why_not
    assert far == "squat not taken: own ball ✓, ball 2.50 m ≥ 2.00 m ✗ (500 mm too far)"
    away = run([k.ball(1000.0, -400.0, 500.0, 0.0)])[-1].why_not
    assert away == ("dive_right not taken: own ball ✓, ball 1.08 m < 2.00 m ✓, moving ✓, "
                    "approach -500 mm/s ≤ 0 mm/s ✗")
    wide = run([k.ball(1000.0, 1200.0, -1000.0, 0.0)])[-1].why_not
    assert wide.startswith("dive_left not taken: ") and wide.endswith("|POI_y| 1200 mm ≥ 800 mm ✗ (400 mm wide)")


def test_the_field_rule_says_when_the_crossing_misses_the_goal():
    cfg = dataclasses.replace(SEED, intercept_frame="field")
    # robot at (-2600, 0) facing +x; ball 1000 mm ahead at y = 0 moving (-1000, 500) in both
    # frames: it crosses the goal line x = -3000 after 1400 mm of x, i.e. at y = 0 + 700 = 700.
    inside = run([k.ball(1000.0, 0.0, -1000.0, 500.0)], cfg)[-1].why_not
    assert "|field POI_y| 700 mm < 1000 mm ✓" in inside
    # the same at y = 500: crosses at 1200, outside the posts (+-1000) by 200 mm
    wide = run([k.ball(1000.0, 500.0, -1000.0, 500.0)], cfg)[-1].why_not
    assert wide.endswith("|field POI_y| 1200 mm ≥ 1000 mm ✗ (200 mm wide)")


def test_the_penalty_goalie_uses_its_own_limits():
    # physical: 3 frames, a 150 mm/s minimum shot speed, no defend gate
    goalie = k.pose(-2950.0, 0.0, 0.0, sd_mm=600.0)
    d = run([k.ball(1700.0, 200.0, -2000.0, 0.0)], PHYS, phase="penalty_shootout", at=goalie, stance="sit")[-1]
    assert d.why_not == ("dive_left not taken: own ball ✓, moving ✓, approach 2000 mm/s > 150 mm/s ✓, "
                         "|POI_y| 200 mm < 800 mm ✓, POI_y 200 mm > 100 mm ✓, 1/3 frames ✗ (2 more), "
                         f"ball 1.71 m ≥ 1.40 m ✗ ({math.hypot(1700, 200) - 1400:.0f} mm too far)")
    slow = run([k.ball(1700.0, 200.0, -100.0, 0.0)], PHYS, phase="penalty_shootout", at=goalie, stance="sit")[-1]
    assert "approach 100 mm/s ≤ 150 mm/s ✗" in slow.why_not


def test_no_why_not_when_the_rule_was_not_considered():
    # game not playing: the goalie stands; no block is considered
    d = goalie_step(None, k.tick(0, at=AT, state="set"), k.ball(1000.0, 0.0, -1000.0, 0.0), k.team(), SEED)[1]
    assert d.why_not == ""


def test_the_stepper_shows_the_why_not_line_of_the_frame_before_a_dive(tmp_path):
    import subprocess
    import sys
    from pathlib import Path
    exe = str(Path(sys.executable).with_name("offnao"))
    log = tmp_path / "pen.mcap"
    p = subprocess.run([exe, "sim", "penalty", "--shots", "1", "--seed", "1", "--out", str(log)],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    p = subprocess.run([exe, "step", str(log), "--robot", "1"], input='b action == "dive_left"\nc\np\ns\nq\n',
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    lines = [ln for ln in p.stdout.splitlines() if ln.startswith("why not: ")]
    assert len(lines) == 1, p.stdout
    assert lines[0].startswith("why not: dive_left not taken: own ball ✓") and "✗" in lines[0]


# ------------------------------------------------------------------ the line agrees with the rule at its edges
# The rule's tests are strict (<): at exactly the limit the block is not taken, so the line must
# end there with a ✗ (never a "not taken" line whose every check is ✓).

def test_a_ball_exactly_at_the_defend_gate_fails_the_gate():
    # kills whynot.why_not mutant 25 (gate <=): hypot(2000, 0) = 2000 = the 2 m gate
    d = run([k.ball(2000.0, 0.0, -1000.0, 0.0)])[-1]
    assert d.why_not == "squat not taken: own ball ✓, ball 2.00 m ≥ 2.00 m ✗ (0 mm too far)"


def test_distances_are_printed_in_metres_rounded_to_centimetres():
    # kills whynot._m mutant 2 (/1001): 2006 mm is 2.006 m -> "2.01 m" (2006 / 1001 = 2.004 would print 2.00)
    d = run([k.ball(2006.0, 0.0, -1000.0, 0.0)])[-1]
    assert d.why_not == "squat not taken: own ball ✓, ball 2.01 m ≥ 2.00 m ✗ (6 mm too far)"


def test_a_crossing_exactly_at_the_block_half_width_is_wide():
    # kills why_not mutant 85 (|POI_y| <=): vy = 0, so POI_y = y = 800 = block_half_width_mm
    d = run([k.ball(1000.0, 800.0, -1000.0, 0.0)])[-1]
    assert d.why_not == ("dive_left not taken: own ball ✓, ball 1.28 m < 2.00 m ✓, moving ✓, "
                         "approach 1000 mm/s > 0 mm/s ✓, |POI_y| 800 mm ≥ 800 mm ✗ (0 mm wide)")


def test_a_confirmed_dive_exactly_at_the_dive_distance_is_too_far():
    # kills why_not mutant 129 (near <=): (1344, 392) is 56 x (24, 7): distance 56 x 25 = 1400 mm
    # exactly, the dive limit; POI_y = 392 -> dive_left; frames 0..7 confirm it (7/7)
    ds = run([k.ball(1344.0, 392.0, -1000.0, 0.0, frame=f) for f in range(8)])
    assert [d.action for d in ds if d.action == "dive_left"] == []
    assert ds[-1].why_not == ("dive_left not taken: own ball ✓, ball 1.40 m < 2.00 m ✓, moving ✓, "
                              "approach 1000 mm/s > 0 mm/s ✓, |POI_y| 392 mm < 800 mm ✓, POI_y 392 mm > 100 mm ✓, "
                              "7/7 frames ✓, ball 1.40 m ≥ 1.40 m ✗ (0 mm too far)")


def test_a_squat_is_measured_against_the_squat_distance_not_the_dive_distance():
    # kills why_not mutants 123, 126, 127 (a squat compared with dive_mm): the ball 1200 mm
    # straight ahead (POI_y = 0 -> squat) is inside the 1.4 m dive limit but not the 1.0 m squat one
    ds = run([k.ball(1200.0, 0.0, -1000.0, 0.0, frame=f) for f in range(8)])
    assert all(d.action != "squat" for d in ds)
    assert ds[-1].why_not == ("squat not taken: own ball ✓, ball 1.20 m < 2.00 m ✓, moving ✓, "
                              "approach 1000 mm/s > 0 mm/s ✓, |POI_y| 0 mm < 800 mm ✓, |POI_y| 0 mm ≤ 100 mm ✓, "
                              "7/7 frames ✓, ball 1.20 m ≥ 1.00 m ✗ (200 mm too far)")


def test_the_field_rule_lines_name_the_balls_side_and_a_centred_crossing():
    cfg = dataclasses.replace(SEED, intercept_frame="field")
    # kills why_not mutant 73 (the wide line names "None"): robot at (-2600, 0) facing +x, ball
    # at robot (1000, 500) moving (-1000, 500): crosses x = -3000 at y = 500 + 1400 / 2 = 1200,
    # 200 mm outside the +-1000 posts; no crossing block, so the ball's side: y = 500 -> dive_left
    wide = run([k.ball(1000.0, 500.0, -1000.0, 500.0)], cfg)[-1].why_not
    assert wide == ("dive_left not taken: own ball ✓, ball 1.12 m < 2.00 m ✓, moving ✓, "     # hypot = 1118
                    "approach 1000 mm/s > 0 mm/s ✓, |field POI_y| 1200 mm ≥ 1000 mm ✗ (200 mm wide)")
    # kills why_not mutant 104 (a zero POI printed as 1 mm): straight at the goal's centre,
    # crossing at field y = 0 (robot y 0 -> squat), 1200 mm away: outside the 1 m squat limit
    centre = run([k.ball(1200.0, 0.0, -1000.0, 0.0)], cfg)[-1].why_not
    assert centre == ("squat not taken: own ball ✓, ball 1.20 m < 2.00 m ✓, moving ✓, "
                      "approach 1000 mm/s > 0 mm/s ✓, |field POI_y| 0 mm < 1000 mm ✓, |POI_y| 0 mm ≤ 100 mm ✓, "
                      "1/7 frames ✗ (6 more), ball 1.20 m ≥ 1.00 m ✗ (200 mm too far)")


# ------------------------------------------------------------------ the pure function, called directly
from behaviour.intercept import Intercept  # noqa: E402
from behaviour.whynot import BlockRule, why_not  # noqa: E402

GOALIE_RULE = BlockRule(frames=7, dive_mm=1400.0, squat_mm=1000.0, gate_mm=2000.0, min_speed_mm_s=0.0)


def test_before_there_is_a_crossing_point_the_line_names_the_balls_side():
    # kills why_not mutant 52 (line(None) when there is no Intercept): ball at y = -300 -> dive_right
    line = why_not(SEED, GOALIE_RULE, own=True, frames_unseen=0, distance_mm=1000.0, moving=True,
                   ball_y_mm=-300.0, ic=None, c=None)
    assert line == "dive_right not taken: own ball ✓, ball 1.00 m < 2.00 m ✓, moving ✓"


def test_without_a_confirmation_no_frame_is_counted():
    # kills why_not mutants 108, 109 (c.count read from a missing confirmation) and 112 (1 frame):
    # the crossing of a ball at (900, 50) moving (-1500, 0) is POI_y = 50 -> squat, none confirmed yet
    ic = Intercept("squat", 50.0, 900.0, "|POI_y| 50 mm <= 100 mm", approach_mm_s=1500.0, side_y_mm=50.0)
    line = why_not(SEED, GOALIE_RULE, own=True, frames_unseen=0, distance_mm=900.0, moving=True,
                   ball_y_mm=50.0, ic=ic, c=None)
    assert line == ("squat not taken: own ball ✓, ball 0.90 m < 2.00 m ✓, moving ✓, approach 1500 mm/s > 0 mm/s ✓, "
                    "|POI_y| 50 mm < 800 mm ✓, |POI_y| 50 mm ≤ 100 mm ✓, 0/7 frames ✗ (7 more), ball 0.90 m < 1.00 m ✓")
