"""Hostile options on the command line (issue 13, sections 1, 2 and "Also"): ports out of
range, ports the server itself takes, a viewer with no display, outputs in missing
directories, empty names, the same file twice or the log itself, robots the log does not
have, negative seeds over existing files, a video of nothing, eval's numbers, and the
stepper's prompt fed deep nesting, invalid UTF-8, a 1 MB line and code.

Every run is a subprocess of the installed ``offnao`` (this worktree's code on PYTHONPATH)
with a timeout, in its own session, killed with everything it started if it outlives it.
Each must end with exit 0 (anything it recovered from said in one warning line each) or exit
2 with one line on stderr naming the option or file and the problem: never a traceback, never
"internal error" (exit 3), never a hang.
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import pytest

from replay.core import records as r
from replay.io.reader import LogReader
from replay.io.writer import LogWriter

ROOT = Path(__file__).resolve().parents[1]
OFFNAO = str(Path(sys.executable).with_name("offnao"))
VENV_BIN = str(Path(sys.executable).parent)
TIMEOUT = 90


# ------------------------------------------------------------------ running offnao
@dataclass
class Run:
    rc: Optional[int]          # None: killed at the timeout
    out: str
    err: str

    @property
    def err_lines(self) -> list[str]:
        return [line for line in self.err.splitlines() if line.strip()]


def _env(**changes: Optional[str]) -> dict[str, str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "LC_ALL": "C.UTF-8"}
    env.pop("OFFNAO_DEBUG", None)
    for k, v in changes.items():
        if v is None:
            env.pop(k, None)
        else:
            env[k] = v
    return env


def _children() -> dict[int, list[int]]:
    kids: dict[int, list[int]] = {}
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            stat = Path(f"/proc/{d}/stat").read_text()
        except OSError:
            continue
        ppid = int(stat.rsplit(")", 1)[1].split()[1])
        kids.setdefault(ppid, []).append(int(d))
    return kids


def descendants(pid: int) -> set[int]:
    """Every process ``pid`` started (and they started), while they are still its descendants."""
    kids, out, todo = _children(), set(), [pid]
    while todo:
        for c in kids.get(todo.pop(), []):
            if c not in out:
                out.add(c)
                todo.append(c)
    return out


def _alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def kill_all(proc: subprocess.Popen, extra: set[int] = frozenset()) -> None:
    """SIGKILL the process, its session's group and every process it started (by pid)."""
    pids = {proc.pid} | descendants(proc.pid) | set(extra)
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass
    for p in pids:
        try:
            os.kill(p, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass


def offnao(*args: str, cwd: Path, stdin: bytes = b"", timeout: float = TIMEOUT, env: Optional[dict] = None) -> Run:
    proc = subprocess.Popen([OFFNAO, *args], cwd=cwd, env=env or _env(), stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    try:
        out, err = proc.communicate(stdin, timeout=timeout)
        rc: Optional[int] = proc.returncode
    except subprocess.TimeoutExpired:
        kill_all(proc)
        out, err = proc.communicate()
        rc = None
    finally:
        kill_all(proc)               # nothing it started outlives the test
    return Run(rc, out.decode("utf-8", "replace"), err.decode("utf-8", "replace"))


def clean(run: Run, codes=(0, 2)) -> Run:
    """The contract: it ended, with an allowed code, no traceback, no internal error, and for
    exit 2 one line on stderr; for exit 0 nothing on stderr but warning lines."""
    assert run.rc is not None, f"still running at the timeout; stderr so far: {run.err[-2000:]!r}"
    assert "Traceback" not in run.err, run.err[-3000:]
    assert "internal error" not in run.err, run.err
    assert run.rc in codes, f"exit {run.rc}, not one of {codes}: {run.err[-2000:]!r}"
    if run.rc == 2:
        assert len(run.err_lines) == 1, f"exit 2 with {len(run.err_lines)} lines on stderr: {run.err[-2000:]!r}"
        assert run.err_lines[0].startswith("offnao: error: "), run.err
    if run.rc == 0:
        stray = [line for line in run.err_lines if not line.startswith("offnao: warning: ")]
        assert not stray, f"exit 0 with non-warning lines on stderr: {stray[:5]}"
    return run


def error_line(run: Run) -> str:
    clean(run, codes=(2,))
    return run.err_lines[0]


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def listening(port: int) -> bool:
    with socket.socket() as s:
        s.settimeout(0.5)
        return s.connect_ex(("127.0.0.1", port)) == 0


def port_taken(port: int) -> bool:
    with socket.socket() as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return True
        return False


# ------------------------------------------------------------------ the logs
@pytest.fixture(scope="module")
def logs(tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("hostile")
    tiny = d / "tiny.mcap"
    run = offnao("sim", "penalty", "--shots", "1", "--seed", "3", "--out", str(tiny), cwd=d)
    assert run.rc == 0 and tiny.exists(), run.err
    # the same log with its robot numbered 0 (topics.py reads /robot/0/ as robot 0)
    r0 = d / "robot0.mcap"
    with LogWriter(r0) as w:
        for m in LogReader(tiny):
            if m.record is None:
                continue
            rec = m.record
            if isinstance(rec, r.RobotInfo):
                rec = r.RobotInfo(player=0, team=rec.team, role=rec.role)
            topic = m.topic.replace("/robot/1/", "/robot/0/").replace("/truth/robot/1", "/truth/robot/0")
            w.write(topic, rec, m.log_time_ns)
    # a valid log without a single robot tick
    empty = d / "noticks.mcap"
    with LogWriter(empty) as w:
        w.write("/game", r.GameState(state="playing"), 0)
    return {"dir": d, "tiny": tiny, "robot0": r0, "noticks": empty}


@pytest.fixture
def work(logs, tmp_path) -> Path:
    """A fresh directory with the tiny log in it (outputs land here)."""
    shutil.copy(logs["tiny"], tmp_path / "tiny.mcap")
    return tmp_path


# ------------------------------------------------------------------ --serve --port
@pytest.mark.parametrize("port", ["70000", "99999", "-1", "65536"])
def test_serve_port_out_of_range_exits_2_before_replaying(port, work):
    run = offnao("replay", "tiny.mcap", "--serve", "--port", port, cwd=work, timeout=60)
    line = error_line(run)
    assert "--port" in line and port in line, line
    assert "replayed" not in run.out, "the log was replayed before the option was refused"


@dataclass
class Served:
    rc: Optional[int]
    out: str
    err: str
    url: Optional[str]
    up: bool            # the port the URL names answered while serving
    leftovers: set      # processes it started still alive after it exited


class Serving:
    """``replay --serve --port PORT``, started now and judged later (``finish``): if it says it
    serves, the port it names must answer; then it is stopped with SIGTERM (as a service
    manager would) and it and its server must be gone."""

    def __init__(self, log: Path, port: str, cwd: Path) -> None:
        self.cwd, self.t0 = cwd, time.monotonic()
        self.out_f, self.err_f = open(cwd / "serve.out", "wb"), open(cwd / "serve.err", "wb")
        self.proc = subprocess.Popen([OFFNAO, "replay", str(log), "--serve", "--port", port], cwd=cwd, env=_env(),
                                     stdin=subprocess.DEVNULL, stdout=self.out_f, stderr=self.err_f,
                                     start_new_session=True)
        self.started: set[int] = set()

    def finish(self, timeout: float = 90) -> Served:
        proc, url, up, rc = self.proc, None, False, None
        try:
            while time.monotonic() < self.t0 + timeout and proc.poll() is None:
                self.started |= descendants(proc.pid)
                m = re.search(r"serving the Rerun web viewer at (http://\S+)", (self.cwd / "serve.out").read_text())
                if m:
                    url = m.group(1)
                    break
                time.sleep(0.2)
            if url is not None:
                self.started |= descendants(proc.pid)
                web = re.match(r"http://127\.0\.0\.1:(\d+)/", url)
                up = bool(web) and listening(int(web.group(1)))
                os.kill(proc.pid, signal.SIGTERM)
            try:
                rc = proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                rc = None
            for _ in range(50):
                if not any(_alive(p) for p in self.started):
                    break
                time.sleep(0.2)
            leftovers = {p for p in self.started if _alive(p)}
        finally:
            self.kill()
        return Served(rc, (self.cwd / "serve.out").read_text(), (self.cwd / "serve.err").read_text(), url, up,
                      leftovers)

    def kill(self) -> None:
        kill_all(self.proc, self.started)
        self.proc.wait(timeout=30)
        self.out_f.close()
        self.err_f.close()


def serve(log: Path, port: str, cwd: Path, timeout: float = 90) -> Served:
    return Serving(log, port, cwd).finish(timeout)


class Background:
    """A run started when the module starts and judged by its test: the two cases that can
    only fail by waiting out a timeout wait in parallel with the rest of the module."""

    def __init__(self, args: list[str], cwd: Path, env: dict) -> None:
        self.t0, self.cwd = time.monotonic(), cwd
        self.out_f, self.err_f = open(cwd / "bg.out", "wb"), open(cwd / "bg.err", "wb")
        self.proc = subprocess.Popen([OFFNAO, *args], cwd=cwd, env=env, stdin=subprocess.DEVNULL,
                                     stdout=self.out_f, stderr=self.err_f, start_new_session=True)

    def result(self, timeout: float) -> Run:
        try:
            rc: Optional[int] = self.proc.wait(timeout=max(0.0, self.t0 + timeout - time.monotonic()))
        except subprocess.TimeoutExpired:
            rc = None
        self.kill()
        return Run(rc, (self.cwd / "bg.out").read_text("utf-8", "replace"),
                   (self.cwd / "bg.err").read_text("utf-8", "replace"))

    def kill(self) -> None:
        kill_all(self.proc)
        self.proc.wait(timeout=30)
        self.out_f.close()
        self.err_f.close()


NO_DISPLAY = {"DISPLAY": None, "WAYLAND_DISPLAY": None, "WAYLAND_SOCKET": None}


@pytest.fixture(scope="module", autouse=True)
def early(logs, tmp_path_factory):
    """Starts the slow cases first: --serve --port 9876 (if 9876 is free) and --spawn with the
    viewer on PATH but no display."""
    runs: dict = {}
    d = tmp_path_factory.mktemp("serve9876")
    runs["9876"] = None if port_taken(9876) else Serving(logs["tiny"], "9876", d)
    d = tmp_path_factory.mktemp("spawn")
    env = _env(**NO_DISPLAY, PATH=f"{VENV_BIN}:/usr/bin:/bin")
    runs["spawn"] = Background(["replay", str(logs["tiny"]), "--spawn", "--port", str(free_port())], d, env)
    yield runs
    for r_ in runs.values():
        if r_ is not None:
            r_.kill()


def _served_correctly_or_refused(s: Served, port: str) -> None:
    """Either it serves, on the port it names, and stops cleanly; or exit 2 saying why."""
    assert "Traceback" not in s.err and "internal error" not in s.err, s.err
    assert "did not start" not in s.err, f"a false 'did not start': {s.err!r}"
    if s.url is None:
        assert s.rc == 2, (s.rc, s.err)
        lines = [x for x in s.err.splitlines() if x.strip()]
        assert len(lines) == 1 and "port" in lines[0], s.err
        return
    assert s.up, f"says it serves at {s.url} but nothing answers there"
    assert f":{port}/" in s.url, f"--port {port} but serving at {s.url}"
    assert s.rc == 0 and "stopped serving" in s.err, (s.rc, s.err)
    assert not s.leftovers, f"processes it started still run after it stopped: {s.leftovers}"


def test_serve_port_0_either_serves_and_says_where_or_exits_2_saying_why(work):
    _served_correctly_or_refused(serve(work / "tiny.mcap", "0", work), "0")


def test_serve_a_free_port_serves_there_and_stops_cleanly(work):
    port = str(free_port())
    s = serve(work / "tiny.mcap", port, work)
    assert s.url is not None, (s.rc, s.err)
    _served_correctly_or_refused(s, port)


def test_serve_a_port_in_use_exits_2_saying_so(work):
    with socket.socket() as held:
        held.bind(("127.0.0.1", 0))
        held.listen()
        port = str(held.getsockname()[1])
        s = serve(work / "tiny.mcap", port, work)
    assert s.url is None and s.rc == 2, (s.rc, s.out, s.err)
    assert "in use" in s.err and port in s.err and "did not start" not in s.err, s.err


# ------------------------------------------------------------------ --spawn without a display
def test_spawn_without_display_or_viewer_ends_quickly(work):
    env = _env(**NO_DISPLAY, PATH="/usr/bin:/bin")        # no rerun viewer on PATH
    run = offnao("replay", "tiny.mcap", "--spawn", "--port", str(free_port()), cwd=work, timeout=60, env=env)
    clean(run)
    if run.rc == 0:
        assert run.err_lines, "exit 0 without a word about the viewer that could not start"


# ------------------------------------------------------------------ output names
def test_outputs_in_a_missing_directory_are_treated_alike(work):
    """--rrd, --mcap and --video into nodir/: all create it, or all exit 2 naming it."""
    outcomes = {}
    for opt, name in (("--rrd", "x.rrd"), ("--mcap", "x.mcap"), ("--video", "x.mp4")):
        d = work / f"nodir{opt.strip('-')}"
        run = clean(offnao("replay", "tiny.mcap", opt, f"{d.name}/{name}", cwd=work))
        if run.rc == 2:
            assert d.name in run.err_lines[0] and not d.exists(), run.err
            outcomes[opt] = "refused"
        else:
            assert (d / name).is_file(), f"{opt}: exit 0 but {d / name} is missing"
            outcomes[opt] = "created"
    assert len(set(outcomes.values())) == 1, outcomes


@pytest.mark.defect(reason="defect: sim validates --out only when renaming its finished temporary file: "
                   "the whole simulation runs, then the message names '.x.mcap.offnao-PID-RAND.tmp', not nodir/")
def test_sim_out_in_a_missing_directory_names_the_directory(work):
    run = offnao("sim", "penalty", "--shots", "1", "--out", "nodir/x.mcap", cwd=work)
    line = error_line(run)
    assert "nodir" in line and ".tmp" not in line and "saved" not in run.out, line


@pytest.mark.parametrize("opt", ["--mcap", "--rrd", "--video"])
def test_an_empty_output_name_exits_2(opt, work):
    run = offnao("replay", "tiny.mcap", opt, "", cwd=work)
    assert opt in error_line(run)
    assert "replayed" not in run.out


def test_two_outputs_on_one_path_exit_2_and_write_nothing(work):
    run = offnao("replay", "tiny.mcap", "--mcap", "X", "--rrd", "X", cwd=work)
    line = error_line(run)
    assert "X" in line and "--mcap" in line and "--rrd" in line, line
    assert not (work / "X").exists()


@pytest.mark.parametrize("opt, spelling", [("--mcap", "tiny.mcap"), ("--rrd", "./tiny.mcap"), ("--video", "link.mcap")])
def test_an_output_equal_to_the_log_exits_2_and_keeps_the_log(opt, spelling, work):
    (work / "link.mcap").symlink_to(work / "tiny.mcap")
    before = digest(work / "tiny.mcap")
    run = offnao("replay", "tiny.mcap", opt, spelling, cwd=work)
    assert spelling in error_line(run)
    assert digest(work / "tiny.mcap") == before


# ------------------------------------------------------------------ robots
@pytest.mark.parametrize("robots", [["7"], ["1", "2"]], ids=["7", "1+2"])
@pytest.mark.parametrize("existing", [False, True], ids=["new", "existing"])
def test_a_robot_the_log_lacks_exits_2_and_leaves_the_output_alone(robots, existing, work):
    out = work / "OUT.mcap"
    if existing:
        out.write_bytes(b"the previous export")
    args = [a for n in robots for a in ("--robot", n)]
    run = offnao("replay", "tiny.mcap", *args, "--mcap", "OUT.mcap", cwd=work)
    line = error_line(run)
    assert robots[-1] in line, line
    if existing:
        assert out.read_bytes() == b"the previous export"
    else:
        assert not out.exists()
    assert not [p for p in work.iterdir() if p.name.endswith(".tmp")], "a temporary file was left"


def test_robot_0_on_a_log_without_it_exits_2_naming_it(work):
    run = offnao("replay", "tiny.mcap", "--robot", "0", cwd=work)
    assert "0" in error_line(run)


@pytest.mark.defect(reason="defect: offnao/cli/replay.py --robot type=positive_int refuses 0 "
                   "('must be at least 1') although replay/core/topics.py reads /robot/0/ as robot 0 and replays it")
def test_robot_0_is_selectable_where_the_log_has_it(logs):
    run = clean(offnao("replay", str(logs["robot0"]), "--robot", "0", cwd=logs["dir"]), codes=(0,))
    assert "robots [0]" in run.out, run.out


@pytest.mark.defect(reason="defect: offnao/cli/step.py --robot type=positive_int refuses robot 0")
def test_step_robot_0_where_the_log_has_it(logs):
    run = clean(offnao("step", str(logs["robot0"]), "--robot", "0", cwd=logs["dir"], stdin=b"q\n"), codes=(0,))
    assert "robot 0 frame 0" in run.out, run.out


# ------------------------------------------------------------------ negative seeds over existing files
@pytest.fixture(scope="module")
def sim_negative_seed(logs, tmp_path_factory):
    d = tmp_path_factory.mktemp("seed")
    existing = d / "EXISTING.mcap"
    shutil.copy(logs["tiny"], existing)
    before = digest(existing)
    return offnao("sim", "penalty", "--shots", "1", "--seed", "-1", "--out", str(existing), cwd=d), existing, before


def test_sim_negative_seed_exits_2_with_one_line(sim_negative_seed):
    run, _, _ = sim_negative_seed
    error_line(run)


@pytest.mark.defect(reason="defect: sim2d/run.py run_scenario's finally: rec.close() commits the log "
                   "when the scenario raises (numpy: 'expected non-negative integer'): EXISTING becomes an empty log")
def test_sim_negative_seed_leaves_the_existing_log_unchanged(sim_negative_seed):
    _, existing, before = sim_negative_seed
    assert digest(existing) == before


@pytest.mark.defect(reason="defect: offnao/cli/sim.py --seed is type=int: the message is numpy's "
                   "'expected non-negative integer', naming neither --seed nor the value")
def test_sim_negative_seed_message_names_the_seed(sim_negative_seed):
    run, _, _ = sim_negative_seed
    assert "--seed" in run.err and "-1" in run.err, run.err


@pytest.mark.defect(reason="defect: offnao/cli/demo.py --seed is type=int: 'internal error: ValueError: "
                   "expected non-negative integer' (exit 3), and out/penalty.mcap is already replaced by an empty log")
def test_demo_negative_seed_exits_2_and_keeps_the_previous_output(work):
    out = work / "out"
    out.mkdir()
    shutil.copy(work / "tiny.mcap", out / "penalty.mcap")
    before = digest(out / "penalty.mcap")
    run = offnao("demo", "--seed", "-1", "--out", "out", cwd=work, timeout=180)
    error_line(run)
    assert digest(out / "penalty.mcap") == before


# ------------------------------------------------------------------ --video of nothing
def test_video_of_a_log_without_ticks_does_not_claim_it_wrote(logs, tmp_path):
    run = clean(offnao("replay", str(logs["noticks"]), "--video", "v.mp4", cwd=tmp_path))
    assert not (tmp_path / "v.mp4").exists()
    assert "wrote v.mp4" not in run.out and "wrote" not in run.out, run.out
    if run.rc == 0:
        assert any("v.mp4" in line for line in run.err_lines), run.err


# ------------------------------------------------------------------ eval's numbers
EVAL = ("eval", "teamball", "--runs", "1")


@pytest.mark.parametrize("args, names", [
    (("--seconds", "nan"), "--seconds"),
    (("--seconds", "inf"), "--seconds"),
    pytest.param(("--seconds", "1e308"), "--seconds", marks=pytest.mark.defect(reason=(
        "defect: offnao/cli/eval.py --seconds is type=finite: sim2d/scenarios/teamball.py round(seconds * 30) "
        "raises OverflowError (internal error, exit 3)"))),
    pytest.param(("--seconds", "-1"), "--seconds", marks=pytest.mark.defect(reason=(
        "defect: offnao/cli/eval.py --seconds is type=finite: a negative duration runs and reports "
        "'1 runs x -1 s, 0 frames' with exit 0"))),
    (("--seconds", "1", "--set", "filters.x=nan"), "'x'"),
    (("--seconds", "1", "--set", "filters.mode_threshold=nan"), "filters.mode_threshold"),
    (("--seconds", "1", "--workers", "0"), "--workers"),
    (("--seconds", "1", "--workers", "-1"), "--workers"),
], ids=["seconds-nan", "seconds-inf", "seconds-1e308", "seconds-negative", "set-unknown-nan", "set-nan",
        "workers-0", "workers-negative"])
def test_eval_bad_numbers_exit_2_naming_them(args, names, tmp_path):
    run = offnao(*EVAL, *args, cwd=tmp_path, timeout=120)
    assert names in error_line(run)


# ------------------------------------------------------------------ the stepper
def step(work: Path, *args: str, stdin: bytes = b"q\n", timeout: float = 60) -> Run:
    return offnao("step", "tiny.mcap", "--robot", "1", *args, cwd=work, stdin=stdin, timeout=timeout)


@pytest.mark.parametrize("args", [
    pytest.param(("--time", "1e300"), marks=pytest.mark.defect(reason=(
        "defect: offnao/inspect/stepper.py find_time: int(seconds * 1e9) of inf raises OverflowError (exit 3)"))),
    pytest.param(("--time=-1e300",), marks=pytest.mark.defect(reason=(
        "defect: offnao/inspect/stepper.py find_time: int(-inf) raises OverflowError (exit 3)"))),
    ("--time", "nan"),
    ("--time", "inf"),
    ("--frame", "-5"),
    ("--frame", "99999999999999999999999999"),
], ids=["time-1e300", "time-minus-1e300", "time-nan", "time-inf", "frame-minus-5", "frame-huge"])
def test_step_start_options(args, work):
    run = clean(step(work, *args))
    if run.rc == 0:
        assert re.match(r"\[\d+/\d+\] robot 1 frame \d+", run.out), run.out[:300]
    else:
        assert args[0].split("=")[0] in run.err_lines[0], run.err


def test_step_frame_before_the_first_starts_at_the_first(work):
    run = clean(step(work, "--frame", "-5"), codes=(0,))
    assert run.out.startswith("[1/235] robot 1 frame 0 "), run.out[:200]


def _session(work: Path, line: bytes) -> Run:
    """One hostile line, then `n` and EOF without `q`: the stepper answers the line, moves on
    to the second tick and ends with exit 0."""
    return step(work, stdin=line + b"\nn\n", timeout=90)


NESTED_PARENS = b"b " + b"(" * 1000 + b"1" + b")" * 1000


@pytest.mark.parametrize("line, answer", [
    (NESTED_PARENS, "bad break expression"),
    (b'b __import__("os")', "bad break expression"),
    (b'b __import__("os").system("touch PWNED")', "bad break expression"),
    (b"b ().__class__.__bases__", "bad break expression"),
    (b"\xff\xfe\x80", "unknown command"),
    (b"x" * 1_000_000, "unknown command"),
    (b"b " + b"a" * 1_000_000, "bad break expression"),
    pytest.param(b"b " + b"-" * 1000 + b"1", "bad break expression", marks=pytest.mark.defect(reason=(
        "defect: offnao/inspect/expr.py Expr: the RecursionError of a 1000-deep unary chain reaches "
        "cli/main.py, which ends the session with exit 2 'input nested too deeply to process'"))),
    pytest.param(b"b " + b"-" * 100_000 + b"1", "bad break expression", marks=pytest.mark.defect(reason=(
        "defect: offnao/inspect/expr.py Expr.__init__ catches only SyntaxError: ast.parse's MemoryError "
        "('too complex') ends the session as an internal error, exit 3"))),
    pytest.param(b'b state == "\xff\xfe"', "bad break expression", marks=pytest.mark.defect(reason=(
        "defect: offnao/inspect/expr.py Expr.__init__ catches only SyntaxError: ast.parse of the "
        "surrogate-escaped bytes raises UnicodeEncodeError, an internal error, exit 3"))),
], ids=["parens-1000", "import", "import-system", "dunder", "invalid-utf8-command", "1MB-command", "1MB-break",
        "unary-1000", "unary-100000", "invalid-utf8-break"])
def test_step_a_hostile_line_is_answered_and_the_session_goes_on(line, answer, work):
    run = clean(_session(work, line), codes=(0,))
    lines = run.out.splitlines()
    assert len(lines) == 3, [x[:120] for x in lines]
    assert lines[0].startswith("[1/235] robot 1 frame 0 "), lines[0][:200]
    assert lines[1].startswith(answer), lines[1][:200]
    assert lines[2].startswith("[2/235] robot 1 frame 1 "), lines[2][:200]
    assert max(len(x) for x in lines) <= 10_000, "a line of the answer is not shortened"
    assert not (work / "PWNED").exists()


def test_step_eof_without_q_exits_0(work):
    run = clean(step(work, stdin=b"n\nn\n"), codes=(0,))
    assert run.out.splitlines()[-1].startswith("[3/235] robot 1 frame 2 "), run.out[-300:]


def test_step_empty_stdin_exits_0(work):
    run = clean(step(work, stdin=b""), codes=(0,))
    assert run.out.startswith("[1/235] robot 1 frame 0 ")


# ------------------------------------------------------------------ the slow cases, started by `early`
@pytest.mark.defect(reason="defect: offnao/sinks/rerun/live.py serve_process picks gRPC port 9876 "
                   "(free) for the proxy and the same 9876 for the web viewer; rerun fails and offnao says "
                   "'rerun --serve-web did not start on 127.0.0.1:9876/9876'")
def test_serve_port_9876_either_serves_or_exits_2_saying_why(early):
    if early["9876"] is None:
        pytest.skip("port 9876 is in use by another process on this machine (the case needs it free)")
    _served_correctly_or_refused(early["9876"].finish(), "9876")


@pytest.mark.defect(reason="defect: offnao/sinks/rerun/live.py stream: rec.spawn() starts a viewer "
                   "that dies without a display, then rec.flush() (no timeout) waits forever; SIGTERM does not "
                   "end it either")
def test_spawn_without_display_with_the_viewer_on_path_does_not_hang(early):
    clean(early["spawn"].result(timeout=30))
