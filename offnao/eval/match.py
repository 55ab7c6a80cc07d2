"""``eval match``: the ball model in match play, per speed class, against the truth.

N simulated matches (``--matches``, ``--minutes`` each; match k seeded ``trial_seed(seed, k)``,
3 v 3, driven online by the physical pipeline) are replayed with each filter preset
(``seed``, ``physical``, ``imm``; ``--set`` overrides apply to all) and compared, for every
robot of ours, with the true ball in that robot's true frame (localisation error is not the
ball model's). References on the same ticks: ``raw`` (each detection, converted to the robot
frame) and ``filterpy`` (filterpy's UKF with the physical moving model, no modes, no gate).

Definitions (docs/eval.md, "match"):

* **position error** at ticks with a detection (the detection's frame): per true-speed class,
  still (< 50 mm/s), slow (50 to < 500), fast (>= 500); RMSE and p50 / p90 / p99.
* **mode accuracy**: at ticks with a detection (as the position error), "moving" iff the true
  speed > 100 mm/s, ticks with a true speed within 50 mm/s of that line excluded; **moving
  recall**: the share of those ticks with a true speed > 300 mm/s called moving. Both are also
  given over every tick (``*_all_ticks_pct``), where a ball kicked while a robot does not see
  it cannot be known to move. The recall is also split by the situation the ball was in
  (``recall_by_situation``: after a kick, re-acquired, deflected, smooth; offnao/eval/situations.py).
* **kick detection delay**: for each kick (the true speed rises above 300 mm/s after at least
  0.5 s under 50 mm/s) that the robot sees within 100 ms after it, the time until its estimate
  says moving (missed if not within 1 s); median and p90.
* **still-ball velocity**: |v| of the reported estimate, and of the moving mode, over ticks
  where the true ball has been still for 0.5 s and was seen in the last 5 frames; p95.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from filters.ball import observation
from filters.config import FilterConfig
from offnao.eval.filter_accuracy import FilterpyPeer
from offnao.eval.runner import EvalOptions, trial_seed, unit_log
from offnao.eval.series import percentile
from offnao.eval.situations import SITUATIONS, STILL_MM_S, situations
from offnao.inspect.truth import truth_ball_rel
from offnao.pipeline import open_replay
from offnao.pipeline.simulate import simulate

PRESETS = ("seed", "physical", "imm")
REFERENCES = ("raw", "filterpy")
CLASSES = {"still": (0.0, STILL_MM_S), "slow": (STILL_MM_S, 500.0), "fast": (500.0, math.inf)}
MOVING_LINE = 100.0
EXCLUDE_BAND = 50.0
RECALL_SPEED = 300.0
STILL_FRAMES = 15
KICK_SEEN_S = 0.1
KICK_WINDOW_S = 1.0
TARGETS = {"rmse_ratio": 0.8, "still_rmse_ratio": 0.5, "accuracy_pct": 97.0, "recall_pct": 90.0,
           "kick_median_ms": 100.0, "still_v_p95": 60.0}


def configs(opts: EvalOptions) -> dict[str, Any]:
    from offnao.pipeline.config import load_config
    return {name: load_config(name, overrides=list(opts.overrides)) for name in PRESETS}


def _collect(path: str, cfg, peer_cfg: FilterConfig, filterpy: bool) -> dict[int, dict[str, list]]:
    """Per robot of ours: one row per tick with truth."""
    rows: dict[int, dict[str, list]] = {}
    peers: dict[int, FilterpyPeer] = {}
    raw_cfg = FilterConfig()
    for res in open_replay(path, cfg):
        truth = truth_ball_rel(res)
        if truth is None:
            continue
        r = rows.setdefault(res.robot, {k: [] for k in (
            "t", "tx", "ty", "tv", "valid", "moving", "ex", "ey", "evx", "evy", "mvx", "mvy", "zx", "zy", "fss",
            "fx", "fy", "p", "fvx", "fvy")})
        b, tick = res.outputs.ball, res.tick
        obs = observation(tick.vision, 0.0, raw_cfg) if tick.vision.seen else None
        tx, ty, tvx, tvy = truth
        r["t"].append(tick.time_ns * 1e-9)
        r["tx"].append(tx)
        r["ty"].append(ty)
        r["tv"].append(math.hypot(tvx, tvy))
        r["fvx"].append(res.truth_ball.vx_mm_s)
        r["fvy"].append(res.truth_ball.vy_mm_s)
        r["valid"].append(b.valid)
        r["moving"].append(b.mode == "moving")
        r["ex"].append(b.x_mm)
        r["ey"].append(b.y_mm)
        r["evx"].append(b.vx_mm_s)
        r["evy"].append(b.vy_mm_s)
        mv = b.moving.x
        r["mvx"].append(mv[2] if len(mv) > 3 else 0.0)
        r["mvy"].append(mv[3] if len(mv) > 3 else 0.0)
        r["zx"].append(obs[0][0] if obs else math.nan)
        r["zy"].append(obs[0][1] if obs else math.nan)
        r["fss"].append(b.frames_since_seen)
        r["p"].append(b.mode_probability if b.mode_probability is not None else math.nan)
        if filterpy:
            peer = peers.setdefault(res.robot, FilterpyPeer(peer_cfg))
            out = peer(tick)
            r["fx"].append(out[0] if out is not None else math.nan)
            r["fy"].append(out[1] if out is not None else math.nan)
        else:
            r["fx"].append(math.nan)
            r["fy"].append(math.nan)
    return {k: {n: np.asarray(v, dtype=float) for n, v in d.items()} for k, d in rows.items()}


def _still_run(v: np.ndarray, frames: int = STILL_FRAMES) -> np.ndarray:
    run, n = np.zeros(len(v), dtype=int), 0
    for i, x in enumerate(v < STILL_MM_S):
        n = n + 1 if x else 0
        run[i] = n
    return run >= frames


def _per_robot(r: dict[str, np.ndarray]) -> dict[str, Any]:
    """Samples and counts of one robot's ticks (summed over robots and matches later)."""
    seen = np.isfinite(r["zx"])
    valid = r["valid"] > 0
    err = {
        "raw": np.hypot(r["zx"] - r["tx"], r["zy"] - r["ty"]),
        "estimate": np.where(valid, np.hypot(r["ex"] - r["tx"], r["ey"] - r["ty"]), np.nan),
        "filterpy": np.hypot(r["fx"] - r["tx"], r["fy"] - r["ty"]),
    }
    out: dict[str, Any] = {"errors": {}}
    for cls, (lo, hi) in CLASSES.items():
        sel = seen & (r["tv"] >= lo) & (r["tv"] < hi)
        out["errors"][cls] = {k: [round(float(x), 1) for x in e[sel] if np.isfinite(x)] for k, e in err.items()}
    moving = r["moving"] > 0
    truth_moving = r["tv"] > MOVING_LINE
    clear = valid & (np.abs(r["tv"] - MOVING_LINE) >= EXCLUDE_BAND)
    fast = valid & (r["tv"] > RECALL_SPEED)
    out["mode"] = {"ticks": int(clear.sum()), "correct": int((clear & (moving == truth_moving)).sum()),
                   "fast": int(fast.sum()), "fast_moving": int((fast & moving).sum()),
                   "seen_ticks": int((clear & seen).sum()),
                   "seen_correct": int((clear & seen & (moving == truth_moving)).sum()),
                   "seen_fast": int((fast & seen).sum()), "seen_fast_moving": int((fast & seen & moving).sum())}
    label = situations(r["t"], r["fvx"], r["fvy"], seen)[fast & seen]
    called = moving[fast & seen]
    out["situations"] = {name: [int((label == k).sum()), int(((label == k) & called).sum())]
                         for k, name in enumerate(SITUATIONS)}
    still = _still_run(r["tv"])
    prev_still = np.concatenate(([False], still[:-1]))
    onsets = np.flatnonzero((r["tv"] > RECALL_SPEED) & prev_still)
    delays, missed, unseen = [], 0, 0
    for i in onsets:
        t0 = r["t"][i]
        near = (r["t"] >= t0) & (r["t"] - t0 <= KICK_SEEN_S)      # seen after the kick, within 100 ms
        if not (near & seen).any():
            unseen += 1
            continue
        win = (r["t"] >= t0) & (r["t"] - t0 <= KICK_WINDOW_S) & moving & valid
        hit = np.flatnonzero(win)
        if hit.size:
            delays.append(round((r["t"][hit[0]] - t0) * 1000.0, 1))
        else:
            missed += 1
    out["kicks"] = {"delays_ms": delays, "missed": missed, "unseen": unseen}
    quiet = still & (r["fss"] <= 5) & valid
    out["still_v"] = {"output": [round(float(x), 1) for x in np.hypot(r["evx"], r["evy"])[quiet]],
                      "moving_mode": [round(float(x), 1) for x in np.hypot(r["mvx"], r["mvy"])[quiet]]}
    return out


def match_unit(spec: dict) -> dict:
    with unit_log(spec, f"match-{spec['index']:04d}") as path:
        res = simulate("match", seed=spec["seed"], out=path, preset="physical", minutes=spec["minutes"])
        out: dict[str, Any] = {"sim_s": res.sim_seconds, "presets": {}}
        for name, cfg in spec["configs"].items():
            rows = _collect(path, cfg, spec["configs"]["physical"].filters, spec["filterpy"] and name == "physical")
            out["presets"][name] = [_per_robot(r) for _, r in sorted(rows.items())]
    return out


def _rmse(xs: list[float]) -> float | None:
    return round(math.sqrt(float(np.mean(np.square(xs)))), 1) if xs else None


def _pct(a: int, b: int) -> float | None:
    return round(100.0 * a / b, 2) if b else None


def combine(parts: list[dict]) -> dict[str, Any]:
    errs: dict[str, dict[str, list]] = {c: {"raw": [], "estimate": [], "filterpy": []} for c in CLASSES}
    mode = {"ticks": 0, "correct": 0, "fast": 0, "fast_moving": 0, "seen_ticks": 0, "seen_correct": 0,
            "seen_fast": 0, "seen_fast_moving": 0}
    delays, missed, unseen, v_out, v_mov = [], 0, 0, [], []
    sit = {name: [0, 0] for name in SITUATIONS}
    for p in parts:
        for name, (n, m) in p["situations"].items():
            sit[name][0] += n
            sit[name][1] += m
        for c in CLASSES:
            for k in errs[c]:
                errs[c][k] += p["errors"][c][k]
        for k in mode:
            mode[k] += p["mode"][k]
        delays += p["kicks"]["delays_ms"]
        missed += p["kicks"]["missed"]
        unseen += p["kicks"]["unseen"]
        v_out += p["still_v"]["output"]
        v_mov += p["still_v"]["moving_mode"]
    classes = {}
    for c, e in errs.items():
        classes[c] = {k: {"ticks": len(v), "rmse": _rmse(v), "p50": percentile(v, 50), "p90": percentile(v, 90),
                          "p99": percentile(v, 99)} for k, v in e.items()}
    return {"classes": classes,
            "accuracy_pct": _pct(mode["seen_correct"], mode["seen_ticks"]),
            "recall_pct": _pct(mode["seen_fast_moving"], mode["seen_fast"]),
            "accuracy_all_ticks_pct": _pct(mode["correct"], mode["ticks"]),
            "recall_all_ticks_pct": _pct(mode["fast_moving"], mode["fast"]), "mode_ticks": mode["seen_ticks"],
            "recall_by_situation": {name: {"ticks": n, "moving": m, "missed": n - m, "recall_pct": _pct(m, n)}
                                    for name, (n, m) in sit.items()},
            "kicks": {"seen": len(delays) + missed, "unseen": unseen, "missed": missed,
                      "median_ms": percentile(delays, 50), "p90_ms": percentile(delays, 90)},
            "still_v": {"samples": len(v_out), "output_p95": percentile(v_out, 95), "moving_mode_p95": percentile(v_mov, 95)}}


def targets(d: dict[str, Any]) -> dict[str, bool]:
    """Which of the issue's targets a preset's results meet."""
    t, c = TARGETS, d["classes"]
    ok = {}
    for cls in CLASSES:
        raw, est = c[cls]["raw"], c[cls]["estimate"]
        ratio = t["still_rmse_ratio"] if cls == "still" else t["rmse_ratio"]
        ok[f"{cls}_rmse"] = bool(raw["rmse"] and est["rmse"] is not None and est["rmse"] <= ratio * raw["rmse"])
        ok[f"{cls}_p99"] = bool(raw["p99"] and est["p99"] is not None and est["p99"] <= raw["p99"])
    ok["accuracy"] = (d["accuracy_pct"] or 0) >= t["accuracy_pct"]
    ok["recall"] = (d["recall_pct"] or 0) >= t["recall_pct"]
    ok["kick_median"] = d["kicks"]["median_ms"] is not None and d["kicks"]["median_ms"] <= t["kick_median_ms"]
    ok["still_v"] = d["still_v"]["output_p95"] is not None and d["still_v"]["output_p95"] <= t["still_v_p95"]
    return ok


def match(opts: EvalOptions) -> dict[str, Any]:
    if opts.matches < 1 or not (opts.minutes > 0 and math.isfinite(opts.minutes)):
        raise ValueError(f"eval match needs at least one match of a positive length "
                         f"(matches {opts.matches}, minutes {opts.minutes})")
    cfgs = configs(opts)
    specs = [{"seed": trial_seed(opts.seed, k), "index": k, "minutes": opts.minutes, "configs": cfgs,
              "filterpy": True} for k in range(opts.matches)]
    outs = opts.map(match_unit, specs, desc="eval match")
    presets = {name: combine([p for o in outs for p in o["presets"][name]]) for name in cfgs}
    for d in presets.values():
        d["targets"] = targets(d)
    return {"experiment": "match", "seed": opts.seed, "matches": opts.matches, "minutes": opts.minutes,
            "sim_seconds": round(sum(o["sim_s"] for o in outs), 1), "presets": presets, "targets": TARGETS}


def match_table(d: dict) -> str:
    lines = [f"eval match: {d['matches']} matches x {d['minutes']} min, seed {d['seed']} "
             f"({d['sim_seconds']:.0f} s simulated); position error at ticks with a detection, mm"]
    head = f"{'speed class':<12}{'estimator':<11}{'ticks':>7}{'RMSE':>8}{'p50':>7}{'p90':>7}{'p99':>8}"
    lines.append(head)
    first = next(iter(d["presets"]))
    for cls in CLASSES:
        rows = [("raw", d["presets"][first]["classes"][cls]["raw"]),
                ("filterpy", d["presets"]["physical"]["classes"][cls]["filterpy"] if "physical" in d["presets"]
                 else None)]
        rows += [(name, p["classes"][cls]["estimate"]) for name, p in d["presets"].items()]
        for name, e in rows:
            if not e or not e["ticks"]:
                continue
            lines.append(f"{cls:<12}{name:<11}{e['ticks']:>7}{e['rmse']:>8.0f}{e['p50']:>7.0f}{e['p90']:>7.0f}"
                         f"{e['p99']:>8.0f}")
    lines.append(f"{'preset':<10}{'accuracy %':>11}{'(all)':>8}{'recall %':>10}{'kick ms':>9}{'p90':>6}"
                 f"{'missed':>8}{'still |v| p95':>15}{'(moving mode)':>15}")
    for name, p in d["presets"].items():
        k, v = p["kicks"], p["still_v"]
        fmt = (lambda x, f=".1f": "-" if x is None else format(x, f))
        lines.append(f"{name:<10}{fmt(p['accuracy_pct']):>11}{fmt(p['accuracy_all_ticks_pct']):>8}{fmt(p['recall_pct']):>10}"
                     f"{fmt(k['median_ms'], '.0f'):>9}{fmt(k['p90_ms'], '.0f'):>6}{k['missed']:>5}/{k['seen']:<3}"
                     f"{fmt(v['output_p95']):>14}{fmt(v['moving_mode_p95']):>15}")
    lines.append("moving recall (seen, > 300 mm/s) by situation, % of ticks (missed): "
                 + ", ".join(SITUATIONS))
    for name, p in d["presets"].items():
        by = p["recall_by_situation"]
        lines.append(f"{name:<10}" + "  ".join(
            f"{s} {'-' if by[s]['recall_pct'] is None else format(by[s]['recall_pct'], '.1f')} "
            f"of {by[s]['ticks']} ({by[s]['missed']})" for s in SITUATIONS))
    for name, p in d["presets"].items():
        miss = [k for k, ok in p["targets"].items() if not ok]
        lines.append(f"{name}: targets met {sum(p['targets'].values())}/{len(p['targets'])}"
                     + (f" (not: {', '.join(miss)})" if miss else ""))
    return "\n".join(lines)
