"""Negative controls for what the sinks draw: the Rerun entities hold the TickResults'
values in the field frame, the chosen ball mode is the highlighted one, and the video shows
the robots and the chosen estimate where they are.

Expected positions are computed here with complex numbers (a field point is
pose + e^{i theta} * robot point), not with offnao.sinks.shapes or replay.core.geometry; the
inputs come from tests/synthetic.py, which builds TickResults without the pipeline.
"""

from __future__ import annotations

import cmath
import math
from collections import defaultdict

import av
import msgspec
import numpy as np
import pytest

from offnao.sinks import shapes as draw
from offnao.sinks.canvas import CAPTION_PX, FieldCanvas
from offnao.sinks.rerun.columns import RobotColumns
from offnao.sinks.rerun.rrd import write_rrd
from offnao.sinks.video import draw_robot, write_mp4
from replay.core.field import SPL2011

import synthetic

N_RRD = 30        # ticks per robot: the moving mode is chosen for k = 18..29, stationary before
N_VIDEO = 60      # stationary for k <= 17, moving again for k = 49..59 (ball far from robot 2)
VIDEO_SIZE = (1920, 1280)
ATOL_MM = 0.05    # Rerun stores float32 positions


# ---------------------------------------------------------------- independent geometry


def to_field(pose, x: float, y: float) -> tuple[float, float]:
    """A robot-frame point to the field frame: pose + e^{i theta} (x + i y)."""
    z = complex(pose[0], pose[1]) + cmath.exp(1j * pose[2]) * complex(x, y)
    return z.real, z.imag


def pose_of(res) -> tuple[float, float, float]:
    p = res.tick.pose
    return p.x_mm, p.y_mm, p.theta_rad


def packed(rgb) -> int:
    """0xRRGGBBAA, opaque."""
    r, g, b = rgb
    return (r << 24) | (g << 16) | (b << 8) | 0xFF


def unpack(c: int) -> tuple[int, int, int]:
    return (c >> 24) & 0xFF, (c >> 16) & 0xFF, (c >> 8) & 0xFF


# ---------------------------------------------------------------- the .rrd read back


read_entities = synthetic.read_entities


@pytest.fixture(scope="module")
def results():
    return synthetic.make_results(N_RRD)


@pytest.fixture(scope="module")
def rrd(tmp_path_factory, results):
    path = tmp_path_factory.mktemp("content") / "out.rrd"
    write_rrd(results, path)
    return read_entities(path)


def ticks_of(results, rid):
    return [r for r in results if r.robot == rid]


def one_point(row) -> tuple[float, float]:
    pts = row["positions"]
    assert len(pts) == 1, pts
    return tuple(pts[0])


def test_pose_and_heading_are_the_logged_pose(rrd, results):
    """The robot is drawn at its logged pose, facing its logged heading."""
    for rid in (1, 2):
        pose_rows, head_rows = rrd[f"field/robots/{rid}/pose"], rrd[f"field/robots/{rid}/pose/heading"]
        ticks = ticks_of(results, rid)
        assert sorted(pose_rows) == [r.time_ns for r in ticks]
        for res in ticks:
            x, y, th = pose_of(res)
            assert one_point(pose_rows[res.time_ns]) == pytest.approx((x, y), abs=ATOL_MM)
            h = head_rows[res.time_ns]
            assert h["origins"][0] == pytest.approx([x, y], abs=ATOL_MM)
            assert h["vectors"][0] == pytest.approx([250.0 * math.cos(th), 250.0 * math.sin(th)], abs=1e-3)


@pytest.mark.parametrize("mode", ["moving", "stationary"])
def test_ball_modes_are_the_mode_estimates_in_the_field_frame(rrd, results, mode):
    """Each mode's point is that mode's robot-frame estimate carried through the pose."""
    for rid in (1, 2):
        rows = rrd[f"field/robots/{rid}/ball/{mode}"]
        vel = rrd[f"field/robots/{rid}/ball/moving/velocity"] if mode == "moving" else None
        for res in ticks_of(results, rid):
            pose, b = pose_of(res), res.outputs.ball
            est = b.moving if mode == "moving" else b.stationary
            other = b.stationary if mode == "moving" else b.moving
            want = to_field(pose, est.x[0], est.x[1])
            # the two modes are apart in the data, so drawing one at the other's place shows
            assert math.dist(want, to_field(pose, other.x[0], other.x[1])) > 20.0
            assert one_point(rows[res.time_ns]) == pytest.approx(want, abs=ATOL_MM), (rid, res.frame)
            if vel is not None:
                v = cmath.exp(1j * pose[2]) * complex(b.moving.x[2], b.moving.x[3])   # 1 s of motion
                assert vel[res.time_ns]["origins"][0] == pytest.approx(want, abs=ATOL_MM)
                assert vel[res.time_ns]["vectors"][0] == pytest.approx([v.real, v.imag], abs=1e-2)


def test_team_ball_is_drawn_where_it_is_in_the_field_frame(rrd, results):
    """The team ball is already field frame: drawn as is when valid, not drawn otherwise."""
    for rid in (1, 2):
        rows = rrd[f"field/robots/{rid}/team_ball"]
        n_valid = 0
        for res in ticks_of(results, rid):
            tb = res.outputs.team_ball
            if tb.valid:
                n_valid += 1
                # (taken as robot frame through the pose it would land elsewhere)
                assert math.dist((tb.x_mm, tb.y_mm), to_field(pose_of(res), tb.x_mm, tb.y_mm)) > 100.0
                assert one_point(rows[res.time_ns]) == pytest.approx((tb.x_mm, tb.y_mm), abs=ATOL_MM)
            else:
                assert rows[res.time_ns]["positions"] == []
        assert n_valid == N_RRD - 3


def test_truth_ball_is_the_true_ball(rrd, results):
    rows = rrd["field/truth/ball"]
    assert sorted(rows) == sorted(r.time_ns for r in results)
    for res in results:
        assert one_point(rows[res.time_ns]) == pytest.approx((res.truth_ball.x_mm, res.truth_ball.y_mm),
                                                             abs=ATOL_MM)


def test_the_chosen_mode_is_the_highlighted_one(rrd, results):
    """The mode the estimate chose is drawn in its full colour, larger and on top; the other
    dimmer and smaller (points, covariance ellipses and the velocity arrow alike)."""
    for rid in (1, 2):
        ticks = ticks_of(results, rid)
        modes = [r.outputs.ball.mode for r in ticks]
        assert {"moving", "stationary"} <= set(modes)            # both cases occur
        for mode, hue in (("moving", draw.MOVING), ("stationary", draw.STATIONARY)):
            subs = ["", "/cov"] + (["/velocity"] if mode == "moving" else [])
            for sub in subs:
                rows = rrd[f"field/robots/{rid}/ball/{mode}{sub}"]
                radii: dict[bool, set] = {True: set(), False: set()}
                order: dict[bool, set] = {True: set(), False: set()}
                for res in ticks:
                    chosen = res.outputs.ball.mode == mode
                    row = rows[res.time_ns]
                    (colour,) = row["colors"]
                    radii[chosen].update(row["radii"])
                    order[chosen].update(row.get("draw_order", []))
                    if chosen:
                        assert colour == packed(hue), (mode, sub, res.frame)
                    else:
                        got = unpack(colour)
                        assert all(g <= h for g, h in zip(got, hue)), (mode, sub, res.frame)
                        assert sum(got) < 0.8 * sum(hue), (mode, sub, res.frame)
                assert len(radii[True]) == 1 and len(radii[False]) == 1, radii
                assert abs(radii[True].pop()) > abs(radii[False].pop()), (mode, sub)
                if sub == "":
                    assert min(order[True]) > max(order[False])


# ---------------------------------------------------------------- uncertainty informs, does not hide

N_UNC = 60        # large covariances for k = 8..15, the ball unseen for k = 10..49 (unseen > 1 s from k = 40)
WALLS = (-SPL2011.length_mm / 2 - SPL2011.border_mm, SPL2011.length_mm / 2 + SPL2011.border_mm,
         -SPL2011.width_mm / 2 - SPL2011.border_mm, SPL2011.width_mm / 2 + SPL2011.border_mm)


two_sigma, unseen_seconds = synthetic.two_sigma, synthetic.unseen_seconds


@pytest.fixture(scope="module")
def uncertain(tmp_path_factory):
    res = synthetic.uncertain(synthetic.make_results(N_UNC))
    path = tmp_path_factory.mktemp("uncertain") / "u.rrd"
    write_rrd(res, path)
    return res, read_entities(path), synthetic.read_static(path)


def test_large_or_stale_uncertainty_is_faint_and_clipped(uncertain):
    """An ellipse or circle wider than 2 sigma = FAINT_RADIUS_MM (500 mm), or a ball mode's
    ellipse once the ball is unseen for more than FAINT_UNSEEN_S (1 s), is thin, nearly
    transparent and under every other mark; the others are drawn as before. Every outline
    stays inside the walls (the goalie's grown pose ellipse would cross the one behind it)."""
    res, rows, _ = uncertain
    kinds, spilled = defaultdict(set), 0
    for rid in (1, 2):
        ticks = ticks_of(res, rid)
        for r, unseen in zip(ticks, unseen_seconds(ticks)):
            b, pose, tb = r.outputs.ball, pose_of(r), r.outputs.team_ball
            cases = [("ball/moving/cov", two_sigma(b.moving.cov), unseen, to_field(pose, *b.moving.x[:2])),
                     ("ball/stationary/cov", two_sigma(b.stationary.cov), unseen, to_field(pose, *b.stationary.x[:2])),
                     ("pose/cov", two_sigma(r.tick.pose.cov), 0.0, pose[:2])]
            if tb.valid:
                cases.append(("team_ball/var", 2.0 * math.sqrt(tb.var_mm2), 0.0, (tb.x_mm, tb.y_mm)))
            for ent, radius, age, centre in cases:
                row = rows[f"field/robots/{rid}/{ent}"][r.time_ns]
                faint = radius > 500.0 or age > 1.0
                kinds[ent].add(faint)
                (colour,), (width,), (order,) = row["colors"], row["radii"], row["draw_order"]
                if faint:
                    assert colour & 0xFF <= 80 and abs(width) < 1.0 and order < 4.0, (ent, r.frame, row)
                else:
                    assert colour & 0xFF >= 150 and abs(width) >= 1.0 and order >= 5.0, (ent, r.frame, row)
                (strip,) = row["strips"]
                pts = np.asarray(strip)
                assert len(pts) > 8
                assert (pts[:, 0] >= WALLS[0] - 1e-3).all() and (pts[:, 0] <= WALLS[1] + 1e-3).all(), (ent, r.frame)
                assert (pts[:, 1] >= WALLS[2] - 1e-3).all() and (pts[:, 1] <= WALLS[3] + 1e-3).all(), (ent, r.frame)
                spilled += centre[0] - radius < WALLS[0] or centre[0] + radius > WALLS[1]
    assert set(kinds) == {"ball/moving/cov", "ball/stationary/cov", "pose/cov", "team_ball/var"}
    assert all(v == {True, False} for v in kinds.values()), kinds          # both cases drawn
    assert spilled > 0                                                     # clipping was needed


def test_the_chosen_mode_stays_the_most_visible_mark(uncertain):
    """The chosen mode's point: full colour and opaque, over every other mark of the field
    view (temporal or static, including the truth), and the largest of the screen-sized
    points, also while its ellipse is faint. Every mark has a draw order (no viewer default)."""
    res, rows, static = uncertain
    orders: dict[str, float] = {}
    for ent in set(rows) | set(static):
        if not ent.startswith("field/") or ent == "field":
            continue
        vals = list(static.get(ent, {}).get("draw_order", [])) + [
            v for row in rows.get(ent, {}).values() for v in row.get("draw_order", [])]
        assert vals, f"{ent} has no draw order"
        orders[ent] = max(vals)
    ui_points = [-v for ent, comps in static.items() if ent.startswith("field/")
                 for v in comps.get("radii", []) if v < 0]
    faint_chosen = 0
    for rid in (1, 2):
        for r in ticks_of(res, rid):
            chosen = r.outputs.ball.mode
            row = rows[f"field/robots/{rid}/ball/{chosen}"][r.time_ns]
            (colour,), (radius,), (order,) = row["colors"], row["radii"], row["draw_order"]
            assert colour == packed(draw.MOVING if chosen == "moving" else draw.STATIONARY)
            others = [o for e, o in orders.items() if not e.endswith(("ball/moving", "ball/stationary"))]
            other = rows[f"field/robots/{rid}/ball/{'stationary' if chosen == 'moving' else 'moving'}"][r.time_ns]
            assert order > max(others) and order > other["draw_order"][0], (r.frame, order, max(others))
            assert -radius > max(ui_points) and -radius > -other["radii"][0]
            faint_chosen += rows[f"field/robots/{rid}/ball/{chosen}/cov"][r.time_ns]["colors"][0] & 0xFF <= 80
    assert faint_chosen > 0


def test_the_crossing_point_is_drawn_in_its_rules_frame(tmp_path):
    """The robot rule's rel_intercept_y_mm is on the robot's own line x = 0 (pose + e^{i theta}
    (0 + i y)); the field rule's (field_intercept_x_mm, field_intercept_y_mm) is on our goal
    line as it is (given here on every even frame); the line runs from the chosen estimate to
    the point. Robot rule: the odd frames of k >= 40 (defending)."""
    res = [r if r.robot != 1 or r.frame % 2 else msgspec.structs.replace(r, outputs=msgspec.structs.replace(
        r.outputs, decision=msgspec.structs.replace(r.outputs.decision, rel_intercept_y_mm=None,
                                                    field_intercept_x_mm=-3000.0, field_intercept_y_mm=-5.0 * r.frame)))
           for r in synthetic.make_results(50)]
    rows = read_entities(write_rrd(res, tmp_path / "i.rrd").path)
    n = defaultdict(int)
    for r in ticks_of(res, 1):
        d, pose, b = r.outputs.decision, pose_of(r), r.outputs.ball
        if d.rel_intercept_y_mm is None and d.field_intercept_x_mm is None:
            assert rows["field/robots/1/goalie/intercept"][r.time_ns]["positions"] == []
            continue
        want = (to_field(pose, 0.0, d.rel_intercept_y_mm) if d.rel_intercept_y_mm is not None
                else (d.field_intercept_x_mm, d.field_intercept_y_mm))
        assert one_point(rows["field/robots/1/goalie/intercept"][r.time_ns]) == pytest.approx(want, abs=ATOL_MM)
        (line,) = rows["field/robots/1/goalie/intercept_line"][r.time_ns]["strips"]
        assert line == [pytest.approx(to_field(pose, b.x_mm, b.y_mm), abs=ATOL_MM), pytest.approx(want, abs=ATOL_MM)]
        n[d.rel_intercept_y_mm is not None] += 1
    assert n == {True: 5, False: 25}


def test_why_not_is_shown_beside_the_reason(tmp_path):
    """The Decision panel shows the goalie's "why not" line after the reason when it has one
    (and no such line when it has none); the decision log's entry carries it too."""
    res = synthetic.with_why_not(synthetic.make_results(N_RRD))
    write_rrd(res, tmp_path / "w.rrd")
    rows = read_entities(tmp_path / "w.rrd")
    for r in ticks_of(res, 1):
        (doc,) = rows["text/robots/1/decision"][r.time_ns]["text"]
        why = synthetic.why_not_text(r.frame - 100)
        assert doc.index(r.outputs.decision.reason) < doc.index(f"**why not:** {why}") if why else "why not" not in doc
    log = {t: row["text"][0] for t, row in rows["log/robots/1/decisions"].items()}
    goalie = ticks_of(res, 1)
    assert log[goalie[0].time_ns].endswith("why not: " + synthetic.why_not_text(0))       # k = 0: has one
    assert "why not" not in log[goalie[20].time_ns]                                       # k = 20: none


# ---------------------------------------------------------------- the video decoded


class Pixels:
    """Field mm -> video pixel, re-derived from the field's size: the field and its border
    fill the picture above the caption band, centred, at the larger scale that fits."""

    def __init__(self, field, size):
        self.w, self.h = size[0] // 2 * 2, size[1] // 2 * 2
        ext_x = field.length_mm + 2 * field.border_mm
        ext_y = field.width_mm + 2 * field.border_mm
        fh = self.h - CAPTION_PX
        self.scale = min(self.w / ext_x, fh / ext_y)
        self.x0, self.y0 = self.w / 2, fh / 2            # the centre spot

    def __call__(self, xy) -> tuple[int, int]:
        return int(round(self.x0 + self.scale * xy[0])), int(round(self.y0 - self.scale * xy[1]))


def patch(img: np.ndarray, xy: tuple[int, int], r: int = 1) -> np.ndarray:
    """Median colour of the (2r+1)^2 neighbourhood of pixel (x, y)."""
    x, y = xy
    return np.median(img[y - r:y + r + 1, x - r:x + r + 1].reshape(-1, 3).astype(float), axis=0)


def near(got: np.ndarray, rgb, tol: float = 35.0) -> bool:
    return float(np.abs(got - np.asarray(rgb, float)).max()) <= tol


@pytest.fixture(scope="module")
def video(tmp_path_factory):
    # goalie_state_every: the goalie stays in "wait", so no intercept line starts on the estimate
    res = synthetic.make_results(N_VIDEO, goalie_state_every=10_000)
    path = tmp_path_factory.mktemp("video") / "g.mp4"
    s = write_mp4(res, path, robot=1, size=VIDEO_SIZE)
    with av.open(str(path)) as c:
        frames = [f.to_ndarray(format="rgb24") for f in c.decode(video=0)]
    assert s.frames == len(frames) == N_VIDEO
    return res, frames, Pixels(SPL2011, VIDEO_SIZE)


def test_pixels_match_the_field_picture(video):
    """Sanity of the re-derived mapping: the centre spot and a penalty spot are white."""
    _, frames, px = video
    img = frames[0]
    for xy in ((0.0, 0.0), (-(SPL2011.length_mm / 2 - SPL2011.penalty_spot_mm), 0.0)):
        assert near(patch(img, px(xy)), draw.LINE_WHITE, 30), xy


def seg_dist(p, a, b) -> float:
    """Distance of point p from segment a-b."""
    ax, ay = b[0] - a[0], b[1] - a[1]
    t = ((p[0] - a[0]) * ax + (p[1] - a[1]) * ay) / max(ax * ax + ay * ay, 1e-9)
    t = min(1.0, max(0.0, t))
    return math.dist(p, (a[0] + t * ax, a[1] + t * ay))


def clear_of_the_ball(p, shown) -> bool:
    """No ball mark of the robots in `shown` (estimates, their ellipses, the team ball and its
    variance circle, the truth ball) within 600 mm of field point p, nor a velocity arrow
    (1 s of the moving mode's motion) within 80 mm."""
    for r in shown:
        tb = r.truth_ball
        if math.dist(p, (tb.x_mm, tb.y_mm)) < 600.0:
            return False
        pose, mov = pose_of(r), r.outputs.ball.moving
        a = to_field(pose, mov.x[0], mov.x[1])
        v = cmath.exp(1j * pose[2]) * complex(mov.x[2], mov.x[3])
        if seg_dist(p, a, (a[0] + v.real, a[1] + v.imag)) < 80.0:
            return False
    return True


def test_video_draws_the_robots_at_their_poses(video):
    """Each frame shows the followed robot (1) at its pose, and robot 2 at its last pose, in
    their colours. Sampled 30 mm behind the centre: off the goalie's line (through the pose),
    the heading line and label (in front), and inside the covariance ellipse; frames where
    the ball's marks pass over the robot are left out."""
    res, frames, px = video
    latest = {}
    i = 0
    checked = defaultdict(int)
    for r in res:
        latest[r.robot] = r
        if r.robot != 1:
            continue
        img = frames[i]
        i += 1
        for rid, last in sorted(latest.items()):
            x, y, th = pose_of(last)
            back = (x - 30.0 * math.cos(th), y - 30.0 * math.sin(th))
            if not clear_of_the_ball(back, latest.values()):
                continue
            got = patch(img, px(back))
            assert near(got, draw.robot_colour(rid)), (rid, last.frame, got)
            checked[rid] += 1
    assert checked[1] == N_VIDEO and checked[2] >= 15, checked
    # robot 1's and robot 2's colours are told apart at this tolerance
    assert not near(np.asarray(draw.robot_colour(1), float), draw.robot_colour(2))


def test_video_draws_the_chosen_estimate(video):
    """The followed robot's chosen mode is drawn where its estimate is, in that mode's full
    colour. Frames are used where no other mark of that colour is close (robot 2's modes,
    the unchosen mode) and the ball is away from robot 2's body."""
    res, frames, px = video
    last2 = None
    i = 0
    used = defaultdict(int)
    for r in res:
        if r.robot == 2:
            last2 = r
            continue
        img = frames[i]
        i += 1
        b, pose = r.outputs.ball, pose_of(r)
        est = b.moving if b.mode == "moving" else b.stationary
        other = b.stationary if b.mode == "moving" else b.moving
        want = px(to_field(pose, est.x[0], est.x[1]))
        hue, other_hue = (draw.MOVING, draw.STATIONARY) if b.mode == "moving" else (draw.STATIONARY, draw.MOVING)
        marks = [px(to_field(pose, other.x[0], other.x[1]))]
        if last2 is not None:
            b2, p2 = last2.outputs.ball, pose_of(last2)
            marks += [px(to_field(p2, m.x[0], m.x[1])) for m in (b2.moving, b2.stationary)]
            if math.dist(to_field(pose, est.x[0], est.x[1]), p2[:2]) < 400.0:
                continue
        if min(math.dist(want, m) for m in marks) < 8.0:
            continue
        got = patch(img, want)
        assert near(got, hue), (b.mode, r.frame, got)
        assert not near(got, other_hue) and not near(got, draw.dim(hue))
        used[b.mode] += 1
    assert used["moving"] >= 8 and used["stationary"] >= 12, used


def test_video_fades_faint_uncertainty():
    """The video has no alpha: a faint outline is drawn faded into the field's green. The team
    ball's circle (2 sqrt(var)), sampled at its vertices: full TEAM colour at k = 4, the faded
    colour at k = 10 (variance 4e5 mm², 2 sigma = 1265 mm > 500)."""
    res = [r for r in synthetic.uncertain(synthetic.make_results(12)) if r.robot == 1]
    cv, px = FieldCanvas(SPL2011, VIDEO_SIZE), Pixels(SPL2011, VIDEO_SIZE)
    faded = tuple(g + 0.3 * (c - g) for c, g in zip(draw.TEAM, draw.FIELD_GREEN))
    for k, want, not_want in ((4, draw.TEAM, faded), (10, faded, draw.TEAM)):
        col = RobotColumns(1)
        col.add(res[k])
        img = cv.background.copy()
        draw_robot(img, cv, col.arrays())
        tb = res[k].outputs.team_ball
        rad = 2.0 * math.sqrt(tb.var_mm2)
        ring = [px((tb.x_mm + rad * math.cos(a), tb.y_mm + rad * math.sin(a)))
                for a in np.linspace(0, 2 * math.pi, 32, endpoint=False)]
        rgb = [img[y, x, ::-1].astype(float) for x, y in ring if 0 <= x < img.shape[1] and 0 <= y < img.shape[0]]
        assert sum(near(c, want, 45) for c in rgb) >= 0.6 * len(rgb), k     # (anti-aliased: blended)
        assert not any(near(c, not_want, 30) for c in rgb), k
