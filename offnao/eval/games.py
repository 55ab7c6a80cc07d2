"""Tables 5.1 and 5.2 re-staged: ``eval penalty`` and ``eval patrol``.

Trial unit. sim2d's penalty and patrol scenarios run all their shots/trials in one log and
carry the goalie's state (ball filter, behaviour memory, localisation, pose) from one to the
next; they have no "start at shot k" parameter, so shot k of a long run cannot be re-run on
its own. A trial here is therefore **one scenario run of one shot (one patrol trial) seeded
``trial_seed(seed, k)``**: its outcome depends on (seed, k) only, so it is the same whatever
runs it and however many trials there are. ``--chain`` instead runs sim2d's own staging (all
N in one run, seed ``seed``, state carried over, one process).
"""

from __future__ import annotations

from typing import Any

from offnao.eval.runner import EvalOptions, trial_seed, unit_log
from offnao.pipeline.simulate import simulate
from replay.core.field import SPL2011
from sim2d.scenarios.patrol import CATEGORIES
from sim2d.scenarios.penalty import summarise as penalty_summarise

DIRECTIONS = ("left", "centre", "right")
# Table 5.1 (kicks, dives, squats, saved) and Table 5.2 (summed over the six games)
REPORT_PENALTY = {"left": (18, 18, 0, 18), "centre": (2, 1, 1, 2), "right": (20, 20, 0, 19)}
REPORT_PENALTY_SAVED = (39, 40)
REPORT_PATROL = {"trials": 36, "correct": 27, "out_of_position": 6, "incorrect_heading": 1, "incorrect_both": 2}


def _goal_crossings(path: str, goal_x: float) -> list[float]:
    """y of each crossing of the goal line (x decreasing through ``goal_x``) by the true ball."""
    from replay.core import topics as tp
    from replay.io.reader import LogReader
    out, prev = [], None
    for msg in LogReader(path, topics=[tp.TRUTH_BALL]):
        if msg.status != "ok":
            continue
        b = msg.record
        if prev is not None and prev[0] > goal_x >= b.x_mm:
            s = (prev[0] - goal_x) / (prev[0] - b.x_mm)
            out.append(prev[1] + s * (b.y_mm - prev[1]))
        prev = (b.x_mm, b.y_mm)
    return out


def scenario_unit(spec: dict) -> dict:
    """One run of sim2d scenario ``spec['scenario']`` (picklable, top level)."""
    name, n = spec["scenario"], spec["n"]
    kw = {"shots": n} if name == "penalty" else {"trials": n}
    with unit_log(spec, f"{name}-{spec['index']:04d}") as path:
        res = simulate(name, seed=spec["seed"], out=path, preset=spec["preset"],
                           config=spec.get("pipeline"), **kw)
        crossings = _goal_crossings(path, SPL2011.goal_x_mm) if name == "penalty" else []
    trials = res.trials
    for t in trials:
        t["seed"] = spec["seed"]
    if name == "penalty":
        spot = SPL2011.penalty_spot_mm
        for t in trials:  # the launched line extended to the goal line (the goalie stands 80 mm in front)
            t["line_y_mm"] = round(t["aim_y_mm"] * spot / (spot - 80.0), 1)
        if len(trials) == 1:
            t = trials[0]
            t["goal_y_mm"] = round(crossings[0], 1) if (crossings and not t["saved"]) else None
    return {"trials": trials, "wall_s": res.wall_seconds, "sim_s": res.sim_seconds}


def _specs(opts: EvalOptions, scenario: str, n: int) -> list[dict]:
    base = {"scenario": scenario, "preset": opts.preset, "pipeline": opts.pipeline}
    if opts.chain:
        return [{**base, "seed": opts.seed, "n": n, "index": 0}]
    return [{**base, "seed": trial_seed(opts.seed, k), "n": 1, "index": k} for k in range(n)]


def _collect(opts: EvalOptions, scenario: str, n: int) -> tuple[list[dict], float]:
    outs = opts.map(scenario_unit, _specs(opts, scenario, n), desc=f"eval {scenario}")
    trials: list[dict] = []
    for k, o in enumerate(outs):
        for t in o["trials"]:
            t["trial"] = k if not opts.chain else len(trials)
            trials.append(t)
    return trials, sum(o["sim_s"] for o in outs)


def penalty(opts: EvalOptions) -> dict[str, Any]:
    trials, sim_s = _collect(opts, "penalty", opts.shots)
    s = penalty_summarise(trials)
    return {"experiment": "penalty", "seed": opts.seed, "trial_unit": "chain" if opts.chain else "shot",
            "shots": s["shots"], "saved": s["saved"], "by_direction": s["by_direction"],
            "wide": s["wide"], "kicked": sum(t["kicked"] for t in trials),
            "report": {"shots": REPORT_PENALTY_SAVED[1], "saved": REPORT_PENALTY_SAVED[0],
                       "by_direction": {d: dict(zip(("kicks", "dives", "squats", "saved"), v))
                                        for d, v in REPORT_PENALTY.items()}},
            "sim_seconds": round(sim_s, 1), "trials": trials}


def patrol(opts: EvalOptions) -> dict[str, Any]:
    trials, sim_s = _collect(opts, "patrol", opts.trials)
    out: dict[str, Any] = {"experiment": "patrol", "seed": opts.seed,
                           "trial_unit": "chain" if opts.chain else "trial", "trials": len(trials)}
    for c in CATEGORIES:
        out[c] = sum(t["category"] == c for t in trials)
    out["by_region"] = {reg: {c: sum(t["category"] == c for t in trials if t["region"] == reg) for c in CATEGORIES}
                        for reg in ("left", "centre", "right")}
    out["report"] = dict(REPORT_PATROL)
    out["sim_seconds"] = round(sim_s, 1)
    out["trial_results"] = trials
    return out


# ---------------------------------------------------------------- tables


def _row(cells, widths):
    return "  ".join(str(c).rjust(w) if i else str(c).ljust(w) for i, (c, w) in enumerate(zip(cells, widths)))


def penalty_table(d: dict) -> str:
    w = (14, 6, 6, 7, 6, 3, 6, 6, 7, 6)
    lines = [f"Table 5.1 re-staged: penalty goalie, {d['shots']} shots, seed {d['seed']} "
             f"(trial unit: {d['trial_unit']})",
             " " * 16 + "-" * 10 + " ours " + "-" * 12 + "     " + "-" * 9 + " report " + "-" * 11,
             _row(("Kick direction", "Kicks", "Dives", "Squats", "Saved", "|", "Kicks", "Dives", "Squats", "Saved"), w)]
    for k in DIRECTIONS:
        o, rep = d["by_direction"][k], d["report"]["by_direction"][k]
        lines.append(_row((k.capitalize(), o["kicks"], o["dives"], o["squats"], o["saved"], "|",
                           rep["kicks"], rep["dives"], rep["squats"], rep["saved"]), w))
    tot = {c: sum(d["by_direction"][k][c] for k in DIRECTIONS) for c in ("kicks", "dives", "squats")}
    lines.append(_row(("Total", tot["kicks"], tot["dives"], tot["squats"], d["saved"], "|", 40, 39, 1, 39), w))
    wide = f"; {d['wide']} of them wide of the posts (not a goal, counted as saved)" if d.get("wide") else ""
    lines.append(f"saved {d['saved']} of {d['shots']}{wide} (report: 39 of 40)")
    return "\n".join(lines)


def patrol_table(d: dict) -> str:
    names = {"correct": "Correct", "out_of_position": "Out of position", "incorrect_heading": "Incorrect heading",
             "incorrect_both": "Incorrect position & heading"}
    lines = [f"Table 5.2 re-staged: goalie patrol, {d['trials']} trials, seed {d['seed']} "
             f"(trial unit: {d['trial_unit']})", _row(("Category", "ours", "report"), (28, 6, 7))]
    for c in CATEGORIES:
        lines.append(_row((names[c], d[c], d["report"][c]), (28, 6, 7)))
    lines.append(_row(("Total", d["trials"], d["report"]["trials"]), (28, 6, 7)))
    lines.append(f"correct {d['correct']} of {d['trials']} (report: 27 of 36)")
    return "\n".join(lines)
