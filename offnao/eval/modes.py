"""``eval modes``: the dual-mode classification (§3.2.2, §6.1) against the ground truth.

Logs: ``logs`` penalty shots and ``logs`` patrol trials (one-shot/one-trial sim2d runs,
seeds ``trial_seed(seed, k)``, driven by the physical pipeline), each simulated twice: with
sim2d's ``vision.stance_distance_bias`` off and on (§6.1: kinematics calibrated only at the
standing height). Every log is replayed (``replay.Replayer``) with each filter config
(``seed``, ``physical``, ``imm``; user overrides applied to each) and the goalie's ball estimate is
compared with the truth, frame by frame. Definitions: docs/eval.md.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from offnao.eval.runner import EvalOptions, trial_seed, unit_log
from offnao.eval.series import MOVING_MM_S, STILL_FRAMES, percentile, series, still_mask, thin
from offnao.pipeline.simulate import simulate
from sim2d.config import SimConfig, with_overrides

KICK_WINDOW_S = 1.0
REPORT = {"stationary_velocity_mm_s": 30.0, "threshold": 3.5e-3}


def configs(opts: EvalOptions) -> dict[str, Any]:
    from offnao.pipeline.config import apply, parse_override, preset
    out = {}
    for name in ("seed", "physical", "imm"):
        cfg = preset(name)
        for text in opts.overrides:
            cfg = apply(cfg, *parse_override(text))
        out[name] = cfg
    return out


def metrics(s: dict[str, np.ndarray]) -> dict[str, Any]:
    """Counts and samples for one log and one config (summed over logs by ``combine``)."""
    valid = s["valid"] > 0
    truth_moving = s["tspeed"] > MOVING_MM_S
    est_moving = s["moving"] > 0
    still = still_mask(s["tspeed"]) & valid
    n = int(valid.sum())
    correct = int((valid & (est_moving == truth_moving)).sum())
    # kick onsets: truth goes above 50 mm/s after >= 0.5 s still
    delays, missed = [], 0
    prev_still = np.concatenate(([False], still_mask(s["tspeed"])[:-1]))
    onsets = np.flatnonzero(truth_moving & prev_still)
    for i in onsets:
        t0 = s["t"][i]
        hit = np.flatnonzero(est_moving[i:] & valid[i:] & (s["t"][i:] - t0 <= KICK_WINDOW_S))
        if hit.size:
            delays.append(round((s["t"][i + hit[0]] - t0) * 1000.0, 1))
        else:
            missed += 1
    # spurious switches while the true ball is still
    sw = np.concatenate(([False], est_moving[1:] != est_moving[:-1])) & still
    up = np.concatenate(([False], est_moving[1:] & ~est_moving[:-1])) & still
    seen_recently = s["fss"] <= 5
    v = np.hypot(s["mvx"], s["mvy"])[still & seen_recently]
    vo = np.hypot(s["vx"], s["vy"])[still & seen_recently]
    low = s["low"] > 0
    return {"frames": n, "correct": correct,
            "moving_frames": int((valid & truth_moving).sum()),
            "moving_correct": int((valid & truth_moving & est_moving).sum()),
            "still_frames": int(still.sum()), "still_correct": int((still & ~est_moving).sum()),
            "delays_ms": delays, "kicks": int(onsets.size), "missed": missed,
            "flicker": int(up.sum()), "switches_still": int(sw.sum()),
            "flicker_low_stance": int((up & low).sum()),
            "still_speed": [round(float(x), 1) for x in v], "still_out_speed": [round(float(x), 1) for x in vo]}


def modes_unit(spec: dict) -> dict:
    sim = with_overrides(SimConfig(), vision__stance_distance_bias=spec["bias"])
    name = spec["scenario"]
    kw = {"shots": 1} if name == "penalty" else {"trials": 1}
    tag = f"modes-{name}-{'bias' if spec['bias'] else 'nobias'}-{spec['index']:04d}"
    out: dict[str, Any] = {"metrics": {}, "timeline": None}
    with unit_log(spec, tag) as path:
        simulate(name, seed=spec["seed"], out=path, sim_config=sim, preset="physical", **kw)
        for cname, cfg in spec["configs"].items():
            s = series(path, cfg)
            out["metrics"][cname] = metrics(s)
            if spec.get("timeline"):
                tl = out["timeline"] or {"t": thin(s["t"], digits=3), "truth_speed": thin(s["tspeed"]),
                                         "low_stance": thin(s["low"], digits=0)}
                tl[cname] = thin(s["moving"], digits=0)
                tl[f"{cname}_w"] = thin(s["w"], digits=4)
                out["timeline"] = tl
    return out


def combine(parts: list[dict]) -> dict[str, Any]:
    tot: dict[str, Any] = {}
    for k in ("frames", "correct", "moving_frames", "moving_correct", "still_frames", "still_correct",
              "kicks", "missed", "flicker", "switches_still", "flicker_low_stance"):
        tot[k] = sum(p[k] for p in parts)
    delays = [d for p in parts for d in p["delays_ms"]]
    speeds = [v for p in parts for v in p["still_speed"]]
    out_speeds = [v for p in parts for v in p["still_out_speed"]]
    pct = (lambda a, b: round(100.0 * a / b, 1) if b else None)
    return {"accuracy_pct": pct(tot["correct"], tot["frames"]),
            "moving_recall_pct": pct(tot["moving_correct"], tot["moving_frames"]),
            "still_recall_pct": pct(tot["still_correct"], tot["still_frames"]),
            "kick_delay_ms": {"kicks": tot["kicks"], "detected": len(delays), "missed": tot["missed"],
                              "mean": round(float(np.mean(delays)), 1) if delays else None,
                              "median": percentile(delays, 50)},
            "stationary_velocity_mm_s": {"samples": len(speeds), "rms": round(math.sqrt(float(np.mean(np.square(speeds)))), 1)
                                         if speeds else None, "p95": percentile(speeds, 95),
                                         "output_p95": percentile(out_speeds, 95)},
            "flicker": tot["flicker"], "flicker_low_stance": tot["flicker_low_stance"],
            "switches_while_still": tot["switches_still"],
            "still_minutes": round(tot["still_frames"] / 1800.0, 2),
            "flicker_per_min": round(tot["flicker"] / (tot["still_frames"] / 1800.0), 2) if tot["still_frames"] else None,
            "frames": tot["frames"]}


def specs_for(opts: EvalOptions, cfgs: dict[str, Any]) -> list[dict]:
    specs = []
    for bias in (False, True):
        for scen in ("penalty", "patrol"):
            for k in range(opts.logs):
                specs.append({"scenario": scen, "seed": trial_seed(opts.seed, k), "index": k, "bias": bias,
                              "configs": cfgs, "timeline": k == 0 and scen == "patrol"})
    return specs


def run_grid(opts: EvalOptions, cfgs: dict[str, Any]) -> tuple[dict, dict]:
    """Metrics per (bias, config name), and the timelines of the first patrol log."""
    specs = specs_for(opts, cfgs)
    outs = opts.map(modes_unit, specs, desc="eval modes")
    res: dict[str, dict[str, Any]] = {}
    timelines = {}
    for bias in (False, True):
        key = "bias" if bias else "no_bias"
        sel = [o for sp, o in zip(specs, outs) if sp["bias"] == bias]
        res[key] = {c: combine([o["metrics"][c] for o in sel]) for c in cfgs}
        tl = [o["timeline"] for sp, o in zip(specs, outs) if sp["bias"] == bias and o["timeline"]]
        if tl:
            timelines[key] = tl[0]
    return res, timelines


def modes(opts: EvalOptions) -> dict[str, Any]:
    cfgs = configs(opts)
    res, timelines = run_grid(opts, cfgs)
    return {"experiment": "modes", "seed": opts.seed, "logs": {"penalty": opts.logs, "patrol": opts.logs},
            "truth_moving_above_mm_s": MOVING_MM_S, "still_after_frames": STILL_FRAMES,
            "thresholds": {c: cfgs[c].filters.mode_threshold for c in cfgs},
            "stance_bias": res, "report": REPORT, "_plot": {"timelines": timelines}}


def modes_table(d: dict) -> str:
    lines = [f"§3.2.2/§6.1 mode classification vs truth (moving > {d['truth_moving_above_mm_s']:.0f} mm/s), "
             f"{d['logs']['penalty']} penalty + {d['logs']['patrol']} patrol logs, seed {d['seed']}",
             f"{'stance bias':12}{'preset':10}{'acc %':>7}{'mov %':>7}{'still %':>8}{'delay ms':>9}{'missed':>7}"
             f"{'|v| rms':>8}{'|v| p95':>8}{'out p95':>8}{'flicker':>8}{'/min':>6}"]
    for key in ("no_bias", "bias"):
        for c, m in d["stance_bias"][key].items():
            k, v = m["kick_delay_ms"], m["stationary_velocity_mm_s"]
            f = lambda x: "n/a" if x is None else f"{x:g}"  # noqa: E731
            lines.append(f"{('on' if key == 'bias' else 'off'):12}{c:10}{f(m['accuracy_pct']):>7}"
                         f"{f(m['moving_recall_pct']):>7}{f(m['still_recall_pct']):>8}{f(k['median']):>9}"
                         f"{k['missed']:>4}/{k['kicks']:<2}{f(v['rms']):>8}{f(v['p95']):>8}{f(v['output_p95']):>8}{m['flicker']:>8}"
                         f"{f(m['flicker_per_min']):>6}")
    lines.append("|v|: the moving mode's speed while the true ball is still; out p95: the output estimate's")
    lines.append("report: stationary-ball velocity fluctuates about +-30 mm/s (§3.2.2, threshold 3.5e-3); "
                 "modes fluctuate when the goalie changes stance height (§6.1)")
    return "\n".join(lines)
