"""``eval all --report DIR``: DIR/report.md, DIR/report.html and PNG plots (matplotlib, Agg).

``write_report(results, out_dir)`` takes the dicts ``offnao.evaluate.run_experiment`` returns
(keyed by experiment name; any subset) and returns the paths it wrote.
"""

from __future__ import annotations

import html
import math
from datetime import datetime, timezone
from pathlib import Path
from typing import Optional

from replay.core.field import SPL2011

CATEGORY_COLOURS = {"correct": "tab:green", "out_of_position": "tab:orange", "incorrect_heading": "tab:purple",
                    "incorrect_both": "tab:red"}


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _save(fig, path: Path) -> Path:
    """Lay out, write the PNG and free the figure (every plot ends this way)."""
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    _plt().close(fig)
    return path


def _field(ax, half: bool = True) -> None:
    for line in SPL2011.lines():
        xs, ys = zip(*line)
        ax.plot(xs, ys, color="0.6", lw=0.8, zorder=0)
    hl, hw = SPL2011.length_mm / 2, SPL2011.width_mm / 2
    ax.set_xlim(-hl - 600, 200 if half else hl + 600)
    ax.set_ylim(-hw - 200, hw + 200)
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")


def plot_error_over_time(d: dict, path: Path) -> Optional[Path]:
    tl = (d.get("_plot") or {}).get("error_timeline")
    if not tl:
        return None
    plt = _plt()
    fig, ax = plt.subplots(figsize=(9, 4))
    t = tl["t"]
    for k, style in (("raw", dict(ls="", marker=".", ms=3, color="0.6")), ("filterpy", dict(color="tab:purple", lw=1)),
                     ("seed", dict(color="tab:orange", lw=1.2)), ("physical", dict(color="tab:blue", lw=1.5))):
        if k in tl:
            ax.plot(t, [math.nan if v is None else v for v in tl[k]], label=k, **style)
    ax.set_yscale("symlog", linthresh=100)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("position error (mm)")
    ax2 = ax.twinx()
    ax2.fill_between(t, [v or 0 for v in tl["truth_speed"]], color="tab:green", alpha=0.12, step="mid")
    ax2.set_ylabel("true ball speed (mm/s)", color="tab:green")
    if "unstable" in tl:
        for i, u in enumerate(tl["unstable"]):
            if u:
                ax.axvspan(t[i] - 1 / 60, t[i] + 1 / 60, color="0.85", lw=0, zorder=0)
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title("Ball position error vs truth, first penalty log (grey: goalie down)")
    return _save(fig, path)


def plot_mode_timeline(d: dict, path: Path) -> Optional[Path]:
    tls = (d.get("_plot") or {}).get("timelines") or {}
    if not tls:
        return None
    plt = _plt()
    fig, axes = plt.subplots(len(tls), 1, figsize=(9, 2.6 * len(tls)), squeeze=False)
    for ax, (key, tl) in zip(axes[:, 0], tls.items()):
        t = tl["t"]
        truth = [1.0 if (v or 0) > 50 else 0.0 for v in tl["truth_speed"]]
        ax.step(t, [2 + v for v in truth], where="post", color="tab:green", label="truth (> 50 mm/s)")
        for off, name, col in ((0, "physical", "tab:blue"), (1, "seed", "tab:orange")):
            if name in tl:
                ax.step(t, [off + 0.8 * (v or 0) for v in tl[name]], where="post", color=col, label=name)
        low = tl.get("low_stance") or []
        for i, lo in enumerate(low):
            if lo:
                ax.axvspan(t[i] - 1 / 60, t[i] + 1 / 60, color="0.88", lw=0, zorder=0)
        ax.set_yticks([0.4, 1.4, 2.5])
        ax.set_yticklabels(["physical", "seed", "truth"])
        ax.set_title(f"mode (up = moving), first patrol log, stance distance bias "
                     f"{'on' if key == 'bias' else 'off'} (grey: goalie sitting/squatting)", fontsize=9)
    axes[-1, 0].set_xlabel("time (s)")
    return _save(fig, path)


def plot_goalie_positions(d: dict, path: Path) -> Optional[Path]:
    trials = d.get("trial_results") or []
    if not trials:
        return None
    from sim2d.scenarios.patrol import TARGETS
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 6.5))
    _field(ax)
    for name, (x, y) in TARGETS.items():
        ax.add_patch(plt.Circle((x, y), 200, fill=False, ls="--", color="0.3"))
        ax.text(x + 230, y, name, fontsize=7, va="center")
    for t in trials:
        col = CATEGORY_COLOURS[t["category"]]
        gx, gy, th = t["goalie_x_mm"], t["goalie_y_mm"], math.radians(t["goalie_theta_deg"])
        ax.plot([gx, t["ball_x_mm"]], [gy, t["ball_y_mm"]], color=col, lw=0.4, alpha=0.5)
        ax.plot(t["ball_x_mm"], t["ball_y_mm"], "o", color=col, ms=4, mfc="none")
        ax.arrow(gx, gy, 180 * math.cos(th), 180 * math.sin(th), width=12, color=col, length_includes_head=True)
    for c, col in CATEGORY_COLOURS.items():
        ax.plot([], [], "s", color=col, label=f"{c} ({d.get(c, 0)})")
    ax.legend(loc="upper right", fontsize=7)
    ax.set_title(f"Patrol: goalie pose (arrow) and ball (circle) after 12 s, {d['trials']} trials")
    return _save(fig, path)


def plot_save_map(d: dict, path: Path) -> Optional[Path]:
    trials = d.get("trials") or []
    if not isinstance(trials, list) or not trials:
        return None
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 4))
    gp = SPL2011.goal_post_y_mm
    ax.axvspan(-gp, gp, color="0.93", zorder=0)
    ax.axvline(-gp, color="k", lw=2)
    ax.axvline(gp, color="k", lw=2)
    ax.axvspan(-170, 170, color="tab:blue", alpha=0.08, zorder=0)
    marks = {"dive_left": ">", "dive_right": "<", "squat": "s", "none": "x"}
    for t in trials:
        y = t.get("line_y_mm", t["aim_y_mm"])
        col = "tab:green" if t["saved"] else "tab:red"
        ax.scatter([y], [t["speed_mm_s"]], marker=marks.get(t["goalie_action"], "o"), color=col, s=30)
        if t.get("goal_y_mm") is not None:
            ax.scatter([t["goal_y_mm"]], [t["speed_mm_s"]], marker="*", color="tab:red", s=60)
    for a, m in marks.items():
        ax.scatter([], [], marker=m, color="0.3", label=a)
    ax.scatter([], [], color="tab:green", label="saved")
    ax.scatter([], [], color="tab:red", label="goal (star: where it crossed)")
    ax.set_xlim(-gp - 150, gp + 150)
    ax.invert_xaxis()  # the goalie's view: its left (+y) on the left
    ax.set_xlabel("y where the shot's line crosses the goal line (mm; goalie's left on the left)")
    ax.set_ylabel("shot speed (mm/s)")
    ax.legend(fontsize=7, loc="upper right", ncol=2)
    ax.set_title(f"Penalty save map: {d['saved']}/{d['shots']} saved (blue band: centre squat)")
    return _save(fig, path)


PLOTS = (("filters", "error_over_time.png", plot_error_over_time, "Ball position error over time"),
         ("modes", "mode_timeline.png", plot_mode_timeline, "Mode timelines against truth"),
         ("patrol", "goalie_positions.png", plot_goalie_positions, "Goalie positions on the field (patrol)"),
         ("penalty", "save_map.png", plot_save_map, "Save map: where the shots crossed the line"))


def write_report(results: dict[str, dict], out_dir: str | Path, command: str = "") -> dict[str, Path]:
    from offnao.eval.experiments import table
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths: dict[str, Path] = {}
    images: dict[str, list[tuple[str, str]]] = {}
    for name, fname, fn, caption in PLOTS:
        if name in results:
            p = fn(results[name], out / fname)
            if p is not None:
                paths[fname] = p
                images.setdefault(name, []).append((fname, caption))
    stamp = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    sections = [(name, table(name, d), images.get(name, [])) for name, d in results.items()]
    titles = {"penalty": "Table 5.1: penalty goalie", "patrol": "Table 5.2: patrol positioning",
              "squat": "§5.2: centre squat and ball holding", "teamball": "§5.1: blind robot and the team ball",
              "modes": "§3.2.2 / §6.1: ball mode classification", "filters": "Ball model accuracy and consistency"}
    md = ["# offnao eval report", "",
          f"Re-staged chapter 5 of the rUNSWift 2011 goalie report in sim2d; generated {stamp}"
          + (f" by `{command}`" if command else "") + ". Metric definitions: docs/eval.md.", ""]
    for name, text, imgs in sections:
        md += [f"## {titles.get(name, name)}", "", "```", text, "```", ""]
        md += [f"![{cap}]({f})" for f, cap in imgs] + ([""] if imgs else [])
    paths["md"] = out / "report.md"
    paths["md"].write_text("\n".join(md))
    h = ["<!doctype html><html><head><meta charset='utf-8'><title>offnao eval report</title>",
         "<style>body{font-family:sans-serif;max-width:1000px;margin:2em auto}pre{background:#f4f4f4;"
         "padding:1em;overflow-x:auto}img{max-width:100%}</style></head><body>",
         "<h1>offnao eval report</h1>",
         f"<p>Re-staged chapter 5 of the rUNSWift 2011 goalie report in sim2d; generated {html.escape(stamp)}"
         + (f" by <code>{html.escape(command)}</code>" if command else "") + ".</p>"]
    for name, text, imgs in sections:
        h += [f"<h2>{html.escape(titles.get(name, name))}</h2>", f"<pre>{html.escape(text)}</pre>"]
        h += [f"<figure><img src='{f}' alt='{html.escape(cap)}'><figcaption>{html.escape(cap)}</figcaption></figure>"
              for f, cap in imgs]
    h.append("</body></html>")
    paths["html"] = out / "report.html"
    paths["html"].write_text("\n".join(h))
    return paths
