"""End to end through the real command line: sim -> replay --check/--diff -> exports -> demo."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

OFFNAO = str(Path(sys.executable).with_name("offnao"))


def run(*args, timeout=300) -> subprocess.CompletedProcess:
    return subprocess.run([OFFNAO, *map(str, args)], capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def penalty_log(tmp_path_factory):
    out = tmp_path_factory.mktemp("e2e") / "pen.mcap"
    p = run("sim", "penalty", "--shots", 2, "--seed", 5, "--out", out)
    assert p.returncode == 0, p.stderr
    assert "saved" in p.stdout
    return out


def test_replay_check_is_exact_on_a_simulator_log(penalty_log):
    p = run("replay", penalty_log, "--check")
    assert p.returncode == 0, p.stdout + p.stderr
    assert "every compared output equals the logged one" in p.stdout


def test_check_fails_with_a_changed_parameter(penalty_log):
    p = run("replay", penalty_log, "--check", "--set", "filters.imm_kick_rate_per_s=50")
    assert p.returncode == 1
    assert "mismatch at robot 1 frame" in p.stdout


def test_diff_lists_frames_and_counts(penalty_log):
    p = run("replay", penalty_log, "--diff", "--set", "behaviour.penalty_dive_distance_mm=1", "--json")
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    assert d["diff"]["differing_frames"] > 0
    assert d["diff"]["differing_frames"] == len(d["diff"]["frames"])
    f = d["diff"]["frames"][0]
    assert f["logged_action"] != f["action"] or f["logged_state"] != f["state"]
    runs = d["diff"]["runs"]
    assert runs[0] == {"robot": f["robot"], "frame": f["frame"]}
    assert 1 <= len(runs) <= len(d["diff"]["frames"])
    assert f["logged_reason"] and f["reason"]


def test_exports_read_back(penalty_log, tmp_path):
    rrd, mp4, ann = tmp_path / "a.rrd", tmp_path / "a.mp4", tmp_path / "a.mcap"
    p = run("replay", penalty_log, "--rrd", rrd, "--video", mp4, "--mcap", ann)
    assert p.returncode == 0, p.stderr
    import av
    from rerun.chunk import RrdReader

    with av.open(str(mp4)) as c:
        s = c.streams.video[0]
        assert s.codec_context.name == "h264"
        frames = sum(1 for _ in c.decode(video=0))
    ticks = json.loads(run("info", penalty_log, "--json").stdout)
    n_vision = next(t["messages"] for t in ticks["topics"] if t["topic"] == "/robot/1/vision/ball")
    assert frames == n_vision
    entities = {str(c.entity_path) for c in RrdReader(str(rrd)).stream().to_chunks()}
    assert any("field/robots/1/ball/moving" in e for e in entities)
    assert any("plots/robots/1/w" in e for e in entities)
    info = json.loads(run("info", ann, "--json").stdout)
    topics = {t["topic"]: t["messages"] for t in info["topics"]}
    assert topics["/robot/1/behaviour"] == n_vision and topics["/robot/1/vision/ball"] == n_vision
    assert run("replay", ann, "--check").returncode == 0


def test_bad_input_is_one_line_exit_2(tmp_path):
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"\x00not an mcap file" * 100)
    for args in (("info", junk), ("replay", junk), ("replay", tmp_path / "missing.mcap"),
                 ("replay", junk, "--set", "nonsense")):
        p = run(*args)
        assert p.returncode == 2, (args, p.stderr)
        assert "Traceback" not in p.stderr
        assert len(p.stderr.strip().splitlines()) == 1 and p.stderr.startswith("offnao: error:")


def test_bad_override_names_the_key(penalty_log):
    p = run("replay", penalty_log, "--set", "filters.no_such_key=3")
    assert p.returncode == 2 and "no_such_key" in p.stderr and "Traceback" not in p.stderr


def test_truncated_log_replays_with_one_warning(penalty_log, tmp_path):
    data = penalty_log.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    p = run("replay", cut)
    assert p.returncode == 0, p.stderr
    warnings = [l for l in p.stderr.splitlines() if "truncated" in l]
    assert len(warnings) == 1 and "recovered" in warnings[0]
    assert "replayed" in p.stdout


def test_demo_writes_its_outputs(tmp_path):
    out = tmp_path / "out"
    p = run("demo", "--out", out, timeout=600)
    assert p.returncode == 0, p.stdout + p.stderr
    for name in ("penalty.mcap", "match.mcap", "penalty.rrd", "match.rrd", "penalty.mp4", "summary.json"):
        assert (out / name).stat().st_size > 0, name
    s = json.loads((out / "summary.json").read_text())
    assert s["penalty"]["check_ok"] and s["match"]["check_ok"]
    assert s["penalty"]["replay"]["ticks"] > 0


def test_rrd_threshold_line_follows_the_config(penalty_log, tmp_path):
    from rerun.chunk import RrdReader

    rrd = tmp_path / "thr.rrd"
    assert run("replay", penalty_log, "--rrd", rrd, "--set", "filters.mode_threshold=6.5").returncode == 0
    values = set()
    for c in RrdReader(str(rrd)).stream().to_chunks():
        if str(c.entity_path).endswith("w/threshold") and not c.is_static:
            values.update(v[0] for v in c.to_record_batch().column("Scalars:scalars").to_pylist())
    assert values == {6.5}
