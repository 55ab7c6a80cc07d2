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
