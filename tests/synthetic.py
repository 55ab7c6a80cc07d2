"""Synthetic TickResults for the sink tests: two robots (1 = goalie, 2 = striker) and a
ball rolling towards our goal, with made-up but plausible estimates and decisions.

The records are made up directly (no filters or behaviour run), so a sink test does not
depend on what the pipeline computes.
"""

from __future__ import annotations

import math
from typing import Any, Optional

import msgspec
import numpy as np

from replay.core import records as r
from replay.core.outputs import Outputs, TickResult
from replay.core.tick import Tick

POSES = {1: (-2800.0, 0.0, 0.0), 2: (300.0, 600.0, math.pi * 0.9)}
ROLES = {1: "goalie", 2: "striker"}
DT_NS = 33_333_333


# Deliberately written out here rather than taken from replay.core.geometry: the sink tests
# compare what the sinks draw with these, so they must not share the code under test.
def _to_robot(pose, x, y):
    px, py, th = pose
    dx, dy = x - px, y - py
    c, s = math.cos(th), math.sin(th)
    return c * dx + s * dy, -s * dx + c * dy


def _rot_v(th, vx, vy):
    c, s = math.cos(th), math.sin(th)
    return c * vx + s * vy, -s * vx + c * vy


def make_results(ticks_per_robot: int = 50, robots=(1, 2), t0_ns: int = 1_000_000_000,
                 goalie_state_every: int = 20, roles: Optional[dict] = None) -> list:
    """len(robots) * ticks_per_robot TickResults in log-time order (robots interleaved).
    `roles` maps robot -> role (None: no RobotInfo); default 1 = goalie, others striker."""
    roles = {rid: ROLES.get(rid, "striker") for rid in robots} if roles is None else roles
    out = []
    n = ticks_per_robot
    for k in range(n):
        for j, rid in enumerate(robots):
            t_ns = t0_ns + k * DT_NS + j * 5_000_000
            t = (t_ns - t0_ns) / 1e9
            frame = 100 + k
            # the ball rolls from (1500, 800) towards (-3000, -200), slowing down
            u = min(1.0, t / 3.5)
            bx, by = 1500.0 - 4500.0 * u, 800.0 - 1000.0 * u
            bvx, bvy = (-1285.0, -285.0) if u < 1.0 else (0.0, 0.0)
            pose = POSES.get(rid, (-1000.0 * rid, -800.0, 0.5))
            wobble = 20.0 * math.sin(0.3 * k + rid)
            pose = (pose[0] + wobble, pose[1] - wobble, pose[2] + 0.01 * math.sin(0.1 * k))
            rx, ry = _to_robot(pose, bx, by)
            rvx, rvy = _rot_v(pose[2], bvx, bvy)
            seen = (k % 7) != 3
            d, h = math.hypot(rx, ry), math.atan2(ry, rx)
            vision = r.VisionBall(frame=frame, seen=seen, distance_mm=d * 1.02 if seen else None,
                                  heading_rad=h + 0.01 if seen else None, camera="top" if seen else None)
            rpose = r.RobotPose(x_mm=pose[0], y_mm=pose[1], theta_rad=pose[2],
                                cov=[[900.0 + 10 * k, 50.0, 0.0], [50.0, 400.0, 0.0], [0.0, 0.0, 0.01]])
            w = 1e-3 * (1.0 + 8.0 * (0.5 + 0.5 * math.sin(0.2 * k)))
            mode = "moving" if w < 3.5e-3 else "stationary"
            mov = r.ModeEstimate(x=[rx + 15.0, ry - 10.0, rvx, rvy],
                                 cov=[[2500.0, 300.0, 0, 0], [300.0, 900.0, 0, 0],
                                      [0, 0, 40000.0, 0], [0, 0, 0, 40000.0]])
            sta = r.ModeEstimate(x=[rx - 20.0, ry + 5.0], cov=[[1600.0, -200.0], [-200.0, 2500.0]])
            chosen = mov if mode == "moving" else sta
            vx, vy = (mov.x[2], mov.x[3]) if mode == "moving" else (0.0, 0.0)
            fx = pose[0] + math.cos(pose[2]) * chosen.x[0] - math.sin(pose[2]) * chosen.x[1]
            fy = pose[1] + math.sin(pose[2]) * chosen.x[0] + math.cos(pose[2]) * chosen.x[1]
            ball = r.BallEstimate(frame=frame, mode=mode, weight=w, x_mm=chosen.x[0], y_mm=chosen.x[1],
                                  vx_mm_s=vx, vy_mm_s=vy, cov=[row[:] for row in chosen.cov],
                                  moving=mov, stationary=sta, seen=seen,
                                  frames_since_seen=0 if seen else 1, field_x_mm=fx, field_y_mm=fy)
            team = r.TeamBall(frame=frame, x_mm=bx + 30.0, y_mm=by - 30.0, var_mm2=10000.0 + 100.0 * k,
                              contributors=list(robots), valid=k > 2)
            packet = r.TeamPacket(sender=rid, ball_x_mm=fx, ball_y_mm=fy, ball_var_mm2=5000.0, sent_ns=t_ns)
            decision = None
            if roles.get(rid) == "goalie":
                states = ("wait", "track", "defend", "dive")
                state = states[min(k // goalie_state_every, len(states) - 1)]
                action = {"wait": "stand", "track": "walk", "defend": "squat", "dive": "dive_right"}[state]
                iy = ry - rvy / (rvx if rvx else 1.0) * rx if state in ("defend", "dive") else None
                decision = r.GoalieDecision(
                    frame=frame, state=state, action=action,
                    reason=f"{state}: ball {d:.0f} mm, speed {math.hypot(bvx, bvy):.0f} mm/s",
                    head=r.HeadCommand(mode="track"), rel_intercept_y_mm=iy,
                    region="centre" if state != "wait" else None)
            stance = "squat" if decision is not None and decision.action == "squat" else "stand"
            tick = Tick(robot=rid, frame=frame, time_ns=t_ns, vision=vision,
                        odometry=r.Odometry(forward_mm=0.0, left_mm=0.0, turn_rad=0.0),
                        pose=rpose, motion=r.MotionState(stance=stance),
                        info=r.RobotInfo(player=rid, team=1, role=roles[rid]) if roles.get(rid) else None,
                        game=r.GameState(state="playing"))
            truth = r.TruthBall(x_mm=bx, y_mm=by, vx_mm_s=bvx, vy_mm_s=bvy)
            truth_robots = {i: r.TruthRobot(x_mm=POSES.get(i, pose)[0], y_mm=POSES.get(i, pose)[1],
                                            theta_rad=POSES.get(i, pose)[2], stance="stand") for i in robots}
            out.append(TickResult(tick=tick, outputs=Outputs(ball, team, packet, decision),
                                  logged_ball=ball, logged_team_ball=team, logged_decision=decision,
                                  truth_ball=truth, truth_robots=truth_robots))
    return out


# ---------------------------------------------------------------- variants for the sink tests


def _k(res) -> int:
    return res.frame - 100


def uncertain(results: list, big=(8, 16), unseen=(10, 50), scale: float = 150.0,
              team_var: float = 4e5) -> list:
    """Copies of `results` with uncertainty worth hiding: for k in [big) the modes' and the
    pose's covariances times `scale` (2 sigma: 600 mm and more) and the team ball's variance
    `team_var` (2 sigma: 1265 mm); for k in [unseen) the ball unseen (vision and estimate)."""
    out = []
    for res in results:
        k, tick, o = _k(res), res.tick, res.outputs
        b, team = o.ball, o.team_ball
        if big[0] <= k < big[1]:
            def grown(m):
                return msgspec.structs.replace(m, cov=[[v * scale for v in row] for row in m.cov])
            b = msgspec.structs.replace(b, moving=grown(b.moving), stationary=grown(b.stationary))
            team = msgspec.structs.replace(team, var_mm2=team_var)
            tick = msgspec.structs.replace(tick, pose=grown(tick.pose))
        if unseen[0] <= k < unseen[1]:
            b = msgspec.structs.replace(b, seen=False, frames_since_seen=k - unseen[0] + 1)
            tick = msgspec.structs.replace(tick, vision=r.VisionBall(frame=tick.frame, seen=False))
        out.append(msgspec.structs.replace(res, tick=tick, outputs=Outputs(b, team, o.packet, o.decision)))
    return out


def whatif(results: list, runs=((5, 10), (22, 26)), shift=(200.0, -100.0)) -> list:
    """Copies whose logged outputs are not the recomputed ones: the goalie's logged decision is
    state "dive", action "dive_left" for k in each run [a, b) (the recomputed one never is
    for k < 60), and every logged ball is shifted by `shift` (robot frame)."""
    out = []
    for res in results:
        k, ld, lb = _k(res), res.logged_decision, res.logged_ball
        if ld is not None and any(a <= k < b for a, b in runs):
            ld = msgspec.structs.replace(ld, state="dive", action="dive_left", reason="logged: dive left")
        if lb is not None:
            lb = msgspec.structs.replace(lb, x_mm=lb.x_mm + shift[0], y_mm=lb.y_mm + shift[1])
        out.append(msgspec.structs.replace(res, logged_decision=ld, logged_ball=lb))
    return out


def why_not_text(k: int) -> str:
    """The goalie's "why not" line at k: one for every third tick, none otherwise."""
    return f"dive_left not taken: POI_y {100 + k} > 100 ✓, ball 1.52 m > 1.40 m ✗" if k % 3 == 0 else ""


def with_why_not(results: list) -> list:
    """Copies whose goalie decisions carry why_not_text(k)."""
    out = []
    for res in results:
        d = res.outputs.decision
        if d is not None:
            d = msgspec.structs.replace(d, why_not=why_not_text(_k(res)))
            o = res.outputs
            res = msgspec.structs.replace(res, outputs=Outputs(o.ball, o.team_ball, o.packet, d))
        out.append(res)
    return out


# ---------------------------------------------------------------- expectations, computed apart from the sinks


def two_sigma(cov) -> float:
    """The largest 2-sigma semi-axis of a covariance's x, y block (numpy's eigvalsh; the
    largest eigenvalue does not change with the frame)."""
    return 2.0 * math.sqrt(max(np.linalg.eigvalsh(np.asarray(cov, float)[:2, :2])))


def unseen_seconds(ticks) -> list[float]:
    """Per tick: seconds since the estimate last saw the ball (inf before it ever did)."""
    out, last = [], None
    for res in ticks:
        if res.outputs.ball.seen:
            last = res.time_ns
        out.append(math.inf if last is None else (res.time_ns - last) / 1e9)
    return out


# ---------------------------------------------------------------- reading an .rrd back (rerun's own reader)


def read_rows(path) -> tuple[dict[str, int], set[str], set[str]]:
    """(temporal rows per entity, static entities, timeline names) of an .rrd."""
    import rerun.chunk as rrc
    rows: dict[str, int] = {}
    static: set[str] = set()
    timelines: set[str] = set()
    for chunk in rrc.RrdReader(path).stream().to_chunks():
        e = chunk.entity_path.lstrip("/")
        if chunk.is_static:
            static.add(e)
        else:
            rows[e] = rows.get(e, 0) + chunk.num_rows
            timelines.update(chunk.timeline_names)
            assert chunk.to_record_batch().num_rows == chunk.num_rows
    return rows, static, timelines


def read_entities(path) -> dict[str, dict[int, dict[str, list]]]:
    """entity -> time_ns -> {component: that row's instances}, temporal chunks only."""
    import rerun.chunk as rrc
    out: dict[str, dict[int, dict[str, list]]] = {}
    for chunk in rrc.RrdReader(path).stream().to_chunks():
        if chunk.is_static:
            continue
        rb = chunk.to_record_batch()
        times = rb.column("time").cast("int64").to_pylist()
        comps = {n.split(":", 1)[1]: rb.column(n).to_pylist() for n in rb.schema.names if ":" in n}
        rows = out.setdefault(chunk.entity_path.lstrip("/"), {})
        for i, t in enumerate(times):
            assert t not in rows, (chunk.entity_path, t)
            rows[t] = {k: v[i] for k, v in comps.items()}
    return out


def read_static(path) -> dict[str, dict[str, list]]:
    """entity -> {component: instances} of the static chunks (the styling)."""
    import rerun.chunk as rrc
    out: dict[str, dict[str, list]] = {}
    for chunk in rrc.RrdReader(path).stream().to_chunks():
        if chunk.is_static:
            rb = chunk.to_record_batch()
            comps = out.setdefault(chunk.entity_path.lstrip("/"), {})
            comps.update({n.split(":", 1)[1]: rb.column(n).to_pylist()[-1] for n in rb.schema.names if ":" in n})
    return out


def read_views(path) -> dict[str, dict[str, Any]]:
    """The saved blueprint's views: view id -> {"class", "name", "origin", and each property
    archetype's components, e.g. "PlotLegend:visible", "VisualBounds2D:range"}."""
    import rerun.chunk as rrc
    reader = rrc.RrdReader(path)
    (bp,) = reader.blueprints()
    views: dict[str, dict[str, Any]] = {}
    for chunk in reader.stream(store=bp).to_chunks():
        parts = chunk.entity_path.strip("/").split("/")
        if parts[0] != "view":
            continue
        rb = chunk.to_record_batch()
        v = views.setdefault(parts[1], {})
        for n in rb.schema.names:
            if ":" not in n:
                continue
            value = rb.column(n).to_pylist()[-1]
            value = value[0] if isinstance(value, list) and len(value) == 1 else value
            if len(parts) == 2:
                v[{"ViewBlueprint:class_identifier": "class", "ViewBlueprint:display_name": "name",
                   "ViewBlueprint:space_origin": "origin"}.get(n, n)] = value
            else:
                v[n] = value
    return views
