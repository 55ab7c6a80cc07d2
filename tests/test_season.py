"""Replays in parallel: --jobs over one log's robots gives exactly what one process gives,
several logs (a season) report per log and in total, and --dask runs the tasks on the
cluster's workers (not here)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from offnao.cli.season import GOALIE_TICK_COST, Task, robot_cost, robot_groups, run_tasks

OFFNAO = str(Path(sys.executable).with_name("offnao"))


def run(*args, timeout=300):
    return subprocess.run([OFFNAO, *map(str, args)], capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("season")
    match, pen = d / "match.mcap", d / "pen.mcap"
    assert run("sim", "match", "--minutes", "0.4", "--seed", 3, "--out", match).returncode == 0
    assert run("sim", "penalty", "--shots", 2, "--seed", 4, "--out", pen).returncode == 0
    return match, pen


WHAT_IF = ("--set", "behaviour.dive_distance_mm=1000", "--set", "filters.imm_kick_rate_per_s=2")


def test_jobs_split_by_robot_equals_one_process_exactly(logs):
    match, _ = logs
    one = run("replay", match, "--diff", *WHAT_IF, "--json")
    two = run("replay", match, "--diff", *WHAT_IF, "--json", "--jobs", 2)
    assert one.returncode == two.returncode == 0, one.stderr + two.stderr
    a, b = json.loads(one.stdout), json.loads(two.stdout)
    assert a["summary"]["robots"] == [1, 2, 3]
    assert a["diff"]["differing_frames"] > 0          # the what-if changes something to merge
    assert a == b


def test_jobs_check_names_the_same_first_mismatch(logs):
    match, _ = logs
    one = run("replay", match, "--check", "--set", "filters.imm_kick_rate_per_s=2")
    two = run("replay", match, "--check", "--set", "filters.imm_kick_rate_per_s=2", "--jobs", 3)
    assert one.returncode == two.returncode == 1
    assert one.stdout == two.stdout and "mismatch at robot" in one.stdout


def test_a_season_reports_each_log_and_the_total(logs):
    match, pen = logs
    season = run("replay", match, pen, "--diff", *WHAT_IF, "--json", "--jobs", 2)
    assert season.returncode == 0, season.stderr
    d = json.loads(season.stdout)
    singles = [json.loads(run("replay", p, "--diff", *WHAT_IF, "--json").stdout) for p in (match, pen)]
    assert [e["log"] for e in d["logs"]] == [str(match), str(pen)]
    for e, s in zip(d["logs"], singles):
        assert e["summary"] == s["summary"] and e["diff"] == s["diff"]
    assert d["total"]["differing"] == sum(s["diff"]["differing_frames"] for s in singles)
    assert d["total"]["decisions"] == sum(s["diff"]["decisions"] for s in singles)
    assert d["total"]["runs"] == sum(len(s["diff"]["runs"]) for s in singles)
    text = run("replay", match, pen, "--diff", *WHAT_IF)
    assert text.stdout.strip().splitlines()[-1].startswith(f"season: 2 of 2 logs replayed, {d['total']['ticks']} ticks; "
                                                           f"{d['total']['differing']} of {d['total']['decisions']}")


def test_a_bad_log_in_a_season_is_one_warning_and_all_bad_is_exit_2(logs, tmp_path):
    match, _ = logs
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"not an mcap file at all")
    p = run("replay", match, bad, "--json")
    assert p.returncode == 0, p.stderr
    assert p.stderr.count("\n") == 1 and f"{bad}: not replayed:" in p.stderr
    d = json.loads(p.stdout)
    assert d["total"] == {**d["total"], "logs": 2, "replayed": 1} and "error" in d["logs"][1]
    p = run("replay", bad, tmp_path / "missing.mcap")
    assert p.returncode == 2 and "no log could be replayed" in p.stderr


@pytest.mark.parametrize("extra", [("--rrd", "x.rrd"), ("--video", "x.mp4"), ("--mcap", "x.mcap"), ("--serve",)])
def test_several_logs_refuse_exports_before_reading(logs, tmp_path, extra):
    match, pen = logs
    p = subprocess.run([OFFNAO, "replay", str(match), str(pen), *extra], capture_output=True, text=True,
                       timeout=60, cwd=tmp_path)
    assert p.returncode == 2 and "needs one log replayed in one process" in p.stderr
    assert list(tmp_path.iterdir()) == []


def test_robot_groups_deal_round_robin():
    assert robot_groups([3, 1, 2, 5, 4], 2) == [(1, 3, 5), (2, 4)]
    assert robot_groups([1], 4) == [(1,)]
    assert robot_groups([1, 2, 3], 1) == [(1, 2, 3)]


def test_robot_groups_balance_the_goalie_against_the_others():
    """A match's goalie costs more than a striker: with 2 jobs it goes alone, not with robot 3
    (round robin's (1, 3) | (2) made one process do 70 % of the work)."""
    counts = {f"/robot/{r}/vision/ball": 3691 for r in (1, 2, 3)} | {"/robot/1/behaviour": 3691}
    cost = {r: robot_cost(counts, r) for r in (1, 2, 3)}
    assert cost[1] == pytest.approx(GOALIE_TICK_COST * 3691) and cost[2] == cost[3] == 3691
    assert robot_groups([1, 2, 3], 2, cost) == [(1,), (2, 3)]
    # five robots: the goalie and one striker against three strikers (1.5 + 1 against 3)
    five = {r: (1.5 if r == 1 else 1.0) for r in range(1, 6)}
    assert robot_groups(range(1, 6), 2, five) == [(1, 4), (2, 3, 5)]
    # a robot with few ticks is a light one
    assert robot_groups([1, 2, 3], 2, {1: 10.0, 2: 10.0, 3: 1.0}) == [(1, 3), (2,)]
    assert robot_groups([1, 2, 3], 2, {1: 1.0, 2: 10.0, 3: 10.0}) == [(1, 2), (3,)]


def test_dask_runs_every_task_on_the_cluster_workers(logs):
    """On a LocalCluster of 2 worker *processes*: each task reports the process it ran in, and
    that is one of the cluster's workers (a branch that ran them here, or on a local process
    pool, would fail this)."""
    from distributed import Client, LocalCluster

    match, pen = logs
    tasks = [Task(str(p), None, diff=True, overrides=WHAT_IF[1::2]) for p in (match, pen, match)]
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        workers = set(client.run(os.getpid).values())
        out = run_tasks(tasks, dask=client)
    assert len(workers) == 2 and os.getpid() not in workers
    assert all(r.error is None for r in out)
    assert {r.pid for r in out} <= workers
    local = run_tasks(tasks, jobs=1)
    assert [len(r.done.diffs) for r in out] == [len(r.done.diffs) for r in local]
    assert out[0].done.summary.to_dict() == out[2].done.summary.to_dict() == local[0].done.summary.to_dict()


def test_dask_local_from_the_command_line(logs):
    match, pen = logs
    p = run("replay", match, pen, "--diff", *WHAT_IF, "--dask", "local", timeout=600)
    assert p.returncode == 0, p.stderr
    assert "on Dask (local)" in p.stdout.strip().splitlines()[-1]


def test_merge_orders_decisions_by_time_and_keeps_the_earliest_mismatch():
    from offnao.cli.season import TaskResult, merge
    from offnao.inspect.replay_pass import ReplayPass
    from offnao.inspect.summary import ReplaySummary
    from replay.loop.compare import CheckReport, DecisionDiff, Mismatch

    def diff(robot, frame, t):
        return DecisionDiff(robot, frame, t, "sit", "defend", "r0", "dive_left", "defend", "r1")

    def part(robot, times, first_t):
        c = CheckReport(ticks=len(times), mismatches=1,
                        first=Mismatch(robot, 0, first_t, "ball", "x_mm", 1.0, 2.0))
        c.compared["behaviour"] = len(times)
        s = ReplaySummary(ticks=len(times))
        return TaskResult("log", done=ReplayPass(c, s, [], [diff(robot, i, t) for i, t in enumerate(times)]),
                          warnings=["w"], seen_robots={robot})

    m = merge([part(1, [20, 40], 35), part(2, [10, 30], 15)])
    assert [(d.robot, d.time_ns) for d in m.done.diffs] == [(2, 10), (1, 20), (2, 30), (1, 40)]
    assert m.done.check.first.robot == 2 and m.done.check.mismatches == 2
    assert m.done.check.compared["behaviour"] == 4 and m.done.summary.ticks == 4
    assert m.warnings == ["w"] and m.seen_robots == {1, 2}
