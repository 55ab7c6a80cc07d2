"""RobotColumns: every column of RobotArrays is the value of its own record field.

The collector packs each tick's numbers into one flat row (offnao/sinks/rerun/columns.py), so
a field written in the wrong place, or one place off, would draw one quantity as another.
Each expectation here is computed from the records themselves, with the field-frame ones
through this file's own rotation, not through the code under test.
"""

from __future__ import annotations

import math

import msgspec
import numpy as np
import pytest

from offnao.sinks.rerun.columns import RobotColumns
from replay.core import records as r
from replay.core.outputs import Outputs

import synthetic

NAN = math.nan


def _to_field(pose, x, y):
    px, py, th = pose
    c, s = math.cos(th), math.sin(th)
    return px + c * x - s * y, py + s * x + c * y


def _rot(th, vx, vy):
    c, s = math.cos(th), math.sin(th)
    return c * vx - s * vy, s * vx + c * vy


def _varied() -> list:
    """Robot 1's synthetic ticks, varied so that every optional part is present on some ticks
    and absent on others, and every value differs from its neighbours'."""
    out = []
    for k, res in enumerate(x for x in synthetic.make_results(24) if x.robot == 1):
        tick, o = res.tick, res.outputs
        v = tick.vision
        if v.seen:
            v = msgspec.structs.replace(v, pixel_x=100.0 + k, pixel_y=50.0 + 2 * k, pixel_radius=5.0 + k / 10)
        else:       # a camera named without a detection: the camera view has nothing to mark
            v = msgspec.structs.replace(v, camera="bottom")
        tick = msgspec.structs.replace(tick, vision=v, pose=None if k % 5 == 4 else tick.pose,
                                       motion=None if k % 6 == 5 else tick.motion)
        d = o.decision
        if d is not None:
            d = msgspec.structs.replace(d, why_not=f"why {k}", field_intercept_x_mm=-4500.0,
                                        field_intercept_y_mm=10.0 * k)
        if k % 4 == 1:
            d = None
        ld = None if k % 11 == 10 else res.logged_decision
        if ld is not None and k % 3 == 0:
            ld = msgspec.structs.replace(ld, action="sit", state="other", reason=f"logged {k}")
        team = None if k % 7 == 2 else o.team_ball
        lb = msgspec.structs.replace(o.ball, x_mm=o.ball.x_mm + 7.0 * k, valid=k % 8 != 6)
        their = r.TheirBall(x_mm=10.0 * k, y_mm=-5.0 * k, vx_mm_s=0.0, vy_mm_s=0.0, confidence=0.5) \
            if k % 2 else None
        images = (r.CameraImage(camera="top", width=4, height=3, encoding="jpeg", data=bytes([k])),
                  r.CameraImage(camera="bottom", width=4, height=3, encoding="png", data=b"x")) if k % 5 == 0 else ()
        out.append(msgspec.structs.replace(
            res, tick=tick, outputs=Outputs(o.ball, team, o.packet, d), logged_decision=ld, logged_ball=lb,
            their_ball=their, images=images, truth_ball=None if k % 9 == 8 else res.truth_ball,
            truth_robots={} if k % 10 == 7 else res.truth_robots))
    return out


def _same(got, want) -> bool:
    return all((math.isnan(g) and math.isnan(w)) if isinstance(w, float) and math.isnan(w)
               else g == pytest.approx(w, rel=1e-12, abs=1e-9) for g, w in zip(got, want, strict=True))


def test_every_column_is_its_own_field():
    results = _varied()
    col = RobotColumns(1)
    for res in results:
        col.add(res)
    a = col.arrays()
    assert len(a) == len(results) == len(col)
    seen_ns = None
    jpegs = []
    for i, res in enumerate(results):
        tick, o = res.tick, res.outputs
        b, d, ld, t, p, v = o.ball, o.decision, res.logged_decision, o.team_ball, tick.pose, tick.vision
        pose = (p.x_mm, p.y_mm, p.theta_rad) if p is not None else (0.0, 0.0, 0.0)
        th = pose[2]
        rows = {
            "frame": ([a.frame[i]], [tick.frame]), "time_ns": ([a.time_ns[i]], [tick.time_ns]),
            "pose": (a.pose[i], pose), "has_pose": ([a.has_pose[i]], [p is not None]),
            "pose_cov": (a.pose_cov[i].ravel(), [p.cov[0][0], p.cov[0][1], p.cov[1][0], p.cov[1][1]]
                         if p is not None else [NAN] * 4),
            "seen": ([a.seen[i]], [v.seen]),
            "vision": (a.vision[i], (v.distance_mm, v.heading_rad) if v.seen else (NAN, NAN)),
            "vision_field": (a.vision_field[i], _to_field(pose, v.distance_mm * math.cos(v.heading_rad),
                                                          v.distance_mm * math.sin(v.heading_rad))
                             if v.seen else _to_field(pose, 0.0, 0.0)),
            "ball_valid": ([a.ball_valid[i]], [b.valid]), "moving_chosen": ([a.moving_chosen[i]], [b.mode == "moving"]),
            "w": ([a.w[i]], [b.weight]),
            "mov_field": (a.mov_field[i], _to_field(pose, b.moving.x[0], b.moving.x[1])),
            "mov_v_field": (a.mov_v_field[i], _rot(th, b.moving.x[2], b.moving.x[3])),
            "sta_field": (a.sta_field[i], _to_field(pose, b.stationary.x[0], b.stationary.x[1])),
            "est": (a.est[i], (b.x_mm, b.y_mm, b.vx_mm_s, b.vy_mm_s)),
            "est_field": (a.est_field[i], _to_field(pose, b.x_mm, b.y_mm)),
            "est_var": ([a.est_var[i]], [b.cov[0][0] + b.cov[1][1]]),
            "team": (a.team[i], (t.x_mm, t.y_mm, t.var_mm2) if t is not None else (NAN,) * 3),
            "team_valid": ([a.team_valid[i]], [t is not None and t.valid]),
            "has_decision": ([a.has_decision[i]], [d is not None]),
            "unseen_s": ([a.unseen_s[i]], [(tick.time_ns - seen_ns) / 1e9 if seen_ns is not None or b.seen
                                           else math.inf]) if not b.seen else ([a.unseen_s[i]], [0.0]),
            "has_logged": ([a.has_logged[i]], [ld is not None]),
            "differs": ([a.differs[i]], [d is not None and ld is not None
                                         and (d.state != ld.state or d.action != ld.action)]),
            "logged_field": (a.logged_field[i], _to_field(pose, res.logged_ball.x_mm, res.logged_ball.y_mm)
                             if res.logged_ball.valid else (NAN, NAN)),
            "truth_self": (a.truth_self[i], (res.truth_robots[1].x_mm, res.truth_robots[1].y_mm)
                           if res.truth_robots else (NAN, NAN)),
            "truth_ball": (a.truth_ball[i], (res.truth_ball.x_mm, res.truth_ball.y_mm, res.truth_ball.vx_mm_s,
                                             res.truth_ball.vy_mm_s) if res.truth_ball else (NAN,) * 4),
            "pixel": (a.pixel[i], (v.pixel_x, v.pixel_y, v.pixel_radius) if v.seen else (NAN,) * 3),
            "their": (a.their[i], (res.their_ball.x_mm, res.their_ball.y_mm) if res.their_ball else (NAN, NAN)),
        }
        if b.seen:
            seen_ns = tick.time_ns
        for name, (got, want) in rows.items():
            assert _same(list(got), list(want)), (name, i, list(got), list(want))
        texts = {
            "state": (a.state[i], d.state if d else None), "action": (a.action[i], d.action if d else None),
            "reason": (a.reason[i], d.reason if d else None), "region": (a.region[i], d.region if d else None),
            "why_not": (a.why_not[i], d.why_not if d else ""),
            "stance": (a.stance[i], tick.motion.stance if tick.motion else None), "mode": (a.mode[i], b.mode),
            "logged_state": (a.logged_state[i], ld.state if ld else None),
            "logged_action": (a.logged_action[i], ld.action if ld else None),
            "logged_reason": (a.logged_reason[i], ld.reason if ld else None),
            "camera": (a.cameras[i], v.camera if v.seen else None),
        }
        for name, (got, want) in texts.items():
            assert got == want, (name, i, got, want)
        jpegs += [(tick.frame, tick.time_ns, im.camera, im.data) for im in res.images if im.encoding == "jpeg"]
    assert a.images == jpegs and len(jpegs) >= 3
    # every optional part is present on some ticks and absent on others
    flags = {"pose": a.has_pose, "seen": a.seen, "decision": a.has_decision, "logged": a.has_logged,
             "differs": a.differs, "team": a.team_valid, "their": np.isfinite(a.their[:, 0]),
             "pixel": np.isfinite(a.pixel[:, 0]), "truth": np.isfinite(a.truth_ball[:, 0]),
             "truth_self": np.isfinite(a.truth_self[:, 0]), "logged_ball": np.isfinite(a.logged_field[:, 0])}
    for name, f in flags.items():
        assert f.any() and not f.all(), name


def test_covariances_are_rotated_into_the_field():
    res = next(x for x in synthetic.make_results(3) if x.robot == 2)    # heading 0.9 pi
    col = RobotColumns(2)
    col.add(res)
    a = col.arrays()
    th = res.tick.pose.theta_rad
    rot = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    for got, cov in ((a.mov_cov_field[0], res.outputs.ball.moving.cov),
                     (a.sta_cov_field[0], res.outputs.ball.stationary.cov)):
        m = np.array([[cov[0][0], cov[0][1]], [cov[1][0], cov[1][1]]])
        assert np.allclose(got, rot @ m @ rot.T)
        assert not np.allclose(got, m)         # the rotation is not the identity here


def test_clear_keeps_the_role_and_the_last_sighting():
    results = _varied()
    col = RobotColumns(1)
    for res in results[:10]:
        col.add(res)
    last_seen = max(x.tick.time_ns for x in results[:10] if x.outputs.ball.seen)
    col.clear()
    assert len(col) == 0 and len(col.arrays()) == 0 and col.arrays().images == []
    assert col.role == "goalie"
    nxt = results[10]
    col.add(nxt)
    want = 0.0 if nxt.outputs.ball.seen else (nxt.tick.time_ns - last_seen) / 1e9
    assert col.arrays().unseen_s[0] == pytest.approx(want)
