"""``offnao bench``: every performance figure in one run, each beside its target, written to
``bench/results.json`` (docs/performance.md). End-to-end figures run the ``offnao`` command
in a fresh process, as a user does; the in-process ones (rendering, filterpy) time only the
part they name."""

from __future__ import annotations

import os
import platform
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any, Callable, Optional

# target per key: (comparison, value); a key whose figure is None is reported as not measured
TARGETS: dict[str, tuple[str, float]] = {
    "replay_ticks_per_s": (">=", 15_000.0),
    "replay_warm_ticks_per_s": (">=", 40_000.0),
    "goalie_only_speedup": (">=", 3.0),
    "jobs2_speedup": (">=", 1.7),
    "speedup_vs_filterpy": (">=", 5.0),
    "render_rrd_s": ("<=", 5.0),
    "render_mp4_fps": (">=", 300.0),
    "sim_realtime_factor": (">=", 50.0),
    "replay_peak_rss_mb_10min": ("<=", 500.0),
    "replay_peak_rss_mb_60min": ("<=", 500.0),
}


def machine() -> dict[str, Any]:
    from importlib.metadata import PackageNotFoundError, version

    import numpy as np
    try:
        ours = version("offnao")
    except PackageNotFoundError:
        ours = "(not installed)"
    from filters import kernels
    return {"cores": os.cpu_count(), "python": platform.python_version(), "numpy": np.__version__,
            "numba": version("numba"), "kernels_compiled": kernels.COMPILED, "kernels_backend": kernels.BACKEND,
            "platform": platform.platform(), "machine": platform.machine(), "offnao": ours}


PACKAGES = ("offnao", "replay", "filters", "behaviour", "sim2d")


def compile_bytecode() -> bool:
    """Compile offnao's packages to bytecode before anything is timed, as pip does when it
    installs a wheel. An editable install compiles nothing, and with PYTHONDONTWRITEBYTECODE
    set every fresh process compiles offnao's modules from source again: ~45 ms of each
    command's start-up on the machine of docs/performance.md ("The latest run"), which a user's
    installed copy does not pay. False when a package could not be compiled (a read-only
    tree: its processes then compile in memory)."""
    import compileall
    import importlib

    ok = True
    for name in PACKAGES:
        ok = bool(compileall.compile_dir(str(Path(importlib.import_module(name).__file__).parent), quiet=1)) and ok
    return ok


def _ticks(run) -> int:
    return int(run.json()["summary"]["ticks"])


def _replay_figures(c, out: dict, notes: dict) -> None:
    from offnao.bench import timing
    cold = timing.offnao("replay", c.match2, "--json")
    warm = timing.offnao("replay", c.match2, "--json")
    n = _ticks(cold)
    out["replay_ticks"] = n
    out["replay_ticks_per_s"] = round(n / cold.wall_s, 1)
    out["replay_warm_ticks_per_s"] = round(_ticks(warm) / warm.wall_s, 1)
    notes["replay_warm_ticks_per_s"] = ("the second run of the same command (no decoded-input cache: "
                                        "only the operating system's file cache is warm)")
    # The ratios compare medians of 3 runs, interleaved: a 3-second run varies by up to 50 % from
    # one run to the next on a shared 2-core VM (one run of --jobs 2 measured 1.01 x where five
    # more gave 1.30-1.34 x; one cold run 5.2 s where the next took 4.0 s).
    singles, goalie, jobs = [cold.wall_s, warm.wall_s], [], []
    for _ in range(3):
        goalie.append(timing.offnao("replay", c.match2, "--robot", 1, "--json"))
        jobs.append(timing.offnao("replay", c.match2, "--jobs", 2, "--json").wall_s)
        if len(singles) < 3:
            singles.append(timing.offnao("replay", c.match2, "--json").wall_s)
    one, goalie_s = statistics.median(singles), statistics.median(g.wall_s for g in goalie)
    out["replay_goalie_only_ticks_per_s"] = round(_ticks(goalie[0]) / goalie_s, 1)
    out["goalie_only_speedup"] = round(one / goalie_s, 2)
    notes["goalie_only_speedup"] = "wall time of all robots over wall time of --robot 1, same log, medians of 3"
    out["jobs2_speedup"] = round(one / statistics.median(jobs), 2)
    notes["jobs2_speedup"] = ("wall time of one process over --jobs 2 (the log's robots on 2 processes), "
                              "same log, end to end, medians of 3")
    # the same on the 10-minute 5-robot match (one run each: ~30 s runs vary less): process start
    # and imports weigh less, and the goalie is one robot of five rather than of three
    all10 = timing.offnao("replay", c.match10, "--json")
    goalie10 = timing.offnao("replay", c.match10, "--robot", 1, "--json")
    jobs10 = timing.offnao("replay", c.match10, "--jobs", 2, "--json")
    out["replay_ticks_per_s_match10"] = round(_ticks(all10) / all10.wall_s, 1)
    out["goalie_only_speedup_match10"] = round(all10.wall_s / goalie10.wall_s, 2)
    notes["goalie_only_speedup_match10"] = "as goalie_only_speedup, on match10 (5 robots), one run each"
    out["jobs2_speedup_match10"] = round(all10.wall_s / jobs10.wall_s, 2)
    notes["jobs2_speedup_match10"] = "as jobs2_speedup, on match10 (5 robots, 10 minutes: start-up weighs less)"


def _in_process_figures(c, out: dict, notes: dict, rounds: int = 3) -> None:
    """Our pipeline and the filterpy one over match2 in this process: one untimed pass first
    (the first replay in a process imports the ball model and loads the compiled kernels,
    which the filterpy pass after it would not pay), then ``rounds`` alternating timed
    passes of each, and the median of each side (the VM's speed drifts within a minute)."""
    from offnao.bench.filterpy_pipeline import filterpy_missing, with_filterpy_ukf
    from offnao.pipeline import open_replay
    from offnao.pipeline.config import load_config

    cfg = load_config(None)

    def rate() -> float:
        t0 = time.perf_counter()
        n = sum(1 for _ in open_replay(c.match2, cfg))
        return n / (time.perf_counter() - t0)

    rate()
    why = filterpy_missing()
    f = cfg.filters
    ours, theirs = [], []
    for _ in range(rounds):
        ours.append(rate())
        if not why:
            with with_filterpy_ukf(f.ukf_alpha, f.ukf_beta, f.ukf_kappa):
                theirs.append(rate())
    out["pipeline_ticks_per_s"] = round(statistics.median(ours), 1)
    if why:
        out["filterpy_pipeline_ticks_per_s"] = out["speedup_vs_filterpy"] = None
        notes["speedup_vs_filterpy"] = why
    else:
        out["filterpy_pipeline_ticks_per_s"] = round(statistics.median(theirs), 1)
        out["speedup_vs_filterpy"] = round(statistics.median(ours) / statistics.median(theirs), 2)
    notes["pipeline_ticks_per_s"] = (f"in one process, the replayer over match2 with the default pipeline: the "
                                     f"median of {rounds} passes after an untimed one")
    notes["speedup_vs_filterpy"] = notes.get("speedup_vs_filterpy", (
        f"in one process, the replayer over match2 with the default pipeline, and with every UKF "
        f"time update served by filterpy's UnscentedKalmanFilter (offnao/bench/filterpy_pipeline.py): "
        f"{rounds} alternating passes of each after an untimed one of ours, median over median"))


def _render_figures(c, out: dict, notes: dict, tmp: Path) -> None:
    from offnao.pipeline import open_replay
    from offnao.pipeline.config import load_config
    from offnao.sinks.rerun.rrd import write_rrd
    from offnao.sinks.video import write_mp4

    cfg = load_config(None)
    results = list(open_replay(c.match10, cfg))
    out["render_ticks"] = len(results)
    t0 = time.perf_counter()
    write_rrd(results, tmp / "bench.rrd", recording_name="bench", config=cfg, field=cfg.behaviour.geometry)
    out["render_rrd_s"] = round(time.perf_counter() - t0, 2)
    t0 = time.perf_counter()
    v = write_mp4(results, tmp / "bench.mp4", field=cfg.behaviour.geometry)
    out["render_mp4_fps"] = round(v.frames / (time.perf_counter() - t0), 1)
    notes["render_rrd_s"] = "write_rrd of match10's replay results (all robots), the replay itself not included"
    notes["render_mp4_fps"] = "write_mp4 of the goalie's ticks of the same results, 960x640 H.264"


def _memory_figures(c, out: dict, notes: dict) -> None:
    from offnao.bench import timing
    # the goalie only (the whole log is still read): the question is whether memory grows with
    # the log's length, and a 60-minute 5-robot replay would take most of the bench's time
    out["replay_peak_rss_mb_10min"] = round(timing.offnao("replay", c.match10, "--robot", 1).peak_rss_mb, 1)
    out["replay_peak_rss_mb_60min"] = round(timing.offnao("replay", c.match60, "--robot", 1).peak_rss_mb, 1)
    notes["replay_peak_rss_mb_10min"] = "offnao replay match10 --robot 1: peak resident memory of that process"
    notes["replay_peak_rss_mb_60min"] = ("offnao replay match60 --robot 1; match60 is match10 six times over "
                                         "(offnao/bench/corpus.py)")


def _micro(out: dict, quick: bool) -> None:
    from offnao.bench import bags, behaviour, evals, filters
    n = 1 if quick else 0
    out["micro"] = {"ball_model_us_per_frame": filters.measure(n or 5), "goalie_step_us": behaviour.measure(n or 7),
                    "bag_decode_us_per_message": bags.measure(n or 3)}
    if not quick:
        out["micro"]["eval_wall_s"] = evals.measure()


def verdicts(out: dict) -> dict[str, Optional[bool]]:
    met: dict[str, Optional[bool]] = {}
    for key, (op, value) in TARGETS.items():
        got = out.get(key)
        met[key] = None if got is None else (got >= value if op == ">=" else got <= value)
    return met


def run_bench(quick: bool, say: Callable[[str], None] = lambda _s: None) -> dict[str, Any]:
    """Every figure; ``say`` reports progress (one line per stage)."""
    out: dict[str, Any] = {"quick": quick, "machine": machine(), "started": time.strftime("%Y-%m-%dT%H:%M:%SZ",
                                                                                          time.gmtime())}
    out["machine"]["bytecode_compiled"] = compile_bytecode()
    notes: dict[str, str] = {}
    t_all = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="offnao-bench-") as d:
        from offnao.bench import corpus
        say("simulating the logs")
        c = corpus.build(Path(d), quick)
        out["sim_realtime_factor"] = round(c.match10_sim_s / c.match10_sim_wall_s, 1) if c.match10_sim_wall_s else None
        from replay.io.background import background_possible
        notes["sim_realtime_factor"] = ("match10: a 5-robot match, simulated seconds over the simulator's wall time; "
                                        + ("the log written by a second process" if background_possible()
                                           else "the log written in-process (one core)"))
        # memory first: on Linux a child's ru_maxrss starts from this process's resident size
        # at the fork, so it is measured before this process holds any replay results
        for what, fn in (("memory", lambda: _memory_figures(c, out, notes)),
                         ("replay", lambda: _replay_figures(c, out, notes)),
                         ("filterpy baseline", lambda: _in_process_figures(c, out, notes, 1 if quick else 3)),
                         ("rendering", lambda: _render_figures(c, out, notes, Path(d)))):
            say(what)
            fn()
        out["logs"] = {p.stem: {"bytes": p.stat().st_size} for p in (c.match2, c.match10, c.match60)}
    say("micro-benchmarks")
    _micro(out, quick)
    out["targets"] = {k: f"{op} {v:g}" for k, (op, v) in TARGETS.items()}
    out["met"] = verdicts(out)
    out["notes"] = notes
    out["wall_s"] = round(time.perf_counter() - t_all, 1)
    return out


def lines(res: dict[str, Any]) -> list[str]:
    rows = [f"offnao bench{' --quick' if res['quick'] else ''}: {res['machine']['cores']} cores, "
            f"Python {res['machine']['python']}, numpy {res['machine']['numpy']} ({res['wall_s']} s)"]
    for key, target in res["targets"].items():
        got, ok = res.get(key), res["met"][key]
        mark = "not measured" if ok is None else ("met" if ok else "NOT met")
        rows.append(f"  {key:28} {('-' if got is None else got)!s:>10}   target {target:<10} {mark}")
    for group, figs in res.get("micro", {}).items():
        rows.append(f"  {group}: " + ", ".join(f"{k} {v}" for k, v in figs.items()))
    return rows
