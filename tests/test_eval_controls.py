"""Negative controls for ``offnao eval``: runs whose outcome is known before they run.

A goalie that never blocks must concede every shot that is on target and clear of its body,
a sweep must run each row with that row's setting, and ``--dask`` / ``--workers`` must
actually run trials elsewhere (in other processes) with the serial results.

The expected penalty outcomes come from the shot geometry, re-derived here from the staging
documented in sim2d/scenarios/penalty.py (trial k of seed s: a one-shot run seeded
``SeedSequence([s, k])``'s first 32-bit word, shot 0 drawn from ``default_rng([that, 0, 2000])``),
not from the simulation.
"""

import json
import math
import os

import numpy as np
import pytest

from offnao.cli.main import main
from offnao.eval.experiments import run_experiment
from offnao.eval.games import scenario_unit
from offnao.eval.runner import EvalOptions
from offnao.pipeline.config import load_config
from replay.core.field import SPL2011

SEED, SHOTS = 2, 7
NO_BLOCK = ["behaviour.penalty_dive_distance_mm=0", "behaviour.penalty_squat_distance_mm=0"]

# spl2011 (the penalty scenario's field): goal line, spot, posts, ball
GOAL_X = -SPL2011.length_mm / 2                       # -3000
SPOT_X = GOAL_X + SPL2011.penalty_spot_mm              # -1200
GOALIE_X = GOAL_X + 80.0                               # where the goalie is placed
GOALIE_FRONT_X = GOALIE_X + 50.0                       # its standing box reaches 50 mm forward (sim2d/bodies.py)
BODY_HALF_Y = 100.0                                    # stand and sit boxes are 200 mm wide
BALL_R = SPL2011.ball_radius_mm
POST_IN = SPL2011.goal_post_y_mm - SPL2011.post_radius_mm   # inner edge of a post
POST_OUT = SPL2011.goal_post_y_mm + SPL2011.post_radius_mm  # outer edge
MARGIN = 15.0


def _shot(seed: int, k: int) -> dict:
    """Trial k's shot, re-drawn from the documented staging: the line's y at the goalie's
    x, at its front and on the goal line, and its class: 'goal' (between the posts with the
    whole ball clear of posts and goalie), 'wide' (the whole ball outside the posts) or '?'."""
    s = int(np.random.SeedSequence([seed & 0xFFFFFFFF, k]).generate_state(1)[0])
    rng = np.random.default_rng([s, 0, 2000])
    side = 1.0 if rng.random() < 0.5 else -1.0
    ty = side * float(rng.uniform(200.0, 650.0))
    rng.uniform(1700.0, 2300.0)  # the speed (>= 1700 mm/s: rolls ~3.6 m at 400 mm/s^2, past the goal line)
    a = math.atan2(ty, GOAL_X - SPOT_X) + 0.04 * float(rng.standard_normal())
    slope = math.tan(a)
    y_goalie, y_front, y_line = ((x - SPOT_X) * slope for x in (GOALIE_X, GOALIE_FRONT_X, GOAL_X))
    if abs(y_line) > POST_OUT + BALL_R + MARGIN:
        cls = "wide"
    elif abs(y_line) < POST_IN - BALL_R - MARGIN and abs(y_front) > BODY_HALF_Y + BALL_R + MARGIN:
        cls = "goal"
    else:
        cls = "?"
    return {"y_goalie": y_goalie, "y_line": y_line, "cls": cls}


EXPECTED = [_shot(SEED, k) for k in range(SHOTS)]


def test_the_chosen_shots_are_unambiguous():
    # the seed is chosen so that every shot is a clear goal or clearly wide; with 1 wide and
    # 6 goals the counts below are exact and neither 0 nor all
    assert [e["cls"] for e in EXPECTED] == ["wide"] + ["goal"] * 6


@pytest.fixture(scope="module")
def no_block():
    cfg = load_config("physical", overrides=NO_BLOCK)
    assert cfg.behaviour.penalty_dive_distance_mm == 0 and cfg.behaviour.penalty_squat_distance_mm == 0
    return run_experiment("penalty", EvalOptions(seed=SEED, shots=SHOTS, pipeline=cfg))


@pytest.fixture(scope="module")
def normal():
    return run_experiment("penalty", EvalOptions(seed=SEED, shots=SHOTS))


def test_a_goalie_that_never_blocks_concedes_every_clear_shot(no_block):
    d = no_block
    assert d["shots"] == SHOTS and d["kicked"] == SHOTS
    for t, e in zip(d["trials"], EXPECTED):
        assert t["aim_y_mm"] == pytest.approx(e["y_goalie"], abs=0.1), "the re-derived shot is the staged one"
        assert t["goalie_action"] == "none", t
        assert t["on_target"] == (e["cls"] != "wide"), (t, e)
        assert t["saved"] == (e["cls"] == "wide"), (t, e)  # a goal is not a save; a wide shot is
        if not t["saved"]:  # every goal's crossing is in the log (a fast ball's was lost)
            assert t["goal_y_mm"] == pytest.approx(e["y_line"], abs=5.0)
    n_wide = sum(e["cls"] == "wide" for e in EXPECTED)
    assert d["saved"] == d["wide"] == n_wide == 1
    assert sum(v["saved"] for v in d["by_direction"].values()) == 1


def test_the_normal_goalie_saves_more_by_blocking(no_block, normal):
    assert normal["saved"] > no_block["saved"]
    # the extra saves are blocks of shots the goalie that never blocks conceded
    blocked = [t for t, o in zip(normal["trials"], no_block["trials"])
               if t["saved"] and not o["saved"] and t["goalie_action"] in ("dive_left", "dive_right", "squat")]
    assert len(blocked) == normal["saved"] - no_block["saved"] >= 1


def test_sweep_runs_each_row_with_its_setting(capsys):
    assert main(["eval", "sweep", "--experiment", "penalty", "--shots", str(SHOTS), "--seed", str(SEED),
                 "--set", "behaviour.penalty_dive_distance_mm=0,1400",
                 "--set", "behaviour.penalty_squat_distance_mm=0", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["fixed"] == ["behaviour.penalty_squat_distance_mm=0"]
    assert [r["setting"] for r in d["rows"]] == ["behaviour.penalty_dive_distance_mm=0",
                                                 "behaviour.penalty_dive_distance_mm=1400"]
    off, on = d["rows"]
    assert off["shots"] == on["shots"] == SHOTS
    # dive 0 + squat 0 (fixed) is the goalie that never blocks: only the wide shot is "saved"
    assert off["saved"] == sum(e["cls"] == "wide" for e in EXPECTED) == 1
    # the default dive distance blocks the off-centre shots
    assert on["saved"] > off["saved"]


def _unit_with_pid(spec: dict) -> dict:
    return {**scenario_unit(spec), "pid": os.getpid()}


def _specs(n: int) -> list[dict]:
    return [{"scenario": "penalty", "preset": "physical", "pipeline": None,
             "seed": int(np.random.SeedSequence([SEED, k]).generate_state(1)[0]), "n": 1, "index": k}
            for k in range(n)]


def _trials(outs: list[dict]) -> list[dict]:
    return [t for o in outs for t in o["trials"]]


def _serial_trials(normal, n):
    # per-shot trials depend on (seed, k) only, so the first n of the 7-shot run are an n-shot run's
    return [{k: v for k, v in t.items() if k != "trial"} for t in normal["trials"][:n]]


def test_workers_run_trials_in_other_processes_with_the_serial_results(normal):
    outs = EvalOptions(seed=SEED, workers=2).map(_unit_with_pid, _specs(3), desc="test")
    assert _trials(outs) == _serial_trials(normal, 3)  # same results, in spec order
    assert all(o["pid"] != os.getpid() for o in outs), "--workers 2 ran the trials in this process"


def test_dask_process_cluster_runs_the_trials_with_the_serial_results(normal):
    import distributed  # a test dependency (pyproject [test])
    with distributed.LocalCluster(processes=True, n_workers=2, threads_per_worker=1,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        pids = client.run(os.getpid)  # worker address -> pid
        with distributed.get_task_stream(client) as ts:
            d = run_experiment("penalty", EvalOptions(seed=SEED, shots=3, dask=client))
        tasks = [t for t in ts.data if "scenario_unit" in str(t["key"])]
    assert d["trials"] == normal["trials"][:3]
    assert len(tasks) == 3, ts.data
    assert {t["worker"] for t in tasks} <= set(pids)
    assert os.getpid() not in pids.values() and len(set(pids.values())) == 2
