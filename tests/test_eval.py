"""offnao eval: JSON shapes, counts that add up, identical results on every executor, reports."""

import json
import math
import re

import pytest

from offnao.cli.main import main
from offnao.eval.experiments import public, run_experiment, table
from offnao.eval.runner import EvalOptions, trial_seed


def _cli_json(capsys, *argv):
    assert main(["eval", *argv, "--json"]) == 0
    out = capsys.readouterr().out
    assert out.count("\n") == 1, "exactly one JSON object on stdout"
    return json.loads(out)


def _same(a, b):
    a, b = public(a), public(b)
    a.pop("wall_seconds", None)
    b.pop("wall_seconds", None)
    return a == b


@pytest.fixture(scope="module")
def penalty3():
    return run_experiment("penalty", EvalOptions(seed=2, shots=3))


def test_trial_seed_is_stable_and_distinct():
    assert trial_seed(2, 0) == trial_seed(2, 0)
    assert len({trial_seed(2, k) for k in range(100)}) == 100
    assert trial_seed(2, 1) != trial_seed(3, 1)


def test_penalty_json(capsys):
    d = _cli_json(capsys, "penalty", "--shots", "3", "--seed", "2")
    assert isinstance(d["shots"], int) and isinstance(d["saved"], int)
    assert d["shots"] == 3 and 0 <= d["saved"] <= 3
    assert set(d["by_direction"]) == {"left", "centre", "right"}
    assert sum(v["kicks"] for v in d["by_direction"].values()) == d["shots"]
    assert sum(v["saved"] for v in d["by_direction"].values()) == d["saved"]
    for v in d["by_direction"].values():
        assert v["dives"] + v["squats"] <= v["kicks"]
    assert len(d["trials"]) == 3 and all(t["kicked"] for t in d["trials"])


def test_penalty_table_puts_our_numbers_beside_the_report(penalty3):
    text = table("penalty", penalty3)
    for d in ("left", "centre", "right"):
        o = penalty3["by_direction"][d]
        row = rf"{d.capitalize()}\s+{o['kicks']}\s+{o['dives']}\s+{o['squats']}\s+{o['saved']}\s+\|"
        assert re.search(row, text), (d, text)
    assert re.search(r"Left\s+\d+\s+\d+\s+\d+\s+\d+\s+\|\s+18\s+18\s+0\s+18", text)
    assert f"saved {penalty3['saved']} of {penalty3['shots']}" in text


def test_trial_outcome_does_not_depend_on_n(penalty3):
    d2 = run_experiment("penalty", EvalOptions(seed=2, shots=2))
    assert d2["trials"] == penalty3["trials"][:2]


def test_workers_give_identical_results(penalty3):
    d = run_experiment("penalty", EvalOptions(seed=2, shots=3, workers=2))
    assert _same(d, penalty3)


def test_dask_local_cluster_identical(penalty3):
    import distributed  # a test dependency (pyproject [test]): its absence is a failure
    with distributed.LocalCluster(processes=False, n_workers=1, threads_per_worker=2,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        d = run_experiment("penalty", EvalOptions(seed=2, shots=3, dask=client))
    assert _same(d, penalty3)


def test_patrol_json_categories_sum(capsys):
    d = _cli_json(capsys, "patrol", "--trials", "3", "--seed", "2", "--workers", "2")
    keys = ("correct", "out_of_position", "incorrect_heading", "incorrect_both")
    assert all(isinstance(d[k], int) for k in keys)
    assert sum(d[k] for k in keys) == d["trials"] == 3


def test_squat_variants(capsys):
    d = _cli_json(capsys, "squat", "--seed", "2")
    for v in ("foot_forward", "naive"):
        c = d["variants"][v]
        assert c["tests"] == 33
        assert c["held"] + c["shot_forward"] + c["neither"] == 33
    assert d["coverage"]["goal_width_mm"] == 1400.0


@pytest.mark.parametrize("stance, body_mm", [("squat", 340.0), ("sit", 200.0), ("stand", 200.0)])
def test_stance_coverage_is_measured_by_rolling_balls(stance, body_mm):
    """A ball is stopped while any part of it meets the body: ball centres are blocked over
    the report's body width (§5.2: squat 340 mm, sit/stand 200 mm) plus one ball diameter,
    sampled every 5 mm. Computed from the report's widths, not from the simulator's."""
    from offnao.eval.motion import COVERAGE_STEP_MM, coverage
    from replay.core.field import SPL2011
    c = coverage()[stance]
    reach = body_mm / 2 + SPL2011.ball_radius_mm
    expected = 2 * COVERAGE_STEP_MM * math.floor(reach / COVERAGE_STEP_MM)
    assert c["one_band"] and c["width_mm"] == expected
    assert c["goal_pct"] == round(100 * expected / 1400.0, 1)


def test_teamball(capsys):
    d = _cli_json(capsys, "teamball", "--runs", "1", "--seconds", "5", "--seed", "2")
    w = d["with_team_ball"]["head_bearing"]
    assert d["frames"] == 150 and 0.0 <= w["within_10deg_pct"] <= 100.0
    assert d["without_team_ball"]["estimate_bearing"]["frames_with_estimate"] == 0  # R2 is blind
    # §5.1: with the team ball alone, R2's head follows the ball far better than a fixed head
    fixed = d["without_team_ball"]["head_bearing_fixed_ahead"]
    assert w["mean_err_deg"] < fixed["mean_err_deg"] / 2
    assert w["within_10deg_pct"] > fixed["within_10deg_pct"]


@pytest.fixture(scope="module")
def small_modes():
    return run_experiment("modes", EvalOptions(seed=2, logs=1))


@pytest.fixture(scope="module")
def small_filters():
    return run_experiment("filters", EvalOptions(seed=2, logs=1))


def test_modes_shape(small_modes):
    d = small_modes
    for key in ("no_bias", "bias"):
        for preset in ("seed", "physical", "imm"):
            m = d["stance_bias"][key][preset]
            assert 0.0 <= m["accuracy_pct"] <= 100.0
            k = m["kick_delay_ms"]
            assert k["detected"] + k["missed"] == k["kicks"] >= 1  # the penalty log has a kick
            assert isinstance(m["flicker"], int)
    assert d["thresholds"]["seed"] == pytest.approx(3.5e-3)


def test_filters_rmse(small_filters):
    d = small_filters
    expected = {"raw", "seed", "physical", "imm"} | ({"filterpy"} if "reference" in d["filterpy"] else set())
    assert set(d["rmse_mm"]) == expected
    assert all(v > 0 for v in d["rmse_mm"].values())
    assert d["rmse_mm"]["physical"] < d["rmse_mm"]["raw"]  # a filter beats raw detections upright
    assert d["rmse_mm"]["imm"] < d["rmse_mm"]["raw"]
    assert len(set(d["samples"].values())) == 1  # the same frames for every estimator


def test_report_files(tmp_path, penalty3, small_modes, small_filters):
    import matplotlib.pyplot as plt  # the [report] extra, installed by make

    from offnao.eval.report import write_report
    patrol = run_experiment("patrol", EvalOptions(seed=2, trials=2))
    paths = write_report({"penalty": penalty3, "patrol": patrol, "modes": small_modes,
                          "filters": small_filters}, tmp_path)
    md, html = (tmp_path / "report.md").read_text(), (tmp_path / "report.html").read_text()
    for png in ("error_over_time.png", "mode_timeline.png", "goalie_positions.png", "save_map.png"):
        assert png in paths
        img = plt.imread(tmp_path / png)
        assert img.ndim == 3 and img.shape[0] > 100 and img.shape[1] > 100
        assert png in md and png in html
    assert f"saved {penalty3['saved']} of {penalty3['shots']}" in md and "<pre>" in html


def test_sweep_penalty(capsys):
    d = _cli_json(capsys, "sweep", "--experiment", "penalty", "--shots", "2", "--seed", "2",
                  "--set", "behaviour.penalty_confirm_frames=3,7")
    assert [r["setting"] for r in d["rows"]] == ["behaviour.penalty_confirm_frames=3",
                                                 "behaviour.penalty_confirm_frames=7"]
    assert all(r["shots"] == 2 for r in d["rows"])


def test_user_errors_exit_2(capsys):
    assert main(["eval", "penalty", "--shots", "1", "--set", "filters.nope=1"]) == 2
    assert main(["eval", "penalty", "--report", "x"]) == 2
    assert main(["eval", "penalty", "--shots", "0"]) == 2
    assert "error" in capsys.readouterr().err
