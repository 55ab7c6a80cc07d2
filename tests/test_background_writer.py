"""The simulator's log written by a second process (replay.io.background): the same bytes as
in-process, atomic as ever, and every failure of the writer process a plain OSError."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from offnao.pipeline.simulate import simulate
from replay.core import records as r
from replay.io import background
from replay.io.atomic import stray_temporaries
from replay.io.background import BackgroundLogWriter
from replay.io.reader import LogReader
from replay.io.writer import LogWriter
from sim2d.recorder import Recorder

pytestmark = pytest.mark.skipif(not background.can_fork(), reason="the background writer starts its process by fork")
OFFNAO = str(Path(sys.executable).with_name("offnao"))
GAME = r.GameState(state="ready")


def _game_bytes() -> bytes:
    import msgspec
    return msgspec.json.encode(GAME)


def test_a_simulation_writes_the_same_bytes_in_either_process(tmp_path):
    """Two penalty shots and a short match: the background log is byte for byte the in-process one."""
    for name, params in (("penalty", {"shots": 2}), ("match", {"minutes": 0.1, "players": 5})):
        inline, piped = tmp_path / f"{name}-in.mcap", tmp_path / f"{name}-bg.mcap"
        a = simulate(name, seed=4, out=inline, background_writer=False, **params)
        b = simulate(name, seed=4, out=piped, background_writer=True, **params)
        assert a.messages == b.messages > 500
        assert piped.read_bytes() == inline.read_bytes()
    assert stray_temporaries(tmp_path) == []


def test_batches_keep_the_order_of_messages_and_channels(tmp_path, monkeypatch):
    """Batches of 3, channels first used in the middle of a batch, several schemas on a topic."""
    monkeypatch.setattr(background, "BATCH_MESSAGES", 3)
    from replay.core.schemas import schema_bytes
    name, schema = r.schema_name(r.GameState), schema_bytes(r.GameState)
    calls = [(f"/t{k % 4}", name if k % 5 else "other", schema if k % 5 else b"", _game_bytes(), 1000 + k)
             for k in range(20)]
    paths = []
    for kind in (LogWriter, BackgroundLogWriter):
        path = tmp_path / f"{kind.__name__}.mcap"
        w = kind(path, metadata={"k": "v"})
        for c in calls:
            w.write_raw(*c)
        w.close()
        paths.append(path)
    assert paths[0].read_bytes() == paths[1].read_bytes()
    msgs = list(LogReader(paths[1]))
    assert [m.log_time_ns for m in msgs] == [c[4] for c in calls]
    assert [m.topic for m in msgs] == [c[0] for c in calls]


def test_a_file_that_cannot_be_opened_fails_at_once_as_in_process(tmp_path):
    missing = tmp_path / "no" / "such" / "dir" / "x.mcap"
    with pytest.raises(FileNotFoundError) as inline:
        LogWriter(missing)
    with pytest.raises(FileNotFoundError) as piped:
        BackgroundLogWriter(missing)
    assert piped.value.errno == inline.value.errno       # the file named is the temporary one beside the target
    assert Path(piped.value.filename).parent == Path(inline.value.filename).parent == missing.parent


def test_abort_keeps_the_older_file_and_leaves_no_temporary(tmp_path):
    path = tmp_path / "a.mcap"
    path.write_bytes(b"older log")
    rec = Recorder(path, background=True)
    for k in range(1200):                       # more than two batches sent before the abort
        rec.write("/game", GAME, k)
    rec.abort()
    assert path.read_bytes() == b"older log" and stray_temporaries(tmp_path) == []
    rec.abort()                                  # twice: nothing more happens
    rec.close()                                  # after abort: a no-op, as in-process


def test_a_writer_that_fails_midway_raises_its_error_and_leaves_nothing(tmp_path, monkeypatch):
    """The child is forked after the patch, so its LogWriter runs out of disk after 700 messages."""
    done = []

    def full(self, *a, **k):
        done.append(1)
        if len(done) > 700:
            raise OSError(28, "No space left on device", "disk")
        return real(self, *a, **k)

    real = LogWriter.write_raw
    monkeypatch.setattr(LogWriter, "write_raw", full)
    path = tmp_path / "full.mcap"
    w = BackgroundLogWriter(path)
    from replay.core.schemas import schema_bytes
    with pytest.raises(OSError) as e:
        for k in range(5000):
            w.write_raw("/game", r.schema_name(r.GameState), schema_bytes(r.GameState), _game_bytes(), k)
        w.close()
    assert e.value.errno == 28 and "No space left" in str(e.value)
    assert not path.exists() and stray_temporaries(tmp_path) == []
    w.close()                                    # the writer is finished: nothing more to do
    w.abort()


_ORPHAN = """
import os, sys
from replay.core import records as r
from sim2d.recorder import Recorder
rec = Recorder(sys.argv[1], background=True)
for k in range(3000):
    rec.write("/game", r.GameState(state="ready"), k)
print(rec.writer._proc.pid, flush=True)
if sys.argv[2] == "kill":
    os.kill(os.getpid(), 9)
"""


@pytest.mark.parametrize("how", ["exit", "kill"])
def test_a_producer_that_ends_without_closing_leaves_no_log_and_no_process(tmp_path, how):
    """A plain exit (the atexit hook closes the pipe) or SIGKILL (the kernel does): the writer
    process sees the end of its pipe, throws the partial log away and exits; nothing hangs."""
    path = tmp_path / "orphan.mcap"
    p = subprocess.run([sys.executable, "-c", _ORPHAN, str(path), how], capture_output=True, text=True,
                       timeout=60, cwd=Path(__file__).parent.parent)
    assert p.returncode == (0 if how == "exit" else -9), p.stderr
    child = int(p.stdout.split()[0])
    for _ in range(200):                         # the orphan may need a moment after a SIGKILL
        if not _alive(child):
            break
        time.sleep(0.05)
    assert not _alive(child)
    assert not path.exists() and stray_temporaries(tmp_path) == []


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:                                         # a zombie is not alive
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except OSError:
        return True


@pytest.mark.skipif(not background.background_possible(), reason="offnao sim writes in-process here")
def test_ctrl_c_to_the_whole_group_still_saves_the_simulation(tmp_path):
    """A terminal's Ctrl-C reaches the writer process too; the simulation stops at the next
    frame and closes the log, which the writer finishes. (The writer is forked inside the
    simulation's deferred signal handling, so it would survive the signal even without its
    own SIG_IGN: the ``_SIGNALLED`` tests below check that part, with Python's default
    handlers.) The command must have a writer process when it is signalled."""
    target = tmp_path / "sim.mcap"
    proc = subprocess.Popen([OFFNAO, "sim", "match", "--minutes", "20", "--seed", "1", "--out", str(target)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    t0 = time.monotonic()
    while time.monotonic() - t0 < 60 and not list(tmp_path.glob(".sim.mcap.offnao-*.tmp")):
        time.sleep(0.02)
    time.sleep(0.5)
    assert proc.poll() is None, "the simulation finished before it could be interrupted"
    children = Path(f"/proc/{proc.pid}/task/{proc.pid}/children").read_text().split()
    assert len(children) == 1, "no writer process"
    os.killpg(proc.pid, signal.SIGINT)
    _out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "holds everything simulated before it" in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sim.mcap"]
    assert sum(1 for m in LogReader(target) if m.status == "ok") > 1000


def test_the_cli_uses_a_second_process_only_where_it_can(monkeypatch):
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0}, raising=False)
    assert not background.background_possible()
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1}, raising=False)
    assert background.background_possible() == sys.platform.startswith("linux")
    monkeypatch.setattr(sys, "platform", "darwin")
    assert not background.background_possible()


_SIGNALLED = """
import sys
from replay.core import records as r
from sim2d.recorder import Recorder
rec = Recorder(sys.argv[1], background=True)
print(rec.writer._proc.pid, flush=True)
sys.stdin.readline()                             # the test signals the writer process meanwhile
for k in range(2000):
    rec.write("/game", r.GameState(state="ready"), k)
rec.close()
print("closed", flush=True)
"""


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP])
def test_the_writer_process_ignores_signals_meant_for_the_producer(tmp_path, sig):
    """Outside the simulator's own signal handling too (a plain producer, Python's default
    handlers): a signal that reaches the writer process does not cost the log."""
    path = tmp_path / "sig.mcap"
    proc = subprocess.Popen([sys.executable, "-c", _SIGNALLED, str(path)], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=Path(__file__).parent.parent,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    child = int(proc.stdout.readline())
    os.kill(child, sig)
    time.sleep(0.2)
    out, err = proc.communicate("go\n", timeout=60)
    assert proc.returncode == 0 and "closed" in out, err
    assert sum(1 for m in LogReader(path) if m.status == "ok") == 2000


def _schema():
    from replay.core.schemas import schema_bytes
    return r.schema_name(r.GameState), schema_bytes(r.GameState)


def test_a_full_disk_reports_its_first_error_without_a_traceback(tmp_path, monkeypatch, capfd):
    """The disk fills while writing, and again while the close of the abort flushes (as a real
    full disk does): the first error is the one raised, the child prints nothing, no file is left."""
    real_write, real_abort = LogWriter.write_raw, LogWriter.abort
    count = []

    def write(self, *a, **k):
        count.append(1)
        if len(count) > 600:
            raise OSError(28, "No space left on device")
        return real_write(self, *a, **k)

    def abort(self):
        real_abort(self)
        raise OSError(28, "No space left on device (again)")

    monkeypatch.setattr(LogWriter, "write_raw", write)
    monkeypatch.setattr(LogWriter, "abort", abort)
    path = tmp_path / "full.mcap"
    w = BackgroundLogWriter(path)
    name, schema = _schema()
    with pytest.raises(OSError) as e:
        for k in range(5000):
            w.write_raw("/game", name, schema, _game_bytes(), k)
        w.close()
    assert e.value.errno == 28 and str(e.value.strerror) == "No space left on device"
    assert "Traceback" not in capfd.readouterr().err
    assert not path.exists() and stray_temporaries(tmp_path) == []


def test_a_killed_writer_process_leaves_no_temporary_file(tmp_path):
    """The OOM killer or a kill -9 takes the child before it can clean up: the producer's close
    says so and removes the temporary file the child was writing."""
    path = tmp_path / "killed.mcap"
    w = BackgroundLogWriter(path)
    name, schema = _schema()
    for k in range(1500):
        w.write_raw("/game", name, schema, _game_bytes(), k)
    assert stray_temporaries(tmp_path)               # the child's file, being written
    os.kill(w._proc.pid, signal.SIGKILL)
    w._proc.join()
    with pytest.raises(OSError, match="log writer process stopped"):
        for k in range(5000):                         # a send finds the pipe broken, or the close the child gone
            w.write_raw("/game", name, schema, _game_bytes(), k)
        w.close()
    assert not path.exists() and stray_temporaries(tmp_path) == []


def test_a_programming_error_is_one_at_the_call_not_a_file_error_later(tmp_path):
    w = BackgroundLogWriter(tmp_path / "x.mcap")
    name, schema = _schema()
    with pytest.raises(TypeError):
        w.write_raw("/game", name, schema, "not bytes", 1)
    with pytest.raises(TypeError):
        w.write_raw("/game", name, schema, None, 1)
    with pytest.raises(TypeError):
        w.write_raw(7, name, schema, _game_bytes(), 1)
    with pytest.raises(ValueError):
        w.write_raw("/game", name, schema, _game_bytes(), -1)
    data = bytearray(_game_bytes())
    w.write_raw("/game", name, schema, data, 2)       # copied: changing it afterwards changes nothing
    data[:] = b"x" * len(data)
    w.close()
    msgs = list(LogReader(tmp_path / "x.mcap"))
    assert [(m.log_time_ns, m.status, m.record) for m in msgs] == [(2, "ok", GAME)]
    with pytest.raises(ValueError):                   # closed
        w.write_raw("/game", name, schema, _game_bytes(), 3)


def test_a_failure_that_is_not_the_file_s_is_not_reported_as_one(tmp_path, monkeypatch):
    """A bug in the child (not an OSError) comes back as a RuntimeError: an internal error,
    not a bad output file."""
    def broken(self, *a, **k):
        raise KeyError("a bug")

    monkeypatch.setattr(LogWriter, "write_raw", broken)
    w = BackgroundLogWriter(tmp_path / "bug.mcap")
    name, schema = _schema()
    w.write_raw("/game", name, schema, _game_bytes(), 1)
    with pytest.raises(RuntimeError, match="KeyError"):
        w.close()
    assert stray_temporaries(tmp_path) == []


def test_no_process_to_be_had_falls_back_to_writing_in_process(tmp_path, monkeypatch):
    import multiprocessing.context

    def no_fork(self):
        raise OSError(11, "Resource temporarily unavailable")

    monkeypatch.setattr(multiprocessing.context.ForkProcess, "start", no_fork)
    rec = Recorder(tmp_path / "f.mcap", background=True)
    assert isinstance(rec.writer, LogWriter)
    rec.write("/game", GAME, 5)
    rec.close()
    assert [m.record for m in LogReader(tmp_path / "f.mcap")] == [GAME]


def test_outputs_and_truth_are_still_checked_as_they_are_written(tmp_path):
    """What the simulator writes is decoded back, outputs and truth included: a value outside
    its type fails there, not later as an invalid message in the log."""
    import msgspec
    rec = Recorder(tmp_path / "t.mcap")
    with pytest.raises(msgspec.ValidationError):
        rec.truth(1, r.TruthBall(x_mm=0.0, y_mm=0.0, vx_mm_s=0.0, vy_mm_s=0.0),
                  {6: r.TruthRobot(x_mm=0.0, y_mm=0.0, theta_rad=0.0, stance="flying")})
    rec.abort()
