"""``offnao replay LOG... [--jobs N] [--dask ADDRESS|local]``: several logs (a season), or one
log's robots, replayed in parallel, and what a change alters in each log and in total.

Each task is `replay_task`, a plain function of a picklable `Task`, run on local processes
(``--jobs N``) or a Dask cluster (``--dask``), one task per log (or per group of robots); the
parent merges what they return. Splitting one log by robot is exact only when each robot's
replay reads nothing of the others', i.e. with the logged team packets (``--team logged``)."""

from __future__ import annotations

import argparse
import json
import os
from dataclasses import dataclass, field
from typing import Any, Optional, Sequence

from offnao.errors import UserError, printable, warn
from offnao.inspect.replay_pass import ReplayPass
from offnao.inspect.summary import ReplaySummary
from replay.core.errors import ConfigError, LogError
from replay.io.reader import summary_counts
from replay.loop.compare import CheckReport


@dataclass(frozen=True)
class Task:
    log: str                               # an offnao log or a bag (imported in the task)
    robots: Optional[tuple[int, ...]]      # None: every robot
    preset: Optional[str] = None
    config: Optional[str] = None
    overrides: tuple[str, ...] = ()
    team: str = "logged"
    diff: bool = False
    against: str = "logged"
    profile: Optional[str] = None
    player: Optional[tuple[int, ...]] = None
    name: Optional[str] = None             # what the user called the log (warnings name it), default `log`


@dataclass
class TaskResult:
    log: str
    error: Optional[str] = None            # one line: the log could not be replayed
    done: Optional[ReplayPass] = None
    warnings: list[str] = field(default_factory=list)
    seen_robots: set[int] = field(default_factory=set)
    pid: int = 0                           # the process that ran it (the tests check where tasks ran)


def replay_task(t: Task) -> TaskResult:
    """One replay pass of ``t``, in whichever process runs it."""
    from offnao.cli.args import cleanup_imported, replayer_from_args
    from offnao.inspect.replay_pass import replay_pass

    args = argparse.Namespace(log=t.log, preset=t.preset, config=t.config, overrides=list(t.overrides),
                              robot=list(t.robots) if t.robots else None, team=t.team, profile=t.profile,
                              player=list(t.player) if t.player else None)
    try:
        rp = replayer_from_args(args)
        done = replay_pass(rp, label=f"replay {os.path.basename(t.log)}", diff=t.diff, against=t.against)
        return TaskResult(t.name or t.log, done=done, warnings=rp.warnings.lines(t.name or t.log),
                          seen_robots=set(rp.seen_robots), pid=os.getpid())
    except (LogError, ConfigError, UserError, OSError) as e:
        return TaskResult(t.name or t.log, error=str(e), pid=os.getpid())
    finally:
        cleanup_imported()


def merge(parts: Sequence[TaskResult]) -> TaskResult:
    """The robots of one log replayed apart, as if replayed together: counts add, the first
    mismatch is the earliest, decision diffs in time order."""
    errors = [p for p in parts if p.error]
    if errors:
        return errors[0]
    if len(parts) == 1:
        return parts[0]
    summary = ReplaySummary()
    check = CheckReport()
    diffs: list = []
    their = 0
    for p in parts:
        assert p.done is not None
        summary.merge(p.done.summary)
        check.merge(p.done.check)
        diffs.extend(p.done.diffs)
        their += p.done.their_compared
    diffs.sort(key=lambda d: (d.time_ns, d.robot, d.frame))
    warnings = list(dict.fromkeys(w for p in parts for w in p.warnings))
    seen = set().union(*(p.seen_robots for p in parts))
    return TaskResult(parts[0].log, done=ReplayPass(check, summary, [], diffs, their), warnings=warnings,
                      seen_robots=seen, pid=parts[0].pid)


def local_cluster(workers: int) -> Any:
    """A Dask LocalCluster of ``workers`` worker processes (one thread each) and its client."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise UserError("--dask needs dask distributed: pip install 'dask[distributed]'") from None
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
    return Client(cluster)


def run_tasks(tasks: Sequence[Task], *, jobs: int = 1, dask: Any = None) -> list[TaskResult]:
    """``[replay_task(t) for t in tasks]`` on ``jobs`` processes or a Dask cluster, in order."""
    from offnao.eval.runner import run_units

    if dask == "local":
        client = local_cluster(max(2, jobs))
        try:
            return run_units(replay_task, tasks, dask=client, desc="logs")
        finally:
            cluster = client.cluster
            client.close()
            cluster.close()
    return run_units(replay_task, tasks, workers=jobs, dask=dask, desc="logs")


# A goalie's tick costs about 1.5 of another robot's: it runs the goalie step as well as the
# ball model (ours: `offnao replay match2 --json --robot N`, 2026-12-23, 2.50 s for the goalie,
# 2.09 and 1.87 s for the strikers, ~1.5 s of it process start-up; the bench's goalie step is
# 44-66 us beside a ~150 us tick)
GOALIE_TICK_COST = 1.5


def robot_cost(counts: dict[str, int], robot: int) -> float:
    """What replaying ``robot`` of a log costs, from its summary's message counts: its ticks,
    weighted by GOALIE_TICK_COST if it logged goalie decisions."""
    ticks = counts.get(f"/robot/{robot}/vision/ball", 0)
    return ticks * (GOALIE_TICK_COST if counts.get(f"/robot/{robot}/behaviour") else 1.0)


def robot_groups(robots: Sequence[int], jobs: int, cost: Optional[dict[int, float]] = None) -> list[tuple[int, ...]]:
    """``robots`` in at most ``jobs`` groups of about equal ``cost`` (robot -> cost; default
    all alike): the costliest first, each onto the group with the least so far (longest
    processing time first). Equal costs deal round robin. Each group's robots ascending."""
    rs = sorted(set(robots))
    n = max(1, min(jobs, len(rs)))
    cost = cost or {}
    groups: list[list[int]] = [[] for _ in range(n)]
    load = [0.0] * n
    for r in sorted(rs, key=lambda r: (-cost.get(r, 1.0), r)):
        k = min(range(n), key=lambda i: (load[i], i))
        groups[k].append(r)
        load[k] += cost.get(r, 1.0)
    return sorted(tuple(sorted(g)) for g in groups if g)


def check_dict(rep: CheckReport) -> dict:
    return {"ok": rep.passed, "mismatches": rep.mismatches, "compared": rep.compared,
            "not_compared": rep.missing_logged, "first": rep.first.line() if rep.first else None,
            "summary": rep.summary()}


def run_starts(diffs) -> list[tuple[int, int]]:
    """(robot, frame) where each run of consecutive differing ticks begins: the points where
    a what-if first diverges (the ticks after it follow a world that did not respond to the
    new decision, since replay is open loop)."""
    starts, last = [], {}
    for d in diffs:
        if last.get(d.robot) != d.frame - 1:
            starts.append((d.robot, d.frame))
        last[d.robot] = d.frame
    return starts


def diff_line(n_diff: int, total: int, starts: list[tuple[int, int]], whose: str = "the logged ones") -> str:
    first = f"; they start at frames {', '.join(f'{r}:{f}' for r, f in starts[:8])}" if starts else ""
    more = f" and {len(starts) - 8} more" if len(starts) > 8 else ""
    return (f"diff: {n_diff} of {total} decisions differ from {whose}, "
            f"in {len(starts)} runs{first}{more} (robot:frame)")


def _task(args, log: str, robots, name=None) -> Task:
    return Task(log=log, robots=tuple(robots) if robots else None, preset=args.preset, config=args.config,
                overrides=tuple(args.overrides), team=args.team, diff=args.diff, against=args.against,
                profile=args.profile, player=tuple(args.player) if args.player else None, name=name)


def replay_split(args, rp):
    """One log's robots on ``--jobs`` processes, merged as if replayed together."""
    counts = summary_counts(rp.path) or {}
    robots = sorted({int(t.split("/")[2]) for t in counts if t.startswith("/robot/") and t.endswith("/vision/ball")
                     and t.split("/")[2].isdigit()})
    if args.robot:
        robots = [r for r in robots if r in set(args.robot)] or list(args.robot)
    groups = robot_groups(robots, args.jobs, {r: robot_cost(counts, r) for r in robots}) or [tuple(args.robot or ())]
    parts = run_tasks([_task(args, rp.path, g, name=args.log) for g in groups], jobs=args.jobs)
    res = merge(parts)
    if res.error:
        raise UserError(res.error)
    return res.done, res.warnings, res.seen_robots


def run_season(args) -> int:
    from offnao.pipeline.config import load_config
    load_config(args.preset, args.config, args.overrides)          # a bad option stops here, once
    results = run_tasks([_task(args, log, args.robot) for log in args.logs], jobs=args.jobs, dask=args.dask)
    entries, lines = [], []
    total = {"logs": len(results), "replayed": 0, "ticks": 0, "decisions": 0, "differing": 0, "runs": 0,
             "mismatches": 0}
    failed_check = False
    for res in results:
        if res.error:
            warn(f"{res.log}: not replayed: {res.error}")
            entries.append({"log": res.log, "error": res.error})
            continue
        for w in res.warnings:
            warn(w)
        done = res.done
        total["replayed"] += 1
        total["ticks"] += done.summary.ticks
        e: dict = {"log": res.log, "summary": done.summary.to_dict()}
        lines.append(f"{res.log}: {done.summary.line()}")
        if args.check or args.diff:
            e["check"] = check_dict(done.check)
            total["mismatches"] += done.check.mismatches
            failed_check |= not done.check.passed
            if args.check:
                lines.append(f"{res.log}: {done.check.summary()}")
        if args.diff:
            starts = run_starts(done.diffs)
            n = done.check.compared["behaviour"]
            e["diff"] = {"differing_frames": len(done.diffs), "decisions": n,
                         "frames": [d.__dict__ for d in done.diffs],
                         "runs": [{"robot": r, "frame": f} for r, f in starts]}
            total["decisions"] += n
            total["differing"] += len(done.diffs)
            total["runs"] += len(starts)
            lines.append(f"{res.log}: {diff_line(len(done.diffs), n, starts)}")
        entries.append(e)
    if total["replayed"] == 0:
        raise UserError(f"no log could be replayed (first: {entries[0]['log']}: {entries[0]['error']})")
    where = f" on Dask ({args.dask})" if args.dask else (f" on {args.jobs} processes" if args.jobs > 1 else "")
    head = f"season: {total['replayed']} of {total['logs']} logs replayed{where}, {total['ticks']} ticks"
    if args.diff:
        head += (f"; {total['differing']} of {total['decisions']} decisions differ, in {total['runs']} runs, "
                 f"in {sum(1 for e in entries if e.get('diff', {}).get('differing_frames'))} logs")
    if args.check:
        head += f"; {total['mismatches']} mismatching outputs"
    lines.append(head)
    if args.json:
        print(json.dumps({"logs": entries, "total": total}, sort_keys=True, default=str), flush=True)
    else:
        print("\n".join(printable(line) for line in lines), flush=True)
    return 1 if args.check and failed_check else 0
