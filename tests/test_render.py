"""The Rerun sink: write an .rrd from synthetic TickResults and read it back with
rerun's own reader (entities, row counts, timelines, blueprint), plus the shared geometry."""

from __future__ import annotations

import cmath
import json
import math
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import msgspec
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
import rerun.chunk as rrc  # noqa: E402

from offnao.sinks import shapes as draw  # noqa: E402
from offnao.sinks.rerun import view  # noqa: E402
from offnao.sinks.rerun.blueprint import default_blueprint  # noqa: E402
from offnao.sinks.rerun.live import stream  # noqa: E402
from offnao.sinks.rerun.rrd import write_rrd  # noqa: E402
from replay.core.field import SPL2011, SPL2020  # noqa: E402

import synthetic  # noqa: E402

N = 50  # ticks per robot


read_rows = synthetic.read_rows


@pytest.fixture(scope="module")
def rrd(tmp_path_factory):
    path = tmp_path_factory.mktemp("rrd") / "out.rrd"
    summary = write_rrd(synthetic.make_results(N), path, recording_name="synthetic")
    return path, summary


def test_entities_and_rows(rrd):
    path, summary = rrd
    rows, static, timelines = read_rows(path)
    assert summary.ticks == 2 * N and summary.robots == (1, 2)
    for e in ("field", "field/markings", "field/box", "field/goals", "field/centre_circle", "field/spots"):
        assert e in static
    for rid in (1, 2):
        b = f"field/robots/{rid}"
        for e in ("pose", "pose/heading", "pose/cov", "vision", "ball/moving", "ball/moving/cov",
                  "ball/moving/velocity", "ball/stationary", "ball/stationary/cov", "team_ball",
                  "team_ball/var"):
            assert rows[f"{b}/{e}"] == N, e
        p = f"plots/robots/{rid}"
        for e in ("w/value", "w/threshold", "distance/estimate", "distance/truth", "speed/estimate",
                  "speed/truth", "variance/ball", "variance/pose"):
            assert rows[f"{p}/{e}"] == N, e
        seen = sum(1 for k in range(N) if k % 7 != 3)
        assert rows[f"{p}/distance/vision"] == seen
        assert rows[f"{p}/variance/team"] == N - 3          # team ball invalid for k <= 2
        assert rows[f"states/robots/{rid}/mode"] >= 2
    # goalie-only entities
    for e in ("squat_range", "dive_range", "intercept", "intercept_line"):
        assert rows[f"field/robots/1/goalie/{e}"] == N
        assert f"field/robots/2/goalie/{e}" not in rows
    assert rows["states/robots/1/state"] == 3               # wait, track, defend (N=50, every 20)
    assert rows["log/robots/1/decisions"] == 3
    assert rows["text/robots/1/decision"] == N
    assert "states/robots/2/state" not in rows
    # truth: one row per distinct truth time
    assert rows["field/truth/ball"] == 2 * N
    assert rows["field/truth/robots"] == 2 * N
    # what the sink says it wrote is what the file holds
    assert rows == summary.rows
    assert timelines == {"frame", "time"}


def test_blueprint_saved(rrd):
    path, _ = rrd
    reader = rrc.RrdReader(path)
    assert len(reader.recordings()) == 1
    bps = reader.blueprints()
    assert len(bps) == 1
    chunks = reader.stream(store=bps[0]).to_chunks()
    paths = {c.entity_path for c in chunks}
    assert any("view" in p for p in paths), paths


def test_rrd_verify(rrd):
    path, _ = rrd
    exe = Path(sys.executable).parent / "rerun"
    exe = str(exe) if exe.exists() else shutil.which("rerun")
    if not exe:
        pytest.skip("no rerun binary")
    out = subprocess.run([exe, "rrd", "verify", str(path)], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr


def test_values_round_trip(rrd):
    path, _ = rrd
    results = synthetic.make_results(N)
    want = [r.outputs.ball.weight for r in results if r.robot == 1]
    for chunk in rrc.RrdReader(path).stream().to_chunks():
        if chunk.entity_path == "/plots/robots/1/w/value" and not chunk.is_static:
            rb = chunk.to_record_batch()
            col = [n for n in rb.schema.names if n.endswith("scalars")][0]
            got = [v[0] for v in rb.column(col).to_pylist()]
            frames = rb.column("frame").to_pylist()
            assert frames == [r.frame for r in results if r.robot == 1]
            assert np.allclose(got, want)
            return
    pytest.fail("no w series")


def test_generator_flushes_and_robot_filter(tmp_path):
    gen = (r for r in synthetic.make_results(N))
    s = write_rrd(gen, tmp_path / "a.rrd", flush_every=17, robots=[1], threshold=0.01)
    rows, _, _ = read_rows(tmp_path / "a.rrd")
    assert s.robots == (1,) and s.ticks == N
    assert rows["field/robots/1/pose"] == N
    assert not any(k.startswith("field/robots/2") for k in rows)
    assert rows["states/robots/1/state"] == 3                # change detection survives flushes
    assert rows["log/robots/1/decisions"] == 3


def test_threshold_from_config():
    class F:
        mode_threshold = 0.02

    class P:
        filters = F()

    assert draw.w_threshold(P()) == 0.02
    assert draw.w_threshold(None) == draw.DEFAULT_W_THRESHOLD
    assert draw.w_threshold(P(), threshold=0.5) == 0.5


def test_blueprint_builds():
    bp = default_blueprint([2, 1], roles={1: "goalie"}, field=SPL2020)
    assert bp is not None


# ---------------------------------------------------------------- geometry


def test_cov_ellipse_is_the_n_sigma_contour():
    rng = np.random.default_rng(1)
    a = rng.normal(size=(20, 2, 2))
    cov = a @ np.swapaxes(a, 1, 2) + 1e-3 * np.eye(2)
    mean = rng.normal(size=(20, 2)) * 1000
    poly = draw.cov_ellipses(mean, cov, n_sigma=2.0)
    d = poly - mean[:, None]
    q = np.einsum("nki,nij,nkj->nk", d, np.linalg.inv(cov), d)
    assert np.allclose(q, 4.0)
    assert np.allclose(poly[:, 0], poly[:, -1])              # closed


def test_cov_ellipse_degenerate_is_finite():
    poly = draw.cov_ellipses([[1.0, 2.0]], [[[np.nan, 0], [0, -1.0]]])
    assert np.all(np.isfinite(poly))


def test_frames():
    pose = np.array([[1000.0, -500.0, math.pi / 2]])
    assert np.allclose(draw.robot_to_field(pose, [[100.0, 0.0]]), [[1000.0, -400.0]])
    assert np.allclose(draw.polar_to_robot([100.0], [math.pi / 2]), [[0.0, 100.0]])
    assert np.allclose(draw.rotate_vectors([math.pi / 2], [[1.0, 0.0]]), [[0.0, 1.0]])
    cov = draw.rotate_cov([math.pi / 2], [[[4.0, 0.0], [0.0, 1.0]]])
    assert np.allclose(cov, [[[1.0, 0.0], [0.0, 4.0]]])


def test_goalie_line():
    pose = np.array([[-2800.0, 0.0, 0.0]])
    g = draw.goalie_line(pose)
    assert np.allclose(g.squat[0], [[-2800, -100], [-2800, 100]])
    assert np.allclose(g.dive[0], [[[-2800, -800], [-2800, -100]], [[-2800, 100], [-2800, 800]]])


def test_intercept_points_follow_the_rule_that_made_them():
    """The robot rule's y lies on the robot's own line through its pose; the field rule's
    point is on the goal line as it is. (The field rule's y was drawn as robot-frame: 570 mm
    off in the review's example, a goalie at (-2700, 300) turned 0.5 rad.)"""
    pose = np.array([[-2700.0, 300.0, 0.5], [-2700.0, 300.0, 0.5], [-2700.0, 300.0, 0.5]])
    rel = np.array([250.0, np.nan, np.nan])
    fld = np.array([[np.nan, np.nan], [-3000.0, -120.0], [np.nan, np.nan]])
    pts = draw.intercept_points(pose, rel, fld)
    assert pts[0] == pytest.approx([-2700.0 - 250.0 * math.sin(0.5), 300.0 + 250.0 * math.cos(0.5)])
    assert pts[1] == pytest.approx([-3000.0, -120.0])
    assert np.isnan(pts[2]).all()


def test_field_layers():
    lay = draw.field_layers(SPL2011)
    assert len(lay.boxes) == 2 and len(lay.goals) == 2 and len(lay.circle) == 1 and len(lay.markings) == 2
    assert lay.posts.shape == (4, 2)


# ---------------------------------------------------------------- layout: legends, the field view's start

# the colours' names, by the nearest of these (written out here, not offnao's table)
NAMED = {"orange": (255, 140, 0), "light blue": (60, 170, 255), "purple": (170, 90, 255), "pink": (255, 80, 200),
         "white": (255, 255, 255), "grey": (200, 200, 200), "blue": (40, 100, 255), "cyan": (0, 220, 220)}


def _name(packed: int) -> str:
    rgb = np.array([(packed >> 24) & 255, (packed >> 16) & 255, (packed >> 8) & 255])
    return min(NAMED, key=lambda n: float(np.abs(rgb - NAMED[n]).sum()))


def test_legends_never_cover_the_data(rrd):
    """Every time series hides its in-plot legend (at this size any corner of it covers data)
    and its title names each series it shows by the colour the series is drawn in."""
    path, _ = rrd
    views = [v for v in synthetic.read_views(path).values() if v["class"] == "TimeSeries"]
    static = synthetic.read_static(path)
    assert len(views) == 8                                   # 4 per robot
    for v in views:
        assert v.get("PlotLegend:visible") is False, v
        series = [c for e, c in static.items() if "/" + e.rsplit("/", 1)[0] == v["origin"] and "names" in c]
        assert series, v
        listed = v["name"].split(" · ", 1)[1].split(", ")
        assert len(listed) >= len(series)
        for c in series:
            assert any(item.endswith(" " + _name(c["colors"][0])) for item in listed), (v["name"], c)


def _positions(robots: dict, others=()) -> view.Positions:
    p = view.Positions()
    for rid, xy in robots.items():
        p.robot(rid, np.array(xy, float))
    p.point(np.array(others, float).reshape(-1, 2))
    return p


def test_field_view_starts_where_the_action_is():
    """Hand-worked on SPL2011 (goal lines at x = +-3000, walls at +-3400 / +-2400, box 600 x
    2200, goal 500 deep, spot 1800 in): points in our end -> that end (goal, box, spot and
    the points, 300 mm around, widened to 1.6:1 towards the centre); one point past
    spot + 500 mm -> not an end; a match -> the whole field; --robot -> 1500 mm around it."""
    robot = {1: [(-2900, 200), (-2600, 900)]}
    balls = [(-1500, 1800), (-2000, 300)]
    b = view.field_view(SPL2011, _positions(robot, balls))
    # x: [-3500 (goal back), -1200 (spot)] +- 300 -> [-3550 (goal back + 50), -900]; y: [-1100, 1800] +- 300
    # -> [-1400, 2100]; widened to 1.6 * 3500 = 5600 wide: x max -900 + 2950
    assert (b.kind, b.xmin, b.xmax, b.ymin, b.ymax) == ("penalty", -3550.0, 2050.0, -1400.0, 2100.0)
    assert b.view_range() == ([-3550.0, 2050.0], [-2100.0, 1400.0])          # the view draws y down
    assert view.field_view(SPL2011, _positions(robot, balls + [(-600, 300)])).kind == "field"
    assert view.field_view(SPL2011, _positions(robot, balls), scenario="match").kind == "field"
    spread = _positions({**robot, 2: [(2000, 0)]}, balls)
    assert view.field_view(SPL2011, spread, scenario="penalty").kind == "penalty"
    b = view.field_view(SPL2011, spread, follow=1)
    # poses x [-2900, -2600], y [200, 900]: centre (-2750, 550), half sizes 150 + 1500, 350 + 1500; walls
    assert (b.kind, b.xmin, b.xmax, b.ymin, b.ymax) == ("robot 1", -3400.0, -1100.0, -1300.0, 2400.0)


def test_field_view_is_saved_in_the_views_frame(tmp_path):
    """The blueprint's VisualBounds2D is the field view's frame: y flipped (the field's
    transform flips y once), checked on an asymmetric view around robot 2 held at (300, 600)."""
    res = [msgspec.structs.replace(r, tick=msgspec.structs.replace(r.tick, pose=msgspec.structs.replace(
        r.tick.pose, x_mm=300.0, y_mm=600.0))) if r.robot == 2 else r for r in synthetic.make_results(20)]
    s = write_rrd(res, tmp_path / "f.rrd", follow=2)
    (field,) = [v for v in synthetic.read_views(tmp_path / "f.rrd").values() if v["name"] == "Field"]
    assert s.view == "robot 2"
    assert field["VisualBounds2D:range"] == {"x_range": [-1200.0, 1800.0], "y_range": [-2100.0, 900.0]}


def test_replay_options_reach_the_sinks(tmp_path):
    """offnao replay passes the log's scenario, the first --robot and what-if (any of --set,
    --config, --preset) to the Rerun sinks."""
    import argparse

    from offnao.cli.replay import _render_opts
    from replay.io.writer import LogWriter
    log = tmp_path / "meta.mcap"
    with LogWriter(log, metadata={"scenario": "penalty"}):
        pass
    rp = argparse.Namespace(path=str(log))
    plain = argparse.Namespace(overrides=[], config=None, preset=None, robot=None)
    assert _render_opts(plain, rp) == {"whatif": False, "scenario": "penalty", "follow": None}
    for change in ({"overrides": ["filters.mode_threshold=0.01"]}, {"config": "x.toml"}, {"preset": "seed"}):
        args = argparse.Namespace(**{**vars(plain), **change, "robot": [3, 1]})
        assert _render_opts(args, rp) == {"whatif": True, "scenario": "penalty", "follow": 3}, change


# ---------------------------------------------------------------- what-if beside what happened


def _changes(pairs):
    """(time, value) where the value changes (a state lane's rows)."""
    return [(t, v) for i, (t, v) in enumerate(pairs) if i == 0 or v != pairs[i - 1][1]]


def test_whatif_draws_the_logged_beside_the_recomputed(tmp_path):
    """whatif=True: the logged ball beside the recomputed one, the logged state and action
    lanes, a lane of where the decisions differ and one diff/runs entry at the start of each
    run (synthetic: the logged goalie dives for k = 5..9 and 22..25); also across flushes.
    Without it, none of these."""
    res = synthetic.whatif(synthetic.make_results(30))
    rows = synthetic.read_entities(write_rrd(res, tmp_path / "w.rrd", whatif=True).path)
    goalie = [r for r in res if r.robot == 1]
    for r in res:
        p = r.tick.pose
        z = complex(p.x_mm, p.y_mm) + cmath.exp(1j * p.theta_rad) * complex(r.logged_ball.x_mm, r.logged_ball.y_mm)
        assert rows[f"field/robots/{r.robot}/ball/logged"][r.time_ns]["positions"] == [
            pytest.approx([z.real, z.imag], abs=0.05)]
    lanes = {"state_logged": [(r.time_ns, r.logged_decision.state) for r in goalie],
             "action_logged": [(r.time_ns, r.logged_decision.action) for r in goalie],
             "decision_diff": [(r.time_ns, "differs" if r.logged_decision.action != r.outputs.decision.action
                                else "same") for r in goalie]}
    for lane, pairs in lanes.items():
        got = sorted((t, row["state"][0]) for t, row in rows[f"states/robots/1/{lane}"].items())
        assert got == _changes(pairs), lane
    runs = sorted(rows["diff/runs"].items())
    assert [t for t, _ in runs] == [goalie[5].time_ns, goalie[22].time_ns]
    (first,), (second,) = (row["text"] for _, row in runs)
    assert "frame 105" in first and "5 frames differ" in first and "logged dive/dive_left → now wait/stand" in first
    assert "frame 122" in second and "4 frames differ" in second and "now track/walk" in second
    flushed = synthetic.read_entities(write_rrd(iter(res), tmp_path / "f.rrd", whatif=True, flush_every=3).path)
    assert flushed["diff/runs"] == rows["diff/runs"]
    assert flushed["states/robots/1/decision_diff"] == rows["states/robots/1/decision_diff"]
    plain = synthetic.read_entities(write_rrd(res, tmp_path / "p.rrd").path)
    assert not [e for e in plain if e.startswith("diff") or e.endswith(("logged", "decision_diff"))]


def test_whatif_replay_marks_the_diff_runs(tmp_path):
    """`offnao replay LOG --rrd --diff --set ...` on a simulated penalty: the .rrd's diff/runs
    entries are the runs --diff reports, beside the logged lanes; the field view starts at our
    goal's end (the log's scenario). Without a config change: no what-if entities."""
    offnao = [sys.executable, "-m", "offnao"]
    log = tmp_path / "pen.mcap"
    subprocess.run(offnao + ["sim", "penalty", "--shots", "2", "--seed", "1", "--out", str(log)], check=True,
                   capture_output=True, timeout=120)
    run = subprocess.run(offnao + ["replay", str(log), "--rrd", str(tmp_path / "w.rrd"), "--diff", "--json",
                                   "--set", "behaviour.penalty_confirm_frames=7"],
                         check=True, capture_output=True, text=True, timeout=120)
    out = json.loads(run.stdout)
    want = out["diff"]["runs"]
    assert f"field view: penalty, what-if: {len(want)} runs" in out["outputs"][0]
    rows = synthetic.read_entities(tmp_path / "w.rrd")
    got = [row["text"][0] for _, row in sorted(rows["diff/runs"].items())]
    assert len(want) >= 2 and len(got) == len(want)
    for text, w in zip(got, want):
        assert f"robot {w['robot']} frame {w['frame']} " in text, (text, w)
    assert "states/robots/1/state_logged" in rows and "field/robots/1/ball/logged" in rows
    (field,) = [v for v in synthetic.read_views(tmp_path / "w.rrd").values() if v["name"] == "Field"]
    x, y = field["VisualBounds2D:range"]["x_range"], field["VisualBounds2D:range"]["y_range"]
    assert x[0] <= -3500 and x[1] < 2400 and y[1] - y[0] < 4800            # our goal in, the other box out
    subprocess.run(offnao + ["replay", str(log), "--rrd", str(tmp_path / "p.rrd")], check=True,
                   capture_output=True, timeout=120)
    assert not [e for e in synthetic.read_entities(tmp_path / "p.rrd") if "logged" in e or e.startswith("diff")]


# ---------------------------------------------------------------- live


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_serve_binds_localhost(tmp_path):
    from offnao.sinks.rerun.live import _rerun_exe
    exe = _rerun_exe()
    if not Path(exe).exists() and not shutil.which(exe):
        pytest.skip("no rerun binary")
    g, w = _free_port(), _free_port()
    h = stream(synthetic.make_results(10), serve=True, grpc_port=g, web_port=w)
    saved = tmp_path / "served.rrd"
    try:
        assert isinstance(h, str) and str(h) == h.url
        assert h.url.startswith(f"http://127.0.0.1:{w}/") and "127.0.0.1" in h.grpc_url
        assert urllib.request.urlopen(h.url, timeout=10).status == 200
        assert h.summary.ticks == 20
        if shutil.which("ss"):
            out = subprocess.run(["ss", "-ltn"], capture_output=True, text=True).stdout
            for port in (g, w):
                lines = [ln for ln in out.splitlines() if f":{port} " in ln]
                assert lines and all("127.0.0.1" in ln for ln in lines), lines
        # a second client receives the recording from the proxy
        client = subprocess.Popen([exe, h.grpc_url, "--save", str(saved), "--bind", "127.0.0.1",
                                   "--port", str(_free_port())], stdout=subprocess.DEVNULL,
                                  stderr=subprocess.DEVNULL, start_new_session=True)
        try:
            deadline = time.monotonic() + 20
            rows = {}
            while time.monotonic() < deadline:
                time.sleep(0.5)
                if saved.exists() and saved.stat().st_size > 0:
                    try:
                        rows, _, _ = read_rows(saved)
                    except Exception:  # still being written
                        continue
                    if rows.get("field/robots/1/pose") == 10:
                        break
        finally:
            os.killpg(client.pid, signal.SIGKILL)
            client.wait(timeout=5)
        assert rows.get("field/robots/1/pose") == 10, rows
    finally:
        h.close()
    assert h.process.poll() is not None
    with socket.socket() as s:
        assert s.connect_ex(("127.0.0.1", g)) != 0          # the server is gone
