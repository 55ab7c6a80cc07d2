"""``offnao demo``: the main job on the embedded default.

Simulates a short penalty shoot-out and a short match, replays both (checking that the
replay reproduces the online outputs exactly), and writes ``out/``: the logs, annotated
logs, ``.rrd`` recordings, an ``.mp4`` of the goalie, and ``summary.json``.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from offnao.cli.args import seed
from offnao.pipeline import open_replay, preset
from replay.io.reader import read_metadata

PENALTY_SHOTS = 5
MATCH_MINUTES = 0.5


def _replay(log: Path, out: Path, stem: str, video: bool) -> dict:
    from offnao.inspect.replay_pass import replay_pass
    from offnao.sinks.rerun.rrd import write_rrd
    from replay.io.annotate import AnnotatedWriter  # the writer only when writing (start-up)
    rp = open_replay(log, preset())
    ann = AnnotatedWriter(out / f"{stem}.annotated.mcap", replayed_from=log.name, source_log=log)
    done = replay_pass(rp, label=f"replay {stem}", annotated=ann, keep=True)
    ann.close()
    rep, summary, results = done.check, done.summary, done.results
    rrd = out / f"{stem}.rrd"
    scenario = read_metadata(log).get("offnao", {}).get("scenario")     # the field view starts there
    write_rrd(results, rrd, recording_name=stem, config=rp.config, field=rp.config.behaviour.geometry,
              scenario=scenario)
    d = {"log": str(log), "rrd": str(rrd), "annotated": str(out / f"{stem}.annotated.mcap"),
         "replay": summary.to_dict(), "check_ok": rep.passed, "check": rep.summary()}
    if video:
        from offnao.sinks.video import write_mp4
        mp4 = out / f"{stem}.mp4"
        v = write_mp4(results, mp4, field=rp.config.behaviour.geometry)
        d["mp4"] = str(mp4)
        d["mp4_frames"] = v.frames
    return d


def add_parser(sub) -> None:
    p = sub.add_parser("demo", help="simulate, replay, render and export the built-in demo into out/")
    p.add_argument("--out", default="out")
    p.add_argument("--seed", type=seed, default=1)
    p.set_defaults(run=run)


def run(args) -> int:
    from offnao.pipeline.simulate import simulate
    from replay.io.background import background_possible
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    tty = sys.stderr.isatty()
    report: dict = {}
    bg = background_possible()          # the logs written beside the simulation, as by `offnao sim`
    pen = simulate("penalty", seed=args.seed, out=out / "penalty.mcap", progress=tty, shots=PENALTY_SHOTS,
                   background_writer=bg)
    print(pen.summary_line())
    report["penalty"] = {"sim": pen.to_dict(), **_replay(out / "penalty.mcap", out, "penalty", video=True)}
    match = simulate("match", seed=args.seed, out=out / "match.mcap", progress=tty, minutes=MATCH_MINUTES,
                     background_writer=bg)
    print(match.summary_line())
    report["match"] = {"sim": match.to_dict(), **_replay(out / "match.mcap", out, "match", video=False)}
    report["seconds"] = round(time.perf_counter() - t0, 2)
    (out / "summary.json").write_text(json.dumps(report, indent=1, sort_keys=True, default=str))
    for name in ("penalty", "match"):
        r = report[name]
        rs = r["replay"]
        rmse = f"{rs['ball_rmse_mm']:.0f} mm" if rs["ball_rmse_mm"] is not None else "n/a"
        rmse += " (robot frame, ball seen in the last 10 frames)"
        acts = ", ".join(f"{k} {v}" for k, v in sorted(rs["actions"].items(), key=lambda kv: -kv[1]))
        print(f"{name}: {rs['ticks']} ticks replayed, replay exact: {r['check_ok']}, "
              f"ball RMSE vs truth {rmse}; goalie actions: {acts}")
    print(f"wrote {out}/: penalty.mcap match.mcap *.annotated.mcap penalty.rrd match.rrd "
          f"penalty.mp4 summary.json ({report['seconds']} s)")
    print(f"open a recording with: .venv/bin/rerun {out / 'penalty.rrd'}")
    ok = report["penalty"]["check_ok"] and report["match"]["check_ok"]
    if not ok:
        print("demo: replay did not reproduce the online outputs exactly", file=sys.stderr)
    return 0 if ok else 1
