"""Exit codes and signals: 0 done, 1 only a --check mismatch, 2 the user's input or output,
3 a bug in offnao (one line, never a traceback), 130/143 interrupted, and an interrupted export
leaves the previous file as it was with no temporary file beside it."""

from __future__ import annotations

import errno
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from offnao.cli import info as info_cmd
from offnao.cli import main as cli_main

OFFNAO = str(Path(sys.executable).with_name("offnao"))


def _raising(exc):
    def run(_args):
        raise exc
    return run


def _from(cause):
    """What C code that ran a signal handler and then returned a result raises."""
    e = SystemError("CPUDispatcher(<function imm_predict>) returned a result with an exception set")
    e.__cause__ = cause
    return e


@pytest.mark.parametrize("exc, code, words", [
    (ValueError("boom"), 3, "internal error: ValueError: boom"),
    (AssertionError("n"), 3, "please report"),
    (OSError(errno.ENOSPC, "No space left on device", "/x/out.rrd"), 2, "/x/out.rrd: no space left"),
    (OSError(errno.EFBIG, "File too large", "/x/big.mcap"), 2, "file too large"),
    (PermissionError(errno.EACCES, "Permission denied", "/ro/out"), 2, "/ro/out: Permission denied"),
    (RecursionError("deep"), 2, "nested too deeply"),
    (KeyboardInterrupt(), 130, "interrupted"),
    (cli_main.Terminated(signal.SIGTERM), 143, "terminated"),
    (_from(KeyboardInterrupt()), 130, "interrupted"),
    (_from(cli_main.Terminated(signal.SIGTERM)), 143, "terminated"),
    (_from(ValueError("x")), 3, "internal error: SystemError"),
    (BrokenPipeError(), 0, ""),
])
def test_every_failure_has_its_exit_code_and_one_line(monkeypatch, capsys, tmp_path, exc, code, words):
    monkeypatch.setattr(info_cmd, "run", _raising(exc))
    monkeypatch.delenv("OFFNAO_DEBUG", raising=False)
    assert cli_main.main(["info", str(tmp_path / "whatever.mcap")]) == code
    err = capsys.readouterr().err
    assert words in err
    assert "Traceback" not in err
    assert len(err.strip().splitlines()) == (1 if words else 0)


def test_offnao_debug_shows_the_traceback_of_a_bug(monkeypatch, tmp_path):
    monkeypatch.setattr(info_cmd, "run", _raising(ValueError("boom")))
    monkeypatch.setenv("OFFNAO_DEBUG", "1")
    with pytest.raises(ValueError):
        cli_main.main(["info", str(tmp_path / "x.mcap")])


def test_version_and_python_dash_m():
    for cmd in ([OFFNAO, "--version"], [sys.executable, "-m", "offnao", "--version"]):
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
        assert p.returncode == 0 and p.stdout.startswith("offnao "), p.stderr


@pytest.fixture(scope="module")
def long_log(tmp_path_factory):
    """A log whose replay lasts well past the 1.5 s the interrupting tests wait: 8 minutes of
    3 robots (~44,000 ticks, ~7 s at the replay speed of 2026-12-24; the 2 minutes it was
    once replayed in under 1.5 s on a quiet machine)."""
    out = tmp_path_factory.mktemp("sig") / "long.mcap"
    p = subprocess.run([OFFNAO, "sim", "match", "--minutes", "8", "--seed", "4", "--out", str(out)],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    return out


def _interrupt(cmd, sig, target: Path, wait_for_tmp: bool, timeout_s=60.0):
    """Start ``cmd``, send ``sig`` once its temporary output exists (or after a moment) and return
    (exit code, stderr)."""
    # a test run started in the background by a script inherits SIGINT ignored, and Python
    # keeps an ignored SIGINT ignored: give the command the default, as a terminal would
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    t0 = time.monotonic()
    pattern = f".{target.name}.offnao-*.tmp"
    while time.monotonic() - t0 < timeout_s and proc.poll() is None:
        if not wait_for_tmp or list(target.parent.glob(pattern)):
            break
        time.sleep(0.02)
    if not wait_for_tmp:
        time.sleep(1.5)
    assert proc.poll() is None, "the command finished before it could be interrupted"
    proc.send_signal(sig)
    _out, err = proc.communicate(timeout=60)
    return proc.returncode, err


@pytest.mark.parametrize("point", ["replaying", "writing"])
@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
@pytest.mark.parametrize("flag, name", [("--rrd", "out.rrd"), ("--mcap", "out.mcap"), ("--video", "out.mp4")])
def test_an_interrupted_export_keeps_the_previous_file(long_log, tmp_path, sig, code, flag, name, point):
    """At two points: early in the replay (before an .rrd or .mp4 is opened) and once the
    temporary output exists (the annotated .mcap is written while replaying)."""
    target = tmp_path / name
    target.write_bytes(b"the previous export")
    rc, err = _interrupt([OFFNAO, "replay", str(long_log), flag, str(target)], sig, target,
                         wait_for_tmp=point == "writing")
    assert rc == code, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert target.read_bytes() == b"the previous export"
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_an_interrupted_simulation_saves_what_it_simulated(tmp_path, sig, code):
    """A simulation is a recording: stopping it keeps the frames simulated so far, as a
    readable log (docs/sim2d.md), and says so in one line."""
    target = tmp_path / "sim.mcap"
    target.write_bytes(b"the previous log")
    rc, err = _interrupt([OFFNAO, "sim", "match", "--minutes", "20", "--seed", "1", "--out", str(target)],
                         sig, target, wait_for_tmp=True)
    assert rc == code, err
    assert "Traceback" not in err and "holds everything simulated before it" in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sim.mcap"]
    p = subprocess.run([OFFNAO, "info", str(target), "--json"], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr


@pytest.mark.skipif(not hasattr(signal, "SIGHUP"), reason="no SIGHUP on this platform")
def test_a_hangup_unwinds_like_a_terminate(long_log, tmp_path):
    target = tmp_path / "h.rrd"
    rc, err = _interrupt([OFFNAO, "replay", str(long_log), "--rrd", str(target)], signal.SIGHUP, target,
                         wait_for_tmp=True)
    assert rc == 143, err
    assert list(tmp_path.iterdir()) == []
