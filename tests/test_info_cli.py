"""`offnao info LOG [--json]`: its content on small offnao logs, its warnings, and the CLI's
exit codes and one-line errors on bad input."""

from __future__ import annotations

import json
import os
import random
import subprocess
import sys
from pathlib import Path

import pytest
from mcap.writer import Writer

from offnao.cli.main import main
from offnao.inspect.info import format_info, log_info
from replay.core import records as r
from replay.io.writer import LogWriter

from test_records import SAMPLES

SEC = 1_000_000_000
T0 = 5 * SEC
FRAME = SEC // 30  # 30 Hz camera


def _small_log(path, *, truth=True, extra=None) -> Path:
    """Robot 1 goalie and robot 2 striker (team 18), 61 camera frames = 2 s at 30 Hz."""
    with LogWriter(path, chunk_size=2048) as w:
        w.write("/game", r.GameState(state="playing"), T0)
        w.write("/robot/1/info", r.RobotInfo(player=1, team=18, role="goalie"), T0)
        w.write("/robot/2/info", r.RobotInfo(player=2, team=18, role="striker"), T0)
        for i in range(61):
            t = T0 + i * FRAME
            for robot in (1, 2):
                w.write(f"/robot/{robot}/odometry", SAMPLES[r.Odometry][0], t)
                w.write(f"/robot/{robot}/vision/ball", r.VisionBall(frame=i, seen=False), t)
            if truth and i % 3 == 0:  # 10 Hz
                w.write("/truth/ball", SAMPLES[r.TruthBall][0], t)
                w.write("/truth/robot/1", SAMPLES[r.TruthRobot][0], t)
        if extra:
            extra(w)
    return Path(path)


def _topic(d, name):
    (t,) = [t for t in d["topics"] if t["topic"] == name]
    return t


def test_info_of_a_small_log(tmp_path):
    path = _small_log(tmp_path / "s.mcap")
    d = log_info(str(path))
    assert d["file"] == str(path)
    assert d["format_version"] == r.FORMAT_VERSION and d["offnao_log"] is True
    assert d["start_ns"] == T0 and d["end_ns"] == T0 + 60 * FRAME
    assert d["duration_s"] == pytest.approx(60 * FRAME / 1e9, abs=1e-12)
    assert d["robots"] == [{"robot": 1, "player": 1, "team": 18, "role": "goalie"},
                           {"robot": 2, "player": 2, "team": 18, "role": "striker"}]
    assert d["ground_truth"] is True
    assert d["messages"] == 3 + 61 * 4 + 21 * 2
    assert [t["topic"] for t in d["topics"]] == sorted(
        ["/game", "/robot/1/info", "/robot/2/info", "/robot/1/odometry", "/robot/2/odometry",
         "/robot/1/vision/ball", "/robot/2/vision/ball", "/truth/ball", "/truth/robot/1"])
    vb = _topic(d, "/robot/1/vision/ball")
    assert vb["messages"] == 61 and vb["schema"] == "offnao.VisionBall" and vb["known"]
    assert vb["rate_hz"] == pytest.approx(30.0, rel=1e-6)
    assert _topic(d, "/truth/ball")["rate_hz"] == pytest.approx(10.0, rel=1e-6)
    assert _topic(d, "/truth/ball")["messages"] == 21
    assert _topic(d, "/game")["rate_hz"] is None and _topic(d, "/game")["messages"] == 1
    assert d["schemas"] == {f"offnao.{n}": "jsonschema" for n in
                            ("GameState", "Odometry", "RobotInfo", "TruthBall", "TruthRobot",
                             "VisionBall")}
    assert d["warnings"] == [] and d["invalid_messages"] == 0 and d["truncated"] is False


def test_info_without_truth_and_a_robot_without_info(tmp_path):
    def extra(w):
        w.write("/robot/5/odometry", SAMPLES[r.Odometry][0], T0 + SEC)
    d = log_info(str(_small_log(tmp_path / "s.mcap", truth=False, extra=extra)))
    assert d["ground_truth"] is False
    assert [x["robot"] for x in d["robots"]] == [1, 2, 5]
    assert d["robots"][2] == {"robot": 5}
    text = format_info(d)
    assert "truth:       no" in text
    assert "robots:      1 (goalie, team 18), 2 (striker, team 18), 5\n" in text


def test_truth_robot_alone_is_not_a_robot(tmp_path):
    path = tmp_path / "t.mcap"
    with LogWriter(path) as w:
        w.write("/truth/robot/4", SAMPLES[r.TruthRobot][0], 1)
    d = log_info(str(path))
    assert d["robots"] == [] and d["ground_truth"] is True


def test_info_text(tmp_path, capsys):
    path = _small_log(tmp_path / "s.mcap")
    assert main(["info", str(path)]) == 0
    out, err = capsys.readouterr()
    assert err == ""
    lines = out.splitlines()
    assert lines[0] == f"file:        {path}"
    assert f"format:      offnao log v{r.FORMAT_VERSION}" in lines
    assert "messages:    289" in lines
    assert "duration:    2.000 s" in lines
    assert "robots:      1 (goalie, team 18), 2 (striker, team 18)" in lines
    assert "truth:       yes" in lines
    (vb,) = [x for x in lines if x.strip().startswith("/robot/1/vision/ball")]
    assert vb.split() == ["/robot/1/vision/ball", "61", "30.00", "Hz", "offnao.VisionBall"]
    (game,) = [x for x in lines if x.strip().startswith("/game")]
    assert game.split() == ["/game", "1", "-", "offnao.GameState"]
    assert any(x.startswith("schemas:") and "offnao.TruthRobot [jsonschema]" in x for x in lines)
    assert not any(x.startswith("warning:") for x in lines)


def test_info_json_is_one_object_with_the_same_content(tmp_path, capsys):
    path = _small_log(tmp_path / "s.mcap")
    assert main(["info", str(path), "--json"]) == 0
    out, err = capsys.readouterr()
    assert err == "" and out.endswith("\n") and out.count("\n") == 1
    d = json.loads(out)
    for key in ("duration_s", "robots", "topics", "schemas", "ground_truth", "format_version",
                "warnings", "messages", "truncated", "invalid_messages"):
        assert key in d, key
    assert d == json.loads(json.dumps(log_info(str(path))))
    assert d["duration_s"] == pytest.approx(2.0) and d["format_version"] == r.FORMAT_VERSION


def _warned(path):
    d = log_info(str(path))
    return d, "\n".join(d["warnings"])


def test_warning_for_unknown_topics(tmp_path, capsys):
    def extra(w):
        w.write_raw("/camera/top/jpeg", "sensor.Image", b"{}", b"\xff\xd8", T0)
        w.write_raw("/camera/top/jpeg", "sensor.Image", b"{}", b"\xff\xd8", T0 + SEC)
    path = _small_log(tmp_path / "s.mcap", extra=extra)
    d, w = _warned(path)
    t = _topic(d, "/camera/top/jpeg")
    assert t["known"] is False and t["messages"] == 2 and t["rate_hz"] == pytest.approx(1.0)
    assert "1 unknown topics kept (/camera/top/jpeg)" in w
    assert d["messages"] == 291
    assert main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "(unknown, kept)" in out and "warning:" in out


def test_warning_for_non_monotonic_times(tmp_path):
    def extra(w):
        w.write("/robot/1/head", SAMPLES[r.HeadAngles][0], T0 + 3 * SEC)
        w.write("/robot/1/head", SAMPLES[r.HeadAngles][0], T0 + SEC)  # back in time
    d, w = _warned(_small_log(tmp_path / "s.mcap", extra=extra))
    assert "1 messages out of log-time order" in w
    assert d["end_ns"] == T0 + 3 * SEC
    assert _topic(d, "/robot/1/head")["rate_hz"] == pytest.approx(0.5)


def test_warning_for_invalid_and_nan_messages(tmp_path, capsys):
    def extra(w):
        nan = json.dumps({"forward_mm": float("nan"), "left_mm": 0.0, "turn_rad": 0.0}).encode()
        w.write_raw("/robot/1/odometry", "offnao.Odometry", b"{}", nan, T0 + 3 * SEC)
        w.write_raw("/robot/1/odometry", "offnao.Odometry", b"{}", b'{"left_mm": 1}', T0 + 3 * SEC)
    path = _small_log(tmp_path / "s.mcap", extra=extra)
    d, w = _warned(path)
    assert d["invalid_messages"] == 2
    assert "2 invalid messages skipped" in w
    assert "1 messages had NaN" in w
    # invalid messages still count on their topic
    assert _topic(d, "/robot/1/odometry")["messages"] == 63
    assert main(["info", str(path), "--json"]) == 0
    out, err = capsys.readouterr()
    assert json.loads(out)["invalid_messages"] == 2
    assert err.count("offnao: warning:") == 2 and "NaN" in err


def test_format_version_comes_from_the_metadata_record(tmp_path):
    def write(path, metadata):
        with open(path, "wb") as f:
            w = Writer(f)
            w.start()
            if metadata is not None:
                w.add_metadata("offnao", metadata)
            sid = w.register_schema("offnao.GameState", "jsonschema", b"{}")
            cid = w.register_channel("/game", "json", sid)
            w.add_message(cid, log_time=1, data=b'{"state": "ready"}', publish_time=1)
            w.finish()
    write(tmp_path / "v7.mcap", {"format_version": "7", "robot": "nao-13"})
    d = log_info(str(tmp_path / "v7.mcap"))
    assert d["format_version"] == "7" and d["metadata"]["offnao"]["robot"] == "nao-13"
    assert "format:      offnao log v7" in format_info(d)
    write(tmp_path / "none.mcap", None)
    d = log_info(str(tmp_path / "none.mcap"))
    assert d["format_version"] is None and d["offnao_log"] is True
    assert "offnao topics, no format metadata" in format_info(d)


def test_metadata_passed_to_the_writer_is_kept(tmp_path):
    path = tmp_path / "m.mcap"
    with LogWriter(path, metadata={"scenario": "penalty", "seed": "3"}) as w:
        w.write("/game", r.GameState(state="ready"), 0)
    d = log_info(str(path))
    assert d["metadata"]["offnao"] == {"format_version": r.FORMAT_VERSION, "scenario": "penalty", "seed": "3"}


def test_empty_offnao_log(tmp_path):
    path = tmp_path / "e.mcap"
    LogWriter(path).close()
    d = log_info(str(path))
    assert d["messages"] == 0 and d["duration_s"] == 0.0 and d["topics"] == []
    assert d["format_version"] == r.FORMAT_VERSION and d["start_ns"] is None


# ------------------------------------------------------------------ truncated logs


def test_truncated_log_recovers_with_one_warning_and_exit_0(tmp_path, capsys):
    full = _small_log(tmp_path / "full.mcap")
    data = full.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])
    assert main(["info", str(cut)]) == 0
    out, err = capsys.readouterr()
    (w,) = [x for x in out.splitlines() if x.startswith("warning:")]
    assert "truncated" in w and "recovered" in w
    assert main(["info", str(cut), "--json"]) == 0
    out, err = capsys.readouterr()
    d = json.loads(out)
    assert d["truncated"] is True and 0 < d["messages"] < 289
    assert err.count("\n") == 1 and f"recovered {d['messages']} messages before the cut" in err
    assert err.startswith("offnao: warning: ") and str(cut) in err


# ------------------------------------------------------------------ bad input


def _bad_files(tmp_path) -> dict[str, Path]:
    rng = random.Random(11)
    files = {
        "random": bytes(rng.randrange(256) for _ in range(5000)),
        "empty": b"",
        "text": b"frame,ball_x,ball_y\n1,2,3\n" * 50,
        "short": b"\x89MC",
        "json": b'{"records": []}',
    }
    out = {}
    for name, data in files.items():
        out[name] = tmp_path / f"{name}.mcap"
        out[name].write_bytes(data)
    # a complete file whose header record claims an impossible length: a corrupt record
    good = _small_log(tmp_path / "good.mcap").read_bytes()
    corrupt = bytearray(good)
    corrupt[9:17] = (2 ** 62).to_bytes(8, "little")
    out["corrupt"] = tmp_path / "corrupt.mcap"
    out["corrupt"].write_bytes(bytes(corrupt))
    out["missing"] = tmp_path / "does-not-exist.mcap"
    out["directory"] = tmp_path
    return out


@pytest.mark.parametrize("kind", ["random", "empty", "text", "short", "json", "corrupt",
                                  "missing", "directory"])
@pytest.mark.parametrize("as_json", [False, True])
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, kind, as_json):
    path = _bad_files(tmp_path)[kind]
    rc = main(["info", str(path)] + (["--json"] if as_json else []))
    out, err = capsys.readouterr()
    assert rc == 2
    assert out == ""
    assert err.count("\n") == 1 and err.startswith(f"offnao: error: {path}")
    assert "Traceback" not in err


def _cli(*args, timeout=60):
    exe = Path(sys.executable).with_name("offnao")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "offnao"]
    return subprocess.run(cmd + list(args), capture_output=True, text=True, timeout=timeout,
                          env={**os.environ, "PYTHONWARNINGS": "ignore"})


@pytest.mark.parametrize("kind", ["random", "empty", "text", "corrupt"])
def test_bad_input_subprocess(tmp_path, kind):
    path = _bad_files(tmp_path)[kind]
    res = _cli("info", str(path))
    assert res.returncode == 2
    assert res.stdout == ""
    assert res.stderr.count("\n") == 1 and res.stderr.startswith(f"offnao: error: {path}")
    assert "Traceback" not in res.stderr


def test_truncated_and_good_subprocess(tmp_path):
    full = _small_log(tmp_path / "full.mcap")
    res = _cli("info", str(full), "--json")
    assert res.returncode == 0 and res.stderr == ""
    assert json.loads(res.stdout)["messages"] == 289
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(full.read_bytes()[:3000])
    res = _cli("info", str(cut))
    assert res.returncode == 0, res.stderr
    assert "Traceback" not in res.stderr
    assert sum("recovered" in x for x in (res.stdout + res.stderr).splitlines()) == 1


@pytest.mark.parametrize("argv,says", [
    (["info"], "info: the following arguments are required: log"),
    (["bogus"], "invalid choice: 'bogus'"),
    (["replay", "x.mcap", "--port", "0"], "replay: argument --port: must be 1 to 65535"),
    (["eval", "match", "--matches", "0"], "eval: argument --matches: must be at least 1"),
])
def test_usage_error_is_one_line_and_exit_2(capsys, argv, says):
    assert main(argv) == 2
    cap = capsys.readouterr()
    assert cap.out == ""
    lines = cap.err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("offnao: error: ") and says in lines[0], cap.err
    assert "--help" in lines[0]
