"""What-if beside what happened: a replay that changed the config shows the log's own outputs
next to the recomputed ones (RerunSink(whatif=True); `offnao replay` turns it on with
--set, --config or --preset).

field/robots/N/ball/logged          Points2D: the logged ball estimate (black), through the pose
states/robots/N/state_logged        StateChange lanes of the logged decisions, beside state and
states/robots/N/action_logged       action (same colours per value)
states/robots/N/decision_diff       StateChange: "differs" where the decisions differ, else "same"
diff/runs                           TextLog: one entry per run of differing decisions, at its
                                    start (the runs of `offnao replay --diff`), to jump to

Ticks differ by --diff's rule (replay.loop.compare.decision_diffs: state or action); a run
is consecutive differing frames of one robot (offnao/cli/replay.py's run_starts).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import rerun as rr

from offnao.sinks import shapes as draw
from offnao.sinks.rerun.columns import RobotArrays


@dataclass
class Run:
    robot: int
    frame: int
    time_ns: int
    logged: str              # "state/action" logged at the run's start
    now: str                 # ... and recomputed
    frames: int = 1


def logged_doc(a: RobotArrays) -> list[tuple[str, str]]:
    """For the Decision panel, per decision tick: the logged decision beside the recomputed
    state and action (marked when it differs), and the logged reason when it differs."""
    out = []
    for d, lg, st, ac, rs, diff in zip(a.has_decision, a.has_logged, a.logged_state, a.logged_action,
                                      a.logged_reason, a.differs):
        if not d:
            continue
        if not lg:
            out.append((" · *logged: none*", ""))
        elif diff:
            out.append((f" · **logged** `{st}` · `{ac}` (**differs**)", f"\n\n*logged:* {rs}"))
        else:
            out.append((" · *logged: the same*", ""))
    return out


def send_whatif(sink, a: RobotArrays) -> None:
    rid, fr, t = a.robot, a.frame, a.time_ns
    base = f"field/robots/{rid}/ball/logged"
    lb = np.isfinite(a.logged_field[:, 0])
    if lb.any():
        if base not in sink._styled:
            sink._styled.add(base)
            sink._static(base, rr.Points2D.from_fields(colors=draw.rgba32(draw.LOGGED), radii=-5.0,
                                                       labels="logged", show_labels=False, draw_order=9.0))
        sink._send(base, fr, t, rr.Points2D.columns(positions=a.logged_field[lb]).partition(lb.astype(np.int32)))

    s = f"states/robots/{rid}"
    lg = a.has_logged
    both = lg & a.has_decision
    lanes = [("state_logged", "state", lg, a.logged_state), ("action_logged", "action", lg, a.logged_action),
             ("decision_diff", None, both, ["differs" if d else "same" for d in a.differs])]
    for name, kind, rows, values in lanes:
        vals = [v for v, m in zip(values, rows) if m]
        ch = sink._changes((rid, name), vals)
        if not ch.any():
            continue
        changed = [v for v, c in zip(vals, ch) if c]
        if kind:
            sink._note_values(kind, changed)
        sink._send(f"{s}/{name}", fr[rows], t[rows], rr.StateChange.columns(state=changed), mask=ch)

    run = sink._last.get((rid, "diff_run"))      # (its last frame, its index in sink.runs), across flushes
    for i in np.nonzero(both & a.differs)[0]:
        f = int(fr[i])
        if run is not None and f == run[0] + 1:
            sink.runs[run[1]].frames += 1
            run = (f, run[1])
        else:
            sink.runs.append(Run(rid, f, int(t[i]), f"{a.logged_state[i]}/{a.logged_action[i]}",
                                 f"{a.state[i]}/{a.action[i]}"))
            run = (f, len(sink.runs) - 1)
    sink._last[(rid, "diff_run")] = run


def send_runs(sink) -> None:
    """diff/runs: one TextLog entry per run, at its start, sent once at the end (a run's length
    is known when it ends)."""
    runs = sorted(sink.runs, key=lambda r: (r.time_ns, r.robot))
    if not runs:
        return
    n = len(runs)
    text = [f"what-if run {i}/{n}: robot {r.robot} frame {r.frame} ({r.time_ns / 1e9:.3f} s), "
            f"{r.frames} frame{'s' if r.frames != 1 else ''} differ: logged {r.logged} → now {r.now}"
            for i, r in enumerate(runs, 1)]
    sink._send("diff/runs", np.array([r.frame for r in runs], np.int64), np.array([r.time_ns for r in runs], np.int64),
               rr.TextLog.columns(text=text, level=["WARN"] * n))
