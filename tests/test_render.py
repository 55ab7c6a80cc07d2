"""The Rerun sink: write an .rrd from synthetic TickResults and read it back with
rerun's own reader (entities, row counts, timelines, blueprint), plus the shared geometry."""

from __future__ import annotations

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

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
import rerun.chunk as rrc  # noqa: E402

from offnao.sinks import shapes as draw  # noqa: E402
from offnao.sinks.rerun.blueprint import default_blueprint  # noqa: E402
from offnao.sinks.rerun.live import stream  # noqa: E402
from offnao.sinks.rerun.rrd import write_rrd  # noqa: E402
from replay.core.field import SPL2011, SPL2020  # noqa: E402

import synthetic  # noqa: E402

N = 50  # ticks per robot


def read_rows(path) -> tuple[dict[str, int], set[str], set[str]]:
    """(temporal rows per entity, static entities, timeline names) of an .rrd."""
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
