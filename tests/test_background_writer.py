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


def test_ctrl_c_to_the_whole_group_still_saves_the_simulation(tmp_path):
    """A terminal's Ctrl-C reaches the writer process too: it ignores it, the simulation stops
    at the next frame and closes the log, which the writer finishes."""
    target = tmp_path / "sim.mcap"
    proc = subprocess.Popen([OFFNAO, "sim", "match", "--minutes", "20", "--seed", "1", "--out", str(target)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    t0 = time.monotonic()
    while time.monotonic() - t0 < 60 and not list(tmp_path.glob(".sim.mcap.offnao-*.tmp")):
        time.sleep(0.02)
    time.sleep(0.5)
    assert proc.poll() is None, "the simulation finished before it could be interrupted"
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
    assert background.background_possible() == background.can_fork()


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
