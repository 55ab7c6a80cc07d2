"""Outputs appear whole or not at all: a failed export leaves no file and never replaces an
older one; options are checked before anything is read or written."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest

from replay.core import records as r
from replay.io.atomic import AtomicPath, stray_temporaries
from replay.io.reader import LogReader
from replay.io.writer import LogWriter

OFFNAO = str(Path(sys.executable).with_name("offnao"))


def run(*args, timeout=300) -> subprocess.CompletedProcess:
    return subprocess.run([OFFNAO, *map(str, args)], capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    out = tmp_path_factory.mktemp("outputs") / "pen.mcap"
    assert run("sim", "penalty", "--shots", 1, "--seed", 4, "--out", out).returncode == 0
    return out


def _one_line_exit_2(p: subprocess.CompletedProcess) -> str:
    assert p.returncode == 2, p.stdout + p.stderr
    assert "Traceback" not in p.stderr
    lines = [x for x in p.stderr.splitlines() if x.startswith("offnao")]
    assert len(lines) == 1, p.stderr
    return lines[0]


def test_a_replay_that_fails_leaves_no_export(log, tmp_path):
    """--robot 7 (not in the log): exit 2; OUT.mcap was left behind (317 KB), now nothing is."""
    out = tmp_path / "OUT.mcap"
    line = _one_line_exit_2(run("replay", log, "--robot", 7, "--mcap", out, "--rrd", tmp_path / "o.rrd"))
    assert "robot 7" in line
    assert not out.exists() and not (tmp_path / "o.rrd").exists()
    assert stray_temporaries(tmp_path) == []


def test_a_replay_that_fails_does_not_replace_an_older_export(log, tmp_path):
    out = tmp_path / "OUT.mcap"
    out.write_bytes(b"the previous export")
    _one_line_exit_2(run("replay", log, "--robot", 1, "--robot", 7, "--mcap", out))
    assert out.read_bytes() == b"the previous export"
    assert stray_temporaries(tmp_path) == []


def test_a_replay_that_works_writes_the_export(log, tmp_path):
    out = tmp_path / "OUT.mcap"
    out.write_bytes(b"old")
    p = run("replay", log, "--mcap", out)
    assert p.returncode == 0, p.stderr
    assert sum(1 for m in LogReader(out) if m.status == "ok") > 100 and stray_temporaries(tmp_path) == []


@pytest.mark.parametrize("args, says", [
    (["--port", "70000"], "--port"),          # was an OverflowError traceback after the whole replay
    (["--port", "0"], "--port"),
    (["--port", "x"], "--port"),
])
def test_bad_ports_are_refused_before_replaying(log, args, says):
    t0 = time.perf_counter()
    p = run("replay", log, "--serve", *args)
    assert p.returncode == 2 and "Traceback" not in p.stderr and says in p.stderr
    assert time.perf_counter() - t0 < 20


@pytest.mark.parametrize("make_args, says", [
    (lambda d: ["--mcap", d / "x.mcap", "--rrd", d / "x.mcap"], "same file"),
    (lambda d: ["--rrd", d / "nodir" / "x.rrd"], "no such directory"),
    (lambda d: ["--mcap", d / "nodir" / "x.mcap"], "no such directory"),
    (lambda d: ["--mcap", ""], "needs a file name"),
    (lambda d: ["--video", d], "directory"),
])
def test_bad_output_options_are_refused_before_anything_is_written(log, tmp_path, make_args, says):
    line = _one_line_exit_2(run("replay", log, *make_args(tmp_path)))
    assert says in line
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_the_log_being_replayed_is_never_an_output(log):
    assert "overwrite the log" in _one_line_exit_2(run("replay", log, "--mcap", log))


def test_log_writer_is_atomic(tmp_path):
    path = tmp_path / "a.mcap"
    path.write_bytes(b"older log")
    with pytest.raises(RuntimeError):
        with LogWriter(path) as w:
            w.write("/game", r.GameState(state="ready"), 0)
            assert path.read_bytes() == b"older log"        # nothing visible while writing
            raise RuntimeError("the run crashed")
    assert path.read_bytes() == b"older log" and stray_temporaries(tmp_path) == []
    with LogWriter(path) as w:
        w.write("/game", r.GameState(state="ready"), 0)
    assert [m.record.state for m in LogReader(path)] == ["ready"] and stray_temporaries(tmp_path) == []


def test_atomic_path_refuses_a_directory_name(tmp_path):
    with pytest.raises(IsADirectoryError):
        AtomicPath(Path("."))
