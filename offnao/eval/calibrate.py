"""Calibrating the ``physical`` mode threshold on synthetic trajectories (docs/filters.md).

``python -m filters.calibrate`` prints the sweep. A frame is truly *moving* when the true
speed exceeds ``MOVING_MM_S`` (150 mm/s: at 400 mm/s^2 such a ball rolls < 3 cm more).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from filters.ball import ball_step
from filters.config import FilterConfig, filter_preset
from offnao.eval.synth import KINDS, trajectory

MOVING_MM_S = 150.0


def run(cfg: FilterConfig, seeds: range, seconds: float = 6.0):
    """Per-frame (w, mode_is_moving, truth_is_moving, kind index, trajectory id)."""
    rows = []
    for k, kind in enumerate(KINDS):
        for j, seed in enumerate(seeds):
            ticks, truth = trajectory(kind, seed * 10 + k, seconds=seconds, decel_mm_s2=400.0, cfg=cfg)
            st = None
            for tick, tr in zip(ticks, truth):
                st, est = ball_step(st, tick, cfg)
                if est.valid:
                    rows.append((est.weight, est.mode == "moving", float(np.hypot(tr[2], tr[3])) > MOVING_MM_S,
                                 k, k * 100000 + j))
    a = np.array(rows, dtype=float)
    return a[:, 0], a[:, 1] > 0.5, a[:, 2] > 0.5, a[:, 3].astype(int), a[:, 4].astype(int)


def roc(w: np.ndarray, truth: np.ndarray, thresholds) -> list[tuple[float, float, float]]:
    """(threshold, TPR, FPR) for the per-frame rule 'moving iff w > threshold'."""
    pos, neg = truth.sum(), (~truth).sum()
    return [(float(t), float((w[truth] > t).sum() / pos), float((w[~truth] > t).sum() / neg)) for t in thresholds]


def auc(w: np.ndarray, truth: np.ndarray) -> float:
    """Area under the ROC curve (probability a moving frame's w beats a stationary frame's)."""
    order = np.argsort(w, kind="stable")
    ranks = np.empty(len(w))
    ranks[order] = np.arange(1, len(w) + 1)
    pos = truth.sum()
    return float((ranks[truth].sum() - pos * (pos + 1) / 2) / (pos * (~truth).sum()))


def mode_scores(mode: np.ndarray, truth: np.ndarray, kind: np.ndarray, traj: np.ndarray) -> dict[str, float]:
    same = traj[1:] == traj[:-1]
    flips = (mode[1:] != mode[:-1]) & same
    still = kind == 0
    minutes_still = still.sum() / 30.0 / 60.0
    return {"accuracy": float(np.mean(mode == truth)),
            "tpr": float(np.mean(mode[truth])), "fpr": float(np.mean(mode[~truth])),
            "still_fpr": float(np.mean(mode[still])),
            "still_flips_per_min": float(flips[still[1:]].sum() / minutes_still),
            "flips": int(flips.sum())}


def kick_latency(cfg: FilterConfig, seeds: range) -> tuple[list[int], list[int]]:
    """Frames from the kick to mode 'moving' (99 if never), for fast (> 1 m/s) and slow kicks."""
    fast, slow = [], []
    for seed in seeds:
        ticks, truth = trajectory("kicked", seed * 10 + 2, seconds=6.0, decel_mm_s2=400.0, cfg=cfg)
        speed = np.hypot(truth[:, 2], truth[:, 3])
        kick = int(np.argmax(speed > 0))
        st, lat = None, 99
        for i, tick in enumerate(ticks):
            st, est = ball_step(st, tick, cfg)
            if i >= kick and est.mode == "moving" and lat == 99:
                lat = i - kick
        (fast if speed[kick] > 1000.0 else slow).append(lat)
    return fast, slow


def main() -> None:  # pragma: no cover - a report, run by hand
    base = filter_preset("physical")
    seeds = range(40)
    for q in (6.25e4, 2.5e5, 1e6):
        w, _, truth, _, _ = run(dataclasses.replace(base, q_acc_mm2_s3=q), seeds)
        fast, slow = kick_latency(dataclasses.replace(base, q_acc_mm2_s3=q), seeds)
        print(f"q_acc_mm2_s3 {q:g}: AUC of w {auc(w, truth):.4f}; frames kick -> moving at threshold "
              f"{base.mode_threshold:g}: fast kicks median {np.median(fast):g} p90 {np.percentile(fast, 90):.1f}, "
              f"slow kicks median {np.median(slow):g} p90 {np.percentile(slow, 90):.1f}")
    w, _, truth, kind, traj = run(base, seeds)
    print(f"{len(w)} frames, {int(truth.sum())} truly moving (speed > {MOVING_MM_S} mm/s)")
    ths = [0.0035, 0.1, 0.5, 1, 1.5, 2, 2.5, 3, 3.5, 4, 5, 6, 8, 12, 20, 50]
    for t, tpr, fpr in roc(w, truth, ths):
        print(f"  threshold {t:>8.4g}: TPR {tpr:.3f}  FPR {fpr:.3f}  J {tpr - fpr:.3f}")
    for k, name in enumerate(KINDS):
        sel = (kind == k) & ~truth
        if sel.any():
            print(f"  {name}: w of truly stationary frames, percentiles 50/90/99/99.9: "
                  + " ".join(f"{v:.2f}" for v in np.percentile(w[sel], [50, 90, 99, 99.9])))
    for thr in (2.0, 3.0, 4.0, 5.0):
        for ratio in (1.0, 0.5):
            for dwell in (0.0, 0.1, 0.2):
                cfg = dataclasses.replace(base, mode_threshold=thr, mode_exit_ratio=ratio, mode_min_dwell_s=dwell)
                s = mode_scores(*run(cfg, seeds)[1:])
                print(f"  thr {thr:g} exit {ratio} dwell {dwell}: " + ", ".join(f"{k} {v:.3g}" for k, v in s.items()))


if __name__ == "__main__":  # pragma: no cover
    main()
