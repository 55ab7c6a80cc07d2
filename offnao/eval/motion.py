"""§5.2's centre-squat test (``eval squat``) and §5.1's blind-robot test (``eval teamball``)."""

from __future__ import annotations

import math
from typing import Any

from offnao.eval.runner import EvalOptions, trial_seed, unit_log
from offnao.pipeline.simulate import simulate
from replay.core.field import SPL2011
from replay.core.geometry import wrap
from sim2d.config import SimConfig
from sim2d.world import World

REPORT_SQUAT = {"foot_forward": {"tests": 33, "held": 0, "shot_forward": 5}}
REPORT_COVERAGE = {"squat": (340.0, 24.2), "sit": (200.0, 14.2)}
WITHIN_DEG = 10.0


COVERAGE_STEP_MM = 5.0        # lateral spacing of the rolled balls
COVERAGE_SPEED_MM_S = 1500.0  # a shot at the goalie's line


def _blocks(stance: str, offset_mm: float) -> bool:
    """Roll a ball straight at a goalie settled in ``stance`` (at the origin, facing +x),
    ``offset_mm`` to its left; True if the goalie stops or deflects it (it does not pass
    the goalie's line on its own path)."""
    world = World(SimConfig())
    world.add_robot(1, 0.0, 0.0, 0.0, stance)
    world.place_ball(1000.0, offset_mm, -COVERAGE_SPEED_MM_S, 0.0)
    for _ in range(90):                                  # 3 s: it arrives in ~0.7 s
        world.step(1.0 / 30.0)
        x, y = world.ball_xy
        if x < -400.0:                                   # passed the goalie
            return abs(y - offset_mm) > 1.0              # ... unless it was deflected
    return True                                          # stopped (or sent back) by the body


def coverage() -> dict[str, Any]:
    """Measured, not read off the body constants: the width of the goalie's line in which a
    rolled ball is stopped or deflected, per stance, and that width's share of the goal.
    Balls are rolled every ``COVERAGE_STEP_MM`` across +-400 mm; the blocked offsets form one
    band (checked), whose width is counted between the first and last blocked ball centre."""
    goal = 2.0 * SPL2011.goal_post_y_mm
    offsets = [COVERAGE_STEP_MM * k for k in range(-80, 81)]
    out: dict[str, Any] = {"method": f"balls rolled at {COVERAGE_SPEED_MM_S:g} mm/s every {COVERAGE_STEP_MM:g} mm "
                                     "across the goalie's line; width between the outermost blocked ball centres"}
    for stance in ("squat", "sit", "stand"):
        hit = [o for o in offsets if _blocks(stance, o)]
        band = bool(hit) and len(hit) == round((hit[-1] - hit[0]) / COVERAGE_STEP_MM) + 1
        w = (hit[-1] - hit[0]) if hit else 0.0
        out[stance] = {"width_mm": w, "goal_pct": round(100.0 * w / goal, 1), "one_band": band,
                       "blocked_from_mm": hit[0] if hit else None, "blocked_to_mm": hit[-1] if hit else None}
    out["goal_width_mm"] = goal
    return out


def squat_unit(spec: dict) -> dict:
    with unit_log(spec, f"squat-{spec['variant']}") as path:
        res = simulate("squat", seed=spec["seed"], out=path, variant=spec["variant"])
    return {"trials": res.trials, "sim_s": res.sim_seconds}


def squat(opts: EvalOptions) -> dict[str, Any]:
    specs = [{"variant": v, "seed": opts.seed} for v in ("foot_forward", "naive")]
    outs = opts.map(squat_unit, specs, desc="eval squat")
    variants = {}
    for spec, o in zip(specs, outs):
        rows = o["trials"]
        by_off: dict[str, dict[str, int]] = {}
        for t in rows:
            k = f"{t['offset_mm']:+.0f}"
            by_off.setdefault(k, {"held": 0, "shot_forward": 0, "neither": 0})[t["outcome"]] += 1
        variants[spec["variant"]] = {"tests": len(rows), "held": sum(t["outcome"] == "held" for t in rows),
                                     "shot_forward": sum(t["outcome"] == "shot_forward" for t in rows),
                                     "neither": sum(t["outcome"] == "neither" for t in rows),
                                     "by_offset_mm": by_off}
    return {"experiment": "squat", "seed": opts.seed, "variants": variants, "coverage": coverage(),
            "report": {"variants": REPORT_SQUAT,
                       "coverage": {k: {"width_mm": w, "goal_pct": p} for k, (w, p) in REPORT_COVERAGE.items()}}}


def squat_table(d: dict) -> str:
    lines = [f"§5.2 centre-squat test: ball at 3 cm intervals, 3 tries each, seed {d['seed']}",
             f"{'Transition':14}{'tests':>7}{'held':>7}{'shot fwd':>10}{'neither':>9}"]
    for v in ("foot_forward", "naive"):
        c = d["variants"][v]
        lines.append(f"{v:14}{c['tests']:>7}{c['held']:>7}{c['shot_forward']:>10}{c['neither']:>9}")
    lines.append(f"{'report (ff)':14}{33:>7}{0:>7}{5:>10}{'':>9}")
    cov = d["coverage"]
    lines.append(f"coverage of the {cov['goal_width_mm']:.0f} mm goal: squat {cov['squat']['width_mm']:.0f} mm "
                 f"({cov['squat']['goal_pct']} %), sit {cov['sit']['width_mm']:.0f} mm ({cov['sit']['goal_pct']} %), "
                 f"stand {cov['stand']['width_mm']:.0f} mm ({cov['stand']['goal_pct']} %) of ball centres stopped; "
                 "report: squat 340 mm (24.2 %), sit/stand 200 mm (14.2 %) of body")
    return "\n".join(lines)


# ---------------------------------------------------------------- team ball


def _head_errors(path: str, robot: int = 3) -> tuple[list[float], list[float]]:
    """Per R2 tick: |head yaw - true ball bearing| and |true bearing| (a head held straight
    ahead: what a blind robot without the team ball has), both in radians."""
    from replay.core import topics as tp
    from replay.io.reader import LogReader
    head_t, truth_b, truth_r = tp.robot_topic(robot, "head"), tp.TRUTH_BALL, tp.truth_robot_topic(robot)
    heads: dict[int, float] = {}
    balls: dict[int, tuple[float, float]] = {}
    poses: dict[int, tuple[float, float, float]] = {}
    for m in LogReader(path, topics=[head_t, truth_b, truth_r]):
        if m.status != "ok":
            continue
        rec = m.record
        if m.topic == head_t:
            heads[m.log_time_ns] = rec.yaw_rad
        elif m.topic == truth_b:
            balls[m.log_time_ns] = (rec.x_mm, rec.y_mm)
        else:
            poses[m.log_time_ns] = (rec.x_mm, rec.y_mm, rec.theta_rad)
    head_err, fixed_err = [], []
    for t in sorted(heads):
        if t not in balls or t not in poses:
            continue
        (bx, by), (x, y, th) = balls[t], poses[t]
        rel = wrap(math.atan2(by - y, bx - x) - th)
        head_err.append(abs(wrap(heads[t] - rel)))
        fixed_err.append(abs(rel))
    return head_err, fixed_err


def teamball_unit(spec: dict) -> dict:
    with unit_log(spec, f"teamball-{spec['index']:04d}") as path:
        res = simulate("teamball", seed=spec["seed"], out=path, preset=spec["preset"],
                           config=spec.get("pipeline"), seconds=spec["seconds"])
        head_err, fixed_err = _head_errors(path)
    return {"team": [t["with_team_ball"] for t in res.trials], "own": [t["without_team_ball"] for t in res.trials],
            "head": head_err, "fixed": fixed_err}


def _stats(errs: list, frames: int) -> dict[str, Any]:
    vals = [e for e in errs if e is not None]
    lim = math.radians(WITHIN_DEG)
    return {"frames_with_estimate": len(vals),
            "mean_err_deg": round(math.degrees(sum(vals) / len(vals)), 2) if vals else None,
            "median_err_deg": round(math.degrees(sorted(vals)[len(vals) // 2]), 2) if vals else None,
            "within_10deg_pct": round(100.0 * sum(v <= lim for v in vals) / frames, 1) if frames else 0.0}


def teamball(opts: EvalOptions) -> dict[str, Any]:
    specs = [{"seed": trial_seed(opts.seed, k), "index": k, "seconds": opts.seconds, "preset": opts.preset,
              "pipeline": opts.pipeline} for k in range(opts.runs)]
    outs = opts.map(teamball_unit, specs, desc="eval teamball")
    cat = {k: [v for o in outs for v in o[k]] for k in ("team", "own", "head", "fixed")}
    n = len(cat["team"])
    nh = len(cat["head"])
    return {"experiment": "teamball", "seed": opts.seed, "runs": opts.runs, "seconds_per_run": opts.seconds,
            "frames": n,
            "with_team_ball": {"estimate_bearing": _stats(cat["team"], n), "head_bearing": _stats(cat["head"], nh)},
            "without_team_ball": {"estimate_bearing": _stats(cat["own"], n),
                                  "head_bearing_fixed_ahead": _stats(cat["fixed"], nh)},
            "report": "R2 moved its head to follow the ball despite not seeing it (qualitative, §5.1)"}


def teamball_table(d: dict) -> str:
    w, wo = d["with_team_ball"], d["without_team_ball"]

    def f(s):
        m = "n/a" if s["mean_err_deg"] is None else f"{s['mean_err_deg']:.1f}"
        return f"{m:>10}{s['within_10deg_pct']:>12.1f}{s['frames_with_estimate']:>10}"

    return "\n".join([
        f"§5.1 blind R2: {d['runs']} runs x {d['seconds_per_run']:g} s, {d['frames']} frames, seed {d['seed']}",
        f"{'R2 bearing to the ball':40}{'mean deg':>10}{'<=10 deg %':>12}{'frames':>10}",
        f"{'with team ball: head':40}" + f(w["head_bearing"]),
        f"{'with team ball: team-ball estimate':40}" + f(w["estimate_bearing"]),
        f"{'without team ball: own estimate':40}" + f(wo["estimate_bearing"]),
        f"{'without team ball: head held ahead':40}" + f(wo["head_bearing_fixed_ahead"]),
        "report: R2 followed the ball with its head (no numbers given)"])
