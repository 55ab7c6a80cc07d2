"""A small hand-made online run: a goalie and a teammate watching a ball rolled at the goal.

Writes an offnao log the way the simulator does (inputs at the tick's log time, vision last,
then the pipeline's outputs), without the simulator, so replay tests do not depend on sim2d.
"""

from __future__ import annotations

import math
from pathlib import Path

import msgspec
import numpy as np

from offnao.pipeline.step import PipelineConfig, step
from replay.core import records as r
from replay.core import topics as tp
from replay.core.tick import Tick
from replay.io.reader import decode
from replay.io.writer import LogWriter

FRAME_NS = 33_333_333


def _rt(rec):
    """What a reader will decode: the JSON round trip (rule 1 of bit-exact replay)."""
    return decode(type(rec), msgspec.json.encode(rec))


def write_minilog(path: Path, frames: int = 150, seed: int = 3, cfg: PipelineConfig | None = None,
                  team: bool = True) -> Path:
    cfg = cfg or PipelineConfig()
    rng = np.random.default_rng(seed)
    poses = {1: (-2600.0, 0.0, 0.0), 2: (-500.0, 800.0, -0.5)}
    roles = {1: "goalie", 2: "striker"}
    states = {1: None, 2: None}
    inbox: dict[int, list] = {1: [], 2: []}
    bx, by, vx, vy = -900.0, 500.0, -1500.0, -160.0
    with LogWriter(path) as w:
        w.write(tp.GAME, r.GameState(state="playing", phase="normal"), 0)
        for n in (1, 2):
            w.write(tp.robot_topic(n, "info"), r.RobotInfo(player=n, team=0, role=roles[n]), 0)
        for f in range(frames):
            t = f * FRAME_NS
            speed = math.hypot(vx, vy)
            if speed > 0:
                dec = min(speed, 400.0 / 30)
                vx, vy = vx - dec * vx / speed, vy - dec * vy / speed
            bx, by = bx + vx / 30, by + vy / 30
            w.write(tp.TRUTH_BALL, r.TruthBall(x_mm=bx, y_mm=by, vx_mm_s=vx, vy_mm_s=vy), t)
            for n in (1, 2):
                px, py, th = poses[n]
                dx, dy = bx - px, by - py
                rel_x = math.cos(-th) * dx - math.sin(-th) * dy
                rel_y = math.sin(-th) * dx + math.cos(-th) * dy
                d = math.hypot(rel_x, rel_y)
                seen = bool(rng.random() > 0.1) and not (n == 2 and 60 < f < 90)
                vis = r.VisionBall(frame=f, seen=seen,
                                   distance_mm=float(d + rng.normal(0, 0.05 * d + 10)) if seen else None,
                                   heading_rad=float(math.atan2(rel_y, rel_x) + rng.normal(0, 0.02)) if seen else None,
                                   camera=("bottom" if d < 1500 else "top") if seen else None)
                cov = [[400.0, 0.0, 0.0], [0.0, 400.0, 0.0], [0.0, 0.0, 0.002]]
                ins = {
                    "odometry": r.Odometry(forward_mm=0.0, left_mm=0.0, turn_rad=0.0),
                    "head": r.HeadAngles(yaw_rad=float(math.atan2(rel_y, rel_x)) * 0.5, pitch_rad=0.3),
                    "pose": r.RobotPose(x_mm=px, y_mm=py, theta_rad=th, cov=cov),
                    "motion": r.MotionState(stance="stand" if n == 2 else "sit"),
                }
                for suffix, rec in ins.items():
                    w.write(tp.robot_topic(n, suffix), rec, t)
                rx = tuple(inbox[n]) if team else ()
                inbox[n] = []
                for p in rx:
                    w.write(tp.robot_topic(n, "team/rx"), p, t)
                w.write(tp.robot_topic(n, "vision/ball"), vis, t)
                tick = Tick(robot=n, frame=f, time_ns=t, vision=_rt(vis),
                            odometry=_rt(ins["odometry"]), head=_rt(ins["head"]), pose=_rt(ins["pose"]),
                            motion=_rt(ins["motion"]), info=r.RobotInfo(player=n, team=0, role=roles[n]),
                            game=r.GameState(state="playing", phase="normal"), team_rx=tuple(_rt(p) for p in rx))
                states[n], out = step(states[n], tick, cfg)
                w.write(tp.robot_topic(n, "ball"), out.ball, t)
                w.write(tp.robot_topic(n, "team_ball"), out.team_ball, t)
                if out.decision is not None:
                    w.write(tp.robot_topic(n, "behaviour"), out.decision, t)
                if f % 6 == 0:  # 5 Hz broadcast, arrives next frame
                    inbox[3 - n].append(_rt(out.packet))
    return path


def export_annotated(replayer, out: Path, **kw) -> Path:
    """Replay into an annotated log the way `offnao replay --mcap` does."""
    from replay.io.annotate import AnnotatedWriter
    w = AnnotatedWriter(out, **kw)
    for res in replayer.run(tap=w.group):
        w.results([res])
    w.close()
    return out


def topic_counts(path: Path) -> dict[str, int]:
    from replay.io.reader import LogReader
    counts: dict[str, int] = {}
    for m in LogReader(path):
        counts[m.topic] = counts.get(m.topic, 0) + 1
    return counts
