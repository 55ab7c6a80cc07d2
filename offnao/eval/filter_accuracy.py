"""``eval filters``: ball position/velocity RMSE against truth and NEES consistency.

Estimators, on the same logs and the same frames: ``raw`` (each detection converted to
Cartesian; velocity = difference of consecutive detections), ``filterpy`` (filterpy 2.0's
``UnscentedKalmanFilter`` with the physical preset's moving model: same state, process
model, Q, polar R, odometry and head compensation; no dual mode, no gate; a reference
peer from the ``test`` extra, imported lazily), ``seed``, ``physical`` and ``imm`` (our
pipeline, replayed with each preset). Logs: ``logs`` penalty shots and ``logs`` patrol trials.
"""

from __future__ import annotations

import math
from typing import Any, Optional

import numpy as np

from filters.ball import fx_moving, head_inflation, observation, odometry_transform
from filters.config import FilterConfig
from offnao.eval.runner import EvalOptions, trial_seed, unit_log
from offnao.eval.series import nees2, series, thin
from offnao.pipeline.simulate import simulate

ESTIMATORS = ("raw", "filterpy", "seed", "physical", "imm")
CHI2_2_95 = 5.991


def have_filterpy() -> Optional[str]:
    try:
        import filterpy  # noqa: F401
        from filterpy.kalman import UnscentedKalmanFilter  # noqa: F401
    except ImportError as e:
        return f"filterpy not installed ({e}); pip install filterpy (the test extra)"
    return None


class FilterpyPeer:
    """filterpy's UKF with our physical moving-mode model, fed one Tick at a time."""

    def __init__(self, cfg: Optional[FilterConfig] = None) -> None:
        from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter
        self.cfg = cfg = cfg or FilterConfig()
        pts = MerweScaledSigmaPoints(4, alpha=cfg.ukf_alpha, beta=cfg.ukf_beta, kappa=cfg.ukf_kappa)
        fx = lambda x, dt: fx_moving(x[None, :], dt, cfg.friction_per_s, cfg.decel_mm_s2)[0]  # noqa: E731
        self.ukf = UnscentedKalmanFilter(4, 2, 1.0 / 30, lambda x: x[:2], fx, pts)
        self.ready = False
        self.t = self.head = self.odo = None
        self.failures = 0

    def __call__(self, tick):
        cfg, f = self.cfg, self.ukf
        now = tick.time_ns
        dt = 0.0 if self.t is None else min(max((now - self.t) * 1e-9, 0.0), cfg.max_dt_s)
        self.t = now
        head, odo = tick.head or self.head, tick.odometry or self.odo
        dhead, speed = None, 0.0
        if head is not None and self.head is not None:
            dy, dp = head.yaw_rad - self.head.yaw_rad, head.pitch_rad - self.head.pitch_rad
            speed = math.hypot(dy, dp) / dt if dt > 0 else 0.0
            dhead = (dy, dp) if (dy or dp) else None
        dodo = None
        if odo is not None and self.odo is not None:
            d = (odo.forward_mm - self.odo.forward_mm, odo.left_mm - self.odo.left_mm, odo.turn_rad - self.odo.turn_rad)
            dodo = d if any(d) else None
        self.head, self.odo = head, odo
        unstable = tick.motion is not None and tick.motion.stance in cfg.unstable_stances.split(",")
        obs = observation(tick.vision, speed, cfg) if tick.vision.seen and not unstable else None
        if not self.ready:
            if obs is None:
                return None
            z, R = obs
            f.x = np.array([z[0], z[1], 0.0, 0.0])
            f.P = np.zeros((4, 4))
            f.P[:2, :2] = R
            f.P[2, 2] = f.P[3, 3] = cfg.init_vel_var_mm2_s2
            self.ready = True
            return self._out()
        q = cfg.q_acc_mm2_s3
        a, b, c = q * dt ** 3 / 3.0, q * dt * dt / 2.0, q * dt
        Q = np.array([[a, 0, b, 0], [0, a, 0, b], [b, 0, c, 0], [0, b, 0, c]], dtype=float)
        if unstable:
            Q[0, 0] += cfg.unstable_var_mm2_s * dt
            Q[1, 1] += cfg.unstable_var_mm2_s * dt
        if dodo is not None:
            x, P, Qo = odometry_transform(f.x, f.P, *dodo, cfg)
            f.x, f.P = x.copy(), P.copy()
            Q += Qo
        if dhead is not None:
            xx, xy, yy = head_inflation(float(f.x[0]), float(f.x[1]), dhead[0], dhead[1], cfg)
            Q[:2, :2] += np.array([[xx, xy], [xy, yy]])
        try:
            if dt > 0:
                f.Q = Q
                f.predict(dt=dt)
            if obs is not None:
                f.update(obs[0], R=obs[1])
        except (np.linalg.LinAlgError, ValueError):
            self.failures += 1
            self.ready = False
            return None
        return self._out()

    def _out(self):
        x, P = self.ukf.x, self.ukf.P
        return (x[0], x[1], x[2], x[3], P[0, 0], P[0, 1], P[1, 1])


def _acc(e2: np.ndarray) -> list[float]:
    e2 = e2[np.isfinite(e2)]
    return [float(e2.sum()), int(e2.size)]


def filters_unit(spec: dict) -> dict:
    name = spec["scenario"]
    kw = {"shots": 1} if name == "penalty" else {"trials": 1}
    out: dict[str, Any] = {"acc": {}, "timeline": None, "peer_failures": 0}
    with unit_log(spec, f"filters-{name}-{spec['index']:04d}") as path:
        simulate(name, seed=spec["seed"], out=path, preset="physical", **kw)
        peer = FilterpyPeer(spec["configs"]["physical"].filters) if spec["filterpy"] else None
        runs = {c: series(path, cfg, peers=[peer] if (peer and c == "physical") else []) for c, cfg in spec["configs"].items()}
    s = runs["physical"]
    seen = ~np.isnan(s["zx"])
    est = {"raw": (s["zx"], s["zy"], None, None, s["rxx"], s["rxy"], s["ryy"])}
    # raw velocity: consecutive detections only
    dt = np.diff(s["t"], prepend=np.nan)
    both = seen & np.concatenate(([False], seen[:-1]))
    rvx = np.where(both, np.diff(s["zx"], prepend=np.nan) / dt, np.nan)
    rvy = np.where(both, np.diff(s["zy"], prepend=np.nan) / dt, np.nan)
    est["raw"] = (s["zx"], s["zy"], rvx, rvy, s["rxx"], s["rxy"], s["ryy"])
    if peer is not None:
        p = s["peer0"]
        est["filterpy"] = tuple(p[:, i] for i in range(7))
        out["peer_failures"] = peer.failures
    for c, sc in runs.items():
        v = np.where(sc["valid"] > 0, 1.0, np.nan)
        est[c] = (sc["x"] * v, sc["y"] * v, sc["vx"] * v, sc["vy"] * v, sc["pxx"], sc["pxy"], sc["pyy"])
    tx, ty, tvx, tvy = s["tx"], s["ty"], s["tvx"], s["tvy"]
    # the common frames: a detection this tick (raw has nothing elsewhere); "upright" also
    # leaves out ticks where the goalie is diving, lying or getting up (the filters ignore
    # detections then: filters.unstable_stances)
    masks = {"upright": seen & (s["unstable"] == 0), "all": seen}
    tl: dict[str, Any] = {"t": thin(s["t"], digits=3), "truth_speed": thin(s["tspeed"]),
                          "unstable": thin(s["unstable"], digits=0)} if spec.get("timeline") else {}
    for mname, mask in masks.items():
        acc = out["acc"].setdefault(mname, {})
        for k, (x, y, vx, vy, pxx, pxy, pyy) in est.items():
            ex, ey = x - tx, y - ty
            pos2 = np.where(mask, ex * ex + ey * ey, np.nan)
            vel2 = (np.where(mask, (vx - tvx) ** 2 + (vy - tvy) ** 2, np.nan) if vx is not None
                    else np.full(len(tx), np.nan))
            ne = np.where(mask, nees2(ex, ey, pxx, pxy, pyy), np.nan)
            nef = ne[np.isfinite(ne)]
            acc[k] = {"pos": _acc(pos2), "vel": _acc(vel2), "nees": [float(nef.sum()), int(nef.size)],
                      "in95": int((nef <= CHI2_2_95).sum())}
            if spec.get("timeline") and mname == "all":
                tl[k] = thin(np.sqrt(ex * ex + ey * ey))
    out["timeline"] = tl or None
    return out


def _aggregate(accs: list[dict]) -> dict[str, dict]:
    rmse, vel, nees, in95, frames = {}, {}, {}, {}, {}
    for k in ESTIMATORS:
        parts = [a[k] for a in accs if k in a]
        if not parts:
            continue
        ps, pn = sum(p["pos"][0] for p in parts), sum(p["pos"][1] for p in parts)
        vs, vn = sum(p["vel"][0] for p in parts), sum(p["vel"][1] for p in parts)
        ns, nn = sum(p["nees"][0] for p in parts), sum(p["nees"][1] for p in parts)
        rmse[k] = round(math.sqrt(ps / pn), 1) if pn else None
        vel[k] = round(math.sqrt(vs / vn), 1) if vn else None
        nees[k] = round(ns / nn, 2) if nn else None
        in95[k] = round(100.0 * sum(p["in95"] for p in parts) / nn, 1) if nn else None
        frames[k] = pn
    return {"rmse_mm": rmse, "velocity_rmse_mm_s": vel, "nees_pos_mean": nees, "nees_pos_in95_pct": in95,
            "samples": frames}


def filters(opts: EvalOptions) -> dict[str, Any]:
    from offnao.eval.modes import configs
    missing = have_filterpy()
    cfgs = configs(opts)
    specs = [{"scenario": scen, "seed": trial_seed(opts.seed, k), "index": k, "configs": cfgs,
              "filterpy": missing is None, "timeline": k == 0 and scen == "penalty"}
             for scen in ("penalty", "patrol") for k in range(opts.logs)]
    outs = opts.map(filters_unit, specs, desc="eval filters")
    res = {m: _aggregate([o["acc"][m] for o in outs]) for m in ("upright", "all")}
    tl = next((o["timeline"] for o in outs if o["timeline"]), None)
    return {"experiment": "filters", "seed": opts.seed, "logs": {"penalty": opts.logs, "patrol": opts.logs},
            "frames": "goalie ticks with a detection, goalie upright (robot frame; truth in the true robot frame)",
            **res["upright"], "all_detections": res["all"], "filterpy": missing or "filterpy UKF (reference peer)",
            "filterpy_failures": sum(o["peer_failures"] for o in outs), "_plot": {"error_timeline": tl}}


def filters_table(d: dict) -> str:
    return (_table(d, d["frames"]) + "\n" + _table(d["all_detections"], "every tick with a detection, diving/lying included", d)
            + "\nNEES(2): mean of e^T P^-1 e over position; a consistent filter has mean 2 and 95 % within 5.99")


def _table(d: dict, what: str, top: Optional[dict] = None) -> str:
    top = top or d
    lines = [f"Ball model vs truth: {top['logs']['penalty']} penalty + {top['logs']['patrol']} patrol logs, "
             f"seed {top['seed']} ({what})",
             f"{'estimator':10}{'pos RMSE mm':>13}{'vel RMSE mm/s':>15}{'NEES(2)':>9}{'in 95 %':>9}{'samples':>9}"]
    for k in ESTIMATORS:
        if k not in d["rmse_mm"]:
            lines.append(f"{k:10}  skipped: {top['filterpy']}")
            continue
        f = lambda x: "n/a" if x is None else f"{x:g}"  # noqa: E731
        lines.append(f"{k:10}{f(d['rmse_mm'][k]):>13}{f(d['velocity_rmse_mm_s'][k]):>15}{f(d['nees_pos_mean'][k]):>9}"
                     f"{f(d['nees_pos_in95_pct'][k]):>9}{d['samples'][k]:>9}")
    return "\n".join(lines)
