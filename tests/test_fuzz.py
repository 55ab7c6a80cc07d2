"""A seeded fuzz corpus of hostile but plausible logs, driven through the command line.

Every variant is built here from one small simulated log (``offnao sim penalty --shots 1
--seed 3``, its first seconds), read and rewritten with the ``mcap`` library's own reader and
writer (schemas and channels kept, message bodies edited as JSON text), so nothing offnao
reads was made by offnao's writer. Each variant goes through ``info``, ``info --json``,
``replay``, ``replay --check --diff`` and ``step`` (and the exports, every truncation point of
the log, and ``import`` of a broken ROS 2 bag) and must end as the README promises: exit 0
with each recovered problem said in one warning line, or exit 2 with one line naming the file
(1 only for ``--check``); never a traceback, an internal error (3), a hang, a raw control
character, a line broken by text from the log or an endless line on the terminal, a
half-written output or a stray temporary file.

Running ~600 commands through the console script would spend most of its time importing
numpy and the pipeline, so a small driver process imports offnao once and forks one child per
command: its own process, file descriptors, exit status and timeout, running
``offnao.entry.run`` as the console script does. Two drivers run the commands of the selected
tests up front; each test then judges its own runs.
``test_the_console_script_agrees_with_the_driver`` runs a sample through the real ``offnao``
script and asserts the same exit status, stdout and stderr.

The corpus found nine defects (deep nesting, wrong-shape pose covariances, 64-bit overflows
in the sinks, text breaking lines in info and step, a null body called NaN, a bag with one
far-off stamp synthesising ticks without end); each is fixed and these tests keep them fixed.
"""

from __future__ import annotations

import json
import os
import queue
import random
import re
import shutil
import sqlite3
import struct
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional

import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from conftest import ROOT

OFFNAO = Path(sys.executable).with_name("offnao")
SEED = 1234
KEEP_S = 2.1          # seconds of the simulated log kept (64 ticks; the goalie dives at 1.97 s)
TIMEOUT = 60          # seconds for one command: longer is a hang
BAG_TIMEOUT = 10      # an import of this small bag takes a second
MEMORY = 3 * 2**30    # bytes of heap for one command (RLIMIT_DATA)
WORKERS = 2
MAX_LINE = 2100       # offnao.errors.printable cuts a line at 2000 characters and notes the cut
MAX_JSON = 2**20      # --json prints one line of JSON: bounded, not a 50 MB one
MAX_WARNINGS = 6      # "a handful": more is a flood

# --------------------------------------------------------------------------- the driver

DRIVER = r'''
import atexit, io, json, os, resource, signal, sys, tempfile, time, traceback
import offnao.cli.main, offnao.entry                 # the imports every command pays for, once
import offnao.inspect.info, offnao.inspect.stepper, offnao.inspect.replay_pass, offnao.pipeline
import numpy, filters.kernels                         # (numba too, where they are not built ahead of time)
ENC, ERRS = sys.stdout.encoding, sys.stdout.errors


def child(req):
    os.setpgid(0, 0)
    os.chdir(req["cwd"])
    os.environ.update(req["env"])
    tempfile.tempdir = None
    resource.setrlimit(resource.RLIMIT_DATA, (req["memory"], req["memory"]))   # a runaway fails, not the machine
    for fd, path, flags in ((0, req["stdin"], os.O_RDONLY),
                            (1, req["out"], os.O_WRONLY | os.O_CREAT | os.O_TRUNC),
                            (2, req["err"], os.O_WRONLY | os.O_CREAT | os.O_TRUNC)):
        f = os.open(path, flags, 0o644)
        os.dup2(f, fd)
        os.close(f)
    sys.stdin = io.TextIOWrapper(io.BufferedReader(io.FileIO(0, "r", closefd=False)), encoding=ENC, errors=ERRS)
    sys.stdout = io.TextIOWrapper(io.BufferedWriter(io.FileIO(1, "w", closefd=False)), encoding=ENC, errors=ERRS)
    sys.stderr = io.TextIOWrapper(io.BufferedWriter(io.FileIO(2, "w", closefd=False)), encoding=ENC,
                                  errors="backslashreplace", line_buffering=True)
    sys.argv = ["offnao"] + req["argv"]
    code = 1
    try:
        offnao.entry.run()
    except SystemExit as e:
        code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
        if not isinstance(e.code, (int, type(None))):
            print(e.code, file=sys.stderr)
    except BaseException:                      # what Python itself would print
        traceback.print_exc()
    try:
        atexit._run_exitfuncs()
        sys.stdout.flush()
        sys.stderr.flush()
    except BaseException:
        traceback.print_exc(file=sys.__stderr__)
    os._exit(code & 0xFF)


for line in sys.stdin:
    req = json.loads(line)
    pid = os.fork()
    if pid == 0:
        try:
            child(req)
        finally:
            os._exit(99)
    deadline = time.monotonic() + req["timeout"]
    timed_out = False
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            break
        if time.monotonic() > deadline:
            timed_out = True
            try:
                os.killpg(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            _, status = os.waitpid(pid, 0)
            break
        time.sleep(0.002)
    try:
        os.killpg(pid, signal.SIGKILL)          # anything the command left running in its group
    except (ProcessLookupError, PermissionError):
        pass
    print(json.dumps({"rc": os.waitstatus_to_exitcode(status), "timed_out": timed_out}), flush=True)
'''


def child_env(tmpdir: Path) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    env["TMPDIR"] = str(tmpdir)                  # a bag replayed on the fly is imported into it
    env.pop("OFFNAO_DEBUG", None)                # a bug must show as exit 3, not as a traceback
    return env


@dataclass
class Run:
    argv: list[str]
    rc: int
    out: str
    err: str
    timed_out: bool = False
    tmp_left: list[str] = field(default_factory=list)   # what the command left in its $TMPDIR

    def __str__(self) -> str:
        return (f"offnao {' '.join(map(repr, self.argv))}\n  exit {self.rc}{' (timed out)' if self.timed_out else ''}"
                f"\n  stderr: {self.err[-3000:]!r}\n  stdout: {self.out[-1500:]!r}")


@dataclass(frozen=True)
class Job:
    argv: tuple[str, ...]
    stdin: str = ""
    cwd: Optional[str] = None
    timeout: float = TIMEOUT


class Driver:
    """Runs ``offnao ARGV`` in a forked child of a process that has imported offnao once."""

    def __init__(self, work: Path, name: str, tmpdir: Path) -> None:
        self.work = work / name
        self.work.mkdir()
        (self.work / "driver.py").write_text(DRIVER)
        self.proc = subprocess.Popen([sys.executable, str(self.work / "driver.py")], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, text=True, env=child_env(tmpdir), cwd=str(self.work))
        self.n = 0

    def run(self, job: Job) -> Run:
        self.n += 1
        base = self.work / f"run{self.n}"
        Path(f"{base}.in").write_text(job.stdin)
        tmp = self.work / f"tmp{self.n}"       # the command's own $TMPDIR: empty again when it ends
        tmp.mkdir()
        req = {"argv": list(job.argv), "stdin": f"{base}.in", "out": f"{base}.out", "err": f"{base}.err",
               "timeout": job.timeout, "cwd": job.cwd or str(self.work), "env": {"TMPDIR": str(tmp)},
               "memory": MEMORY}
        self.proc.stdin.write(json.dumps(req) + "\n")
        self.proc.stdin.flush()
        reply = self.proc.stdout.readline()
        assert reply, "the fuzz driver died"
        rep = json.loads(reply)
        out, err = (Path(f"{base}.{x}").read_bytes() for x in ("out", "err"))
        for x in ("in", "out", "err"):
            os.unlink(f"{base}.{x}")
        left = sorted(p.name for p in tmp.iterdir())
        shutil.rmtree(tmp)
        return Run(list(job.argv), rep["rc"], _text(out), _text(err), rep["timed_out"], left)

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait(timeout=30)


class Pool:
    """A few drivers; ``run_all`` runs jobs on them concurrently."""

    def __init__(self, work: Path, tmpdir: Path) -> None:
        self.drivers: queue.Queue = queue.Queue()
        self.all = [Driver(work, f"driver{i}", tmpdir) for i in range(WORKERS)]
        for d in self.all:
            self.drivers.put(d)

    def run(self, job: Job) -> Run:
        d = self.drivers.get()
        try:
            return d.run(job)
        finally:
            self.drivers.put(d)

    def run_all(self, jobs: list[Job]) -> dict[Job, Run]:
        todo = list(dict.fromkeys(jobs))
        with ThreadPoolExecutor(WORKERS) as ex:
            return dict(zip(todo, ex.map(self.run, todo)))

    def close(self) -> None:
        for d in self.all:
            d.close()


def _text(data: bytes) -> str:
    """The output as text; bytes that are not UTF-8 become lone surrogates, which _RAW rejects."""
    return data.decode("utf-8", errors="surrogateescape")


def console_script(job: Job, tmpdir: Path) -> Run:
    if not OFFNAO.exists():
        pytest.skip(f"{OFFNAO} (the console script) not found")
    try:
        p = subprocess.run([str(OFFNAO), *job.argv], input=job.stdin.encode(), capture_output=True,
                           env=child_env(tmpdir), cwd=job.cwd, timeout=TIMEOUT)
    except subprocess.TimeoutExpired as e:
        return Run(list(job.argv), -9, "", f"timed out: {e}", True)
    return Run(list(job.argv), p.returncode, _text(p.stdout), _text(p.stderr))


# --------------------------------------------------------------------------- what every run must be

# what a terminal would act on: C0 controls (but \n between lines), DEL, C1, bidi controls and
# isolates, line/paragraph separators, the BOM
_RAW = re.compile("[\x00-\x09\x0b-\x1f\x7f-\x9f\u061c\u200e\u200f\u2028\u2029\u202a-\u202e\u2066-\u2069\ufeff\udc80-\udcff]")
STEP_KEYS = "n\nN\ns\nP\nq\n"

# every line `offnao info LOG` prints: a key, or a topic row (topic, count, rate, schema)
INFO_LINE = re.compile(r"(file|format|messages|duration|robots|truth|schemas|attachments|warning): "
                       r"|topics:$|  \S.*? +\d+  +(\d+\.\d\d Hz|-)  ")
# every line the stepper prints for n N s P q
STEP_LINE = re.compile(r"\[\d+/\d+\] robot \d+ frame |inputs:$|  \S|ball: |team ball: |decision: |why not: |logged decision: "
                       r"|truth ball: |no (later|earlier) decision change$|at the (first|last) tick$")


def assert_clean(run: Run, log: Path, *, allowed: tuple[int, ...] = (0, 2), warn: Optional[tuple[str, ...]] = None) -> None:
    """The README's promise for one run. ``warn``: substrings each of which some warning line
    must hold (None: no demand; an empty tuple: no warning at all)."""
    assert not run.timed_out, f"hang: {run}"
    for name, text in (("stdout", run.out), ("stderr", run.err)):
        assert "Traceback" not in text, f"traceback on {name}: {run}"
        m = _RAW.search(text)
        assert m is None, f"raw control character {m.group()!r} on {name} at {m.start()}: {run}"
        if name == "stdout" and "--json" in run.argv:   # one line of JSON by design: bounded in size
            assert len(text) < MAX_JSON, f"{len(text)} characters of JSON: {run}"
            continue
        long = [len(line) for line in text.splitlines() if len(line) > MAX_LINE]
        assert not long, f"a {long[0]}-character line on {name}: {run}"
    assert "internal error" not in run.err, f"a bug (exit {run.rc}): {run}"
    assert not run.tmp_left, f"left in $TMPDIR: {run.tmp_left}: {run}"
    assert run.rc in allowed, f"exit {run.rc}, expected one of {allowed}: {run}"
    lines = run.err.splitlines()
    if run.rc == 2:
        assert len(lines) == 1 and lines[0].startswith("offnao: error: "), f"exit 2 wants one error line: {run}"
        assert log.name in lines[0], f"the error line does not name {log.name}: {run}"
        return
    warnings = [line for line in lines if line.startswith("offnao: warning: ")]
    assert warnings == lines, f"stderr holds more than warning lines: {run}"
    assert len(warnings) <= MAX_WARNINGS, f"{len(warnings)} warning lines (a flood): {run}"
    assert len(set(warnings)) == len(warnings), f"a warning said twice: {run}"
    for w in warn or ():
        assert any(w in line for line in warnings), f"no warning says {w!r}: {run}"
    if warn == ():
        assert not warnings, f"a clean log warned: {run}"


def no_temporaries(*dirs: Path) -> None:
    for d in dirs:
        left = sorted(p.name for p in d.glob(".*.offnao-*.tmp"))
        assert not left, f"temporary files left in {d}: {left}"


# --------------------------------------------------------------------------- the corpus

@dataclass
class Msg:
    topic: str
    schema: tuple[str, str, bytes]          # name, encoding, data
    log_time: int
    data: bytes
    message_encoding: str = "json"


@dataclass
class Base:
    msgs: list[Msg]
    metadata: dict[str, dict[str, str]]
    t0: int

    def ticks(self, robot: int = 1) -> list[int]:
        return [i for i, m in enumerate(self.msgs) if m.topic == f"/robot/{robot}/vision/ball"]


def load(path: Path) -> Base:
    msgs = []
    with open(path, "rb") as f:
        reader = make_reader(f)
        metadata = {md.name: dict(md.metadata) for md in reader.iter_metadata()}
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            s = (schema.name, schema.encoding, bytes(schema.data))
            msgs.append(Msg(channel.topic, s, message.log_time, bytes(message.data), channel.message_encoding))
    t0 = msgs[0].log_time
    return Base([m for m in msgs if m.log_time <= t0 + int(KEEP_S * 1e9)], metadata, t0)


def write(path: Path, msgs: list[Msg], metadata: dict, chunk_size: int = 8192) -> Path:
    """``msgs`` in the order given (not sorted: some variants are out of order on purpose)."""
    with open(path, "wb") as f:
        w = Writer(f, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        w.start(profile="", library="fuzz")
        for name, md in metadata.items():
            w.add_metadata(name, md)
        sids: dict = {}
        cids: dict = {}
        for m in msgs:
            if m.schema not in sids:
                sids[m.schema] = w.register_schema(*m.schema)
            key = (m.topic, m.schema, m.message_encoding)
            if key not in cids:
                cids[key] = w.register_channel(m.topic, m.message_encoding, sids[m.schema])
            w.add_message(cids[key], log_time=m.log_time, data=m.data, publish_time=m.log_time)
        w.finish()
    return path


_DROP = object()


def body(m: Msg) -> dict:
    return json.loads(m.data)


def raw(m: Msg, data: bytes) -> Msg:
    return Msg(m.topic, m.schema, m.log_time, data, m.message_encoding)


def edited(m: Msg, **changes) -> Msg:
    d = body(m)
    for k, v in changes.items():
        if v is _DROP:
            d.pop(k)
        else:
            d[k] = v
    return raw(m, json.dumps(d).encode())


def retopic(m: Msg, topic: str) -> Msg:
    return Msg(topic, m.schema, m.log_time, m.data, m.message_encoding)


def retime(m: Msg, t: int) -> Msg:
    return Msg(m.topic, m.schema, t, m.data, m.message_encoding)


def spliced(m: Msg, key: str, text: bytes) -> Msg:
    """``m`` with ``key`` set to the raw JSON text ``text`` (which json.dumps would not write)."""
    d = body(m)
    d[key] = "@@SPLICE@@"
    return raw(m, json.dumps(d).encode().replace(b'"@@SPLICE@@"', text))


def deep(n: int) -> bytes:
    return b"[" * n + b"]" * n


# An edit takes the base, a copy of its message list and the seeded generator, and returns
# the messages to write.
Edit = Callable[[Base, list[Msg], random.Random], list[Msg]]


def at(topic: str, fn: Callable[[Msg], Msg], which: str = "mid") -> Edit:
    """``fn`` applied to one message on ``topic``: the middle one, the first, or a random one."""
    def edit(b: Base, msgs: list[Msg], rng: random.Random) -> list[Msg]:
        idx = [i for i, m in enumerate(msgs) if m.topic == topic]
        i = idx[len(idx) // 2] if which == "mid" else idx[0] if which == "first" else idx[rng.randrange(len(idx))]
        msgs[i] = fn(msgs[i])
        return msgs
    return edit


def every(topic: str, fn: Callable[[Msg], Msg]) -> Edit:
    def edit(b: Base, msgs: list[Msg], rng: random.Random) -> list[Msg]:
        return [fn(m) if m.topic == topic else m for m in msgs]
    return edit


def alternate(topic: str, even: Callable[[Msg], Msg], odd: Callable[[Msg], Msg]) -> Edit:
    def edit(b: Base, msgs: list[Msg], rng: random.Random) -> list[Msg]:
        out, n = [], 0
        for m in msgs:
            if m.topic == topic:
                m = (odd if n % 2 else even)(m)
                n += 1
            out.append(m)
        return out
    return edit


def add_topic(topic: str, like: str, fn: Callable[[Msg], Msg] = lambda m: m) -> Edit:
    """A copy of every ``like`` message on ``topic`` too (same schema, same time)."""
    def edit(b: Base, msgs: list[Msg], rng: random.Random) -> list[Msg]:
        out = []
        for m in msgs:
            out.append(m)
            if m.topic == like:
                out.append(fn(retopic(m, topic)))
        return out
    return edit


def with_record(topic: str, rtype: str, payload: dict, every_tick: bool = False) -> Edit:
    """Messages of a type the base log lacks, with our JSON Schema for it, at the log time of
    a vision message (written before it): at every tick, or at the 30th."""
    def edit(b: Base, msgs: list[Msg], rng: random.Random) -> list[Msg]:
        from replay.core import records as r
        from replay.core.schemas import schema_bytes
        s = (f"offnao.{rtype}", "jsonschema", schema_bytes(getattr(r, rtype)))
        out, n = [], 0
        for m in msgs:
            if m.topic == V and (every_tick or n == 30):
                out.append(Msg(topic, s, m.log_time, json.dumps(payload).encode()))
            n += m.topic == V
            out.append(m)
        return out
    return edit


def duplicate_vision(b: Base, msgs: list[Msg], rng: random.Random) -> list[Msg]:
    """The 30th vision message written twice (one frame, one log time, two ticks)."""
    i = [i for i, m in enumerate(msgs) if m.topic == V][30]
    return msgs[:i + 1] + [msgs[i]] + msgs[i + 1:]


def same_frame_twice(b: Base, msgs: list[Msg], rng: random.Random) -> list[Msg]:
    idx = [i for i, m in enumerate(msgs) if m.topic == V]
    msgs[idx[31]] = edited(msgs[idx[31]], frame=body(msgs[idx[30]])["frame"])
    return msgs


def frames_backwards(b: Base, msgs: list[Msg], rng: random.Random) -> list[Msg]:
    """Frame numbers counting down (inputs and logged outputs alike), log times going up."""
    return [edited(m, frame=10_000 - body(m)["frame"]) if m.topic in (V, BALL, BEH, TEAM_BALL) else m for m in msgs]


def shuffled_file_order(b: Base, msgs: list[Msg], rng: random.Random) -> list[Msg]:
    """60 messages written out of log-time order (the reader puts them back in order)."""
    i = len(msgs) // 3
    block = msgs[i:i + 60]
    rng.shuffle(block)
    return msgs[:i] + block + msgs[i + 60:]


def clock_jump_back(b: Base, msgs: list[Msg], rng: random.Random) -> list[Msg]:
    """Ten ticks again, their log times a second earlier (a clock that jumped back)."""
    idx = [i for i, m in enumerate(msgs) if m.topic == V]
    lo, hi = idx[40], idx[50]
    return msgs[:hi] + [retime(m, m.log_time - 10**9 + 1) for m in msgs[lo:hi]] + msgs[hi:]


def shift_times(offset: int) -> Edit:
    def edit(b: Base, msgs: list[Msg], rng: random.Random) -> list[Msg]:
        return [retime(m, m.log_time - b.t0 + offset) for m in msgs]
    return edit


def last_tick_at(t: int) -> Edit:
    def edit(b: Base, msgs: list[Msg], rng: random.Random) -> list[Msg]:
        last = msgs[-1].log_time
        return [retime(m, t) if m.log_time == last else m for m in msgs]
    return edit


def unchanged(b: Base, msgs: list[Msg], rng: random.Random) -> list[Msg]:
    return msgs


def metadata_edit(md: dict) -> Callable[[Base], dict]:
    return lambda b: {**b.metadata, "offnao": {**b.metadata.get("offnao", {}), **md}}


V = "/robot/1/vision/ball"
POSE = "/robot/1/pose"
BEH = "/robot/1/behaviour"
BALL = "/robot/1/ball"
TEAM_BALL = "/robot/1/team_ball"
ODO = "/robot/1/odometry"
GAME = "/game"
HOSTILE = "\x1b[31mred\x1b[0m\x00nul\u202edesrever\r\nsecond line\x07\x9b2J"
SEPARATORS = "a\u2028b\x85c\u2029d\x1ce\x0bf"

INVALID = ("invalid messages skipped",)
UNKNOWN = ("unknown topics kept",)
SHAPE = ("/robot/1/pose",)            # some warning names the topic of the malformed message


@dataclass
class Variant:
    name: str
    edit: Edit
    warn: Optional[tuple[str, ...]] = None   # each must be in a warning line of info, replay and step
    info_warn: Optional[tuple[str, ...]] = "same"  # type: ignore[assignment]  # info's, if not warn's
    check_passes: bool = False               # replay --check must exit 0 (the edit changes no output)
    robots: tuple[int, ...] = (1,)           # the robots replay must see (with ticks)
    info_robots: Optional[tuple[int, ...]] = None   # the robots info must see (with any message), if not those
    exports: tuple[str, ...] = ()            # exports to test: rrd, mcap, video
    metadata: Optional[Callable[[Base], dict]] = None

    def info_warnings(self):
        return self.warn if self.info_warn == "same" else self.info_warn


ALL = ("rrd", "mcap", "video")

VARIANTS = [
    Variant("unchanged", unchanged, warn=(), check_passes=True),
    # wrong JSON types
    Variant("vision_frame_string", at(V, lambda m: edited(m, frame="40")), warn=INVALID),
    Variant("vision_seen_int", at(V, lambda m: edited(m, seen=1)), warn=INVALID),
    Variant("pose_x_bool", at(POSE, lambda m: edited(m, x_mm=True)), warn=INVALID),
    Variant("pose_cov_string", at(POSE, lambda m: edited(m, cov="[[1,0,0],[0,1,0],[0,0,1]]")), warn=INVALID),
    Variant("game_state_number", at(GAME, lambda m: edited(m, state=7), "first"), warn=INVALID),
    Variant("info_role_unknown", at("/robot/1/info", lambda m: edited(m, role="keeper"), "first"), warn=INVALID),
    Variant("motion_stance_object", every("/robot/1/motion", lambda m: edited(m, stance={"stance": "stand"})),
            warn=INVALID),
    Variant("logged_decision_as_list", at(BEH, lambda m: raw(m, json.dumps(list(body(m).values())).encode())),
            warn=INVALID),
    Variant("team_ball_contributors_nested", every(TEAM_BALL, lambda m: edited(m, contributors=[[1]])), warn=INVALID),
    # missing and extra fields
    Variant("vision_missing_frame", at(V, lambda m: edited(m, frame=_DROP)), warn=INVALID),
    Variant("vision_missing_seen_everywhere", every(V, lambda m: edited(m, seen=_DROP)), warn=INVALID, robots=(),
            info_robots=(1,), exports=("video", "mcap")),
    Variant("pose_missing_cov", at(POSE, lambda m: edited(m, cov=_DROP)), warn=INVALID),
    Variant("odometry_empty_object", at(ODO, lambda m: raw(m, b"{}")), warn=INVALID),
    Variant("extra_fields_everywhere", lambda b, msgs, rng: [
        edited(m, zz_extra={"a": [1, 2, {"b": None}]}, covariance=[[1]], source="c++") for m in msgs],
        warn=(), check_passes=True),
    # deep nesting, as JSON text
    Variant("deep_nesting_extra_field", at(V, lambda m: spliced(m, "zz_extra", deep(2000)))),
    Variant("deep_nesting_objects", at(ODO, lambda m: raw(m, b'{"a":' * 2000 + b"1" + b"}" * 2000))),
    Variant("deep_nesting_in_cov", at(POSE, lambda m: spliced(m, "cov", deep(2000))), warn=INVALID),
    Variant("deep_nesting_unknown_topic", add_topic("/fuzz/deep", V, lambda m: raw(m, deep(2000))), warn=UNKNOWN,
            exports=("mcap",)),
    # wrong matrix shapes
    Variant("pose_cov_2x2", every(POSE, lambda m: edited(m, cov=[[1600.0, 0.0], [0.0, 1600.0]])), exports=("rrd",),
            warn=SHAPE),
    Variant("pose_cov_flat", every(POSE, lambda m: edited(m, cov=[1600.0, 0, 0, 0, 1600.0, 0, 0, 0, 0.0016])),
            warn=INVALID),
    Variant("pose_cov_ragged", every(POSE, lambda m: edited(m, cov=[[1600.0, 0.0, 0.0], [0.0], [0.0, 0.0, 0.0016]])),
            warn=SHAPE),
    Variant("pose_cov_ragged_at_kickoff", lambda b, msgs, rng: [
        edited(m, phase="normal") if m.topic == GAME else
        edited(m, cov=[[1600.0, 0.0, 0.0], [0.0], [0.0, 0.0, 0.0016]]) if m.topic == POSE else m for m in msgs],
            warn=SHAPE),
    Variant("pose_cov_4x4", every(POSE, lambda m: edited(m, cov=[[1600.0 * (i == j) for j in range(4)]
                                                                  for i in range(4)])),
            warn=SHAPE),
    Variant("pose_cov_empty", at(POSE, lambda m: edited(m, cov=[])), warn=SHAPE),
    Variant("pose_cov_negative", every(POSE, lambda m: edited(m, cov=[[-1600.0, 0.0, 0.0], [0.0, -1600.0, 0.0],
                                                                       [0.0, 0.0, -1.0]]))),
    Variant("logged_ball_cov_ragged", every(BALL, lambda m: edited(m, cov=[[1.0, 0.0], [0.0]]))),
    # huge and negative numbers, frames and times
    Variant("vision_distance_1e308", every(V, lambda m: edited(m, distance_mm=1e308) if body(m)["seen"] else m),
            exports=("rrd", "video")),
    Variant("vision_distance_minus_1e308", every(V, lambda m: edited(m, distance_mm=-1e308) if body(m)["seen"] else m)),
    Variant("vision_distance_1e999_literal", at(V, lambda m: spliced(m, "distance_mm", b"1e999")), warn=INVALID),
    Variant("vision_frame_2p70", every(V, lambda m: edited(m, frame=2**70 + body(m)["frame"])), exports=ALL),
    Variant("vision_frame_minus_2p63", every(V, lambda m: edited(m, frame=-2**63 + body(m)["frame"])),
            exports=("rrd", "video")),
    Variant("pose_1e308", every(POSE, lambda m: edited(m, x_mm=1e308, y_mm=-1e308, theta_rad=1e308)),
            exports=("rrd", "video")),
    Variant("odometry_1e308", alternate(ODO, lambda m: edited(m, forward_mm=1e308, turn_rad=1e308),
                                        lambda m: edited(m, forward_mm=-1e308, left_mm=-1e308)), exports=("video",)),
    Variant("head_1e308", every("/robot/1/head", lambda m: edited(m, yaw_rad=1e308, pitch_rad=-1e308))),
    Variant("game_secondary_time_minus_1e308", every(GAME, lambda m: edited(m, secondary_time_s=-1e308))),
    Variant("info_player_2p70", at("/robot/1/info", lambda m: edited(m, player=2**70, team=-2**70), "first")),
    Variant("team_rx_huge", with_record("/robot/1/team/rx", "TeamPacket",
                                        {"sender": 2**70, "ball_x_mm": 1e308, "ball_y_mm": -1e308,
                                         "ball_var_mm2": 1e308, "sent_ns": 2**64 - 1}, every_tick=True),
            exports=("rrd",)),
    Variant("team_rx_negative_variance", with_record("/robot/1/team/rx", "TeamPacket",
                                                     {"sender": 2, "ball_x_mm": -1000.0, "ball_y_mm": 0.0,
                                                      "ball_var_mm2": -5.0, "sent_ns": -1}, every_tick=True)),
    Variant("robots_seen_extreme", with_record("/robot/1/vision/robots", "VisionRobots",
                                               {"robots": [{"distance_mm": 1e308, "heading_rad": -1e308},
                                                           {"distance_mm": -5.0, "heading_rad": 0.0},
                                                           {"distance_mm": 0.0, "heading_rad": 1e300}] * 300},
                                               every_tick=True), exports=ALL),
    Variant("robots_seen_for_a_robot_that_never_ticks",
            with_record("/robot/9/vision/robots", "VisionRobots",
                        {"robots": [{"distance_mm": 500.0, "heading_rad": 0.1}]}, every_tick=True),
            check_passes=True, info_robots=(1, 9)),
    Variant("robots_seen_not_a_list", with_record("/robot/1/vision/robots", "VisionRobots", {"robots": 5}),
            warn=INVALID, check_passes=True),
    Variant("penalty_hostile_and_huge", with_record("/robot/1/penalty", "PenaltyState",
                                                    {"penalised": True, "reason": HOSTILE, "secs_remaining": 1e308})),
    Variant("logged_weight_huge", every(BALL, lambda m: edited(m, weight=1e308, frame=2**70))),
    Variant("times_from_zero", shift_times(0), check_passes=True),
    # the last 0.6 s of the 2.1 s log lie beyond 2^63 - 1 ns: invalid (offnao's times are signed)
    Variant("times_crossing_2p63", shift_times(2**63 - 1 - 1_500_000_000), warn=INVALID, check_passes=True,
            exports=ALL),
    Variant("last_tick_at_max_uint64", last_tick_at(2**64 - 1), exports=("rrd", "mcap")),
    # NaN / Infinity / null / empty / not UTF-8 / not JSON
    Variant("vision_distance_nan_token", at(V, lambda m: spliced(m, "heading_rad", b"NaN")),
            warn=INVALID + ("NaN, Infinity",)),
    Variant("pose_infinity_token", at(POSE, lambda m: spliced(m, "x_mm", b"-Infinity")),
            warn=INVALID + ("NaN, Infinity",)),
    Variant("pose_null_number", at(POSE, lambda m: edited(m, x_mm=None)), warn=INVALID),
    Variant("vision_distance_null_when_seen", every(V, lambda m: edited(m, distance_mm=None) if body(m)["seen"] else m)),
    Variant("null_body", at(V, lambda m: raw(m, b"null")), warn=INVALID),
    Variant("empty_body", at(V, lambda m: raw(m, b"")), warn=INVALID),
    Variant("invalid_utf8_value", at(BEH, lambda m: spliced(m, "reason", b'"bad \xff\xfe utf-8 \xc3\x28"')),
            warn=INVALID),
    Variant("binary_body", at(POSE, lambda m: raw(m, bytes(range(256)))), warn=INVALID),
    # duplicated and reordered ticks
    Variant("duplicate_vision_tick", duplicate_vision, exports=("rrd",)),
    Variant("same_frame_twice", same_frame_twice),
    Variant("frames_backwards", frames_backwards, check_passes=True),
    Variant("file_order_shuffled", shuffled_file_order, warn=("out of log-time order",), check_passes=True),
    Variant("clock_jump_back", clock_jump_back, exports=("video",)),
    # unicode and control characters in topics and logged strings
    Variant("reason_hostile", every(BEH, lambda m: edited(m, reason=HOSTILE + body(m)["reason"]))),
    Variant("reason_line_separators", every(BEH, lambda m: edited(m, reason=SEPARATORS + body(m)["reason"]))),
    Variant("state_region_kick_hostile", every(BEH, lambda m: edited(m, state=HOSTILE, region=HOSTILE, kick=HOSTILE))),
    Variant("their_motion_hostile", with_record("/robot/1/their/motion", "TheirMotion",
                                                {"action_type": HOSTILE, "action": None}, every_tick=True),
            exports=("rrd",)),
    Variant("topic_hostile", add_topic("/robot/1/\x1b[2J" + HOSTILE, ODO), warn=UNKNOWN, exports=("mcap",)),
    Variant("topic_trailing_newline", add_topic("/robot/2/vision/ball\n", V), warn=UNKNOWN, exports=("mcap",)),
    Variant("topic_carriage_return", add_topic("/robot/2/vision/ball\r", V), warn=UNKNOWN),
    Variant("topic_line_separators", add_topic("/fuzz/" + SEPARATORS, ODO), warn=UNKNOWN),
    Variant("topic_arabic_indic_digit", add_topic("/robot/\u0662/vision/ball", V), warn=UNKNOWN),
    Variant("topic_leading_zero", add_topic("/robot/02/vision/ball", V), warn=UNKNOWN),
    Variant("topic_long", add_topic("/fuzz/" + "x" * 5000, ODO), warn=UNKNOWN),
    Variant("many_hostile_unknown_topics", lambda b, msgs, rng: msgs + [
        retopic(msgs[i], f"/fuzz/{HOSTILE}/{i}") for i in range(0, 400, 4)], warn=UNKNOWN),
    Variant("schema_name_hostile", lambda b, msgs, rng: [
        Msg(m.topic, ("offnao.\x1b[1mVisionBall\u202e", "jsonschema", b"{}"), m.log_time, m.data)
        if m.topic == V and n % 2 else m for n, m in enumerate(msgs)]),
    Variant("metadata_hostile", unchanged, metadata=metadata_edit({"field": HOSTILE, "scenario": HOSTILE}),
            warn=("unknown field",), info_warn=None, check_passes=True),
    Variant("metadata_format_version_9", unchanged, metadata=metadata_edit({"format_version": "9\x1b[2J"})),
    # one 50 MB message (a logged reason), kept cheap: it compresses to almost nothing
    Variant("reason_50mb", at(BEH, lambda m: edited(m, reason="\x1b[2J" + "x" * (50 * 2**20))), exports=("mcap",)),
]

_BY_NAME = {v.name: v for v in VARIANTS}
assert len(_BY_NAME) == len(VARIANTS)


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("fuzz")


@pytest.fixture(scope="module")
def tmpdir_(work) -> Path:
    """The commands' $TMPDIR: empty after every command."""
    p = work / "TMPDIR"
    p.mkdir()
    return p


@pytest.fixture(scope="module")
def pool(work, tmpdir_):
    p = Pool(work, tmpdir_)
    yield p
    p.close()


@pytest.fixture(scope="module")
def base(pool, work) -> tuple[Base, Path]:
    sim = work / "sim.mcap"
    run = pool.run(Job(("sim", "penalty", "--shots", "1", "--seed", "3", "--out", str(sim))))
    assert run.rc == 0, str(run)
    b = load(sim)
    assert len(b.ticks()) >= 60, "the simulated log is shorter than the fuzz corpus expects"
    return b, write(work / "base.mcap", b.msgs, b.metadata)


@pytest.fixture(scope="module")
def corpus(base, work) -> dict[str, Path]:
    b, _ = base
    rng = random.Random(SEED)
    (work / "corpus").mkdir()
    out = {}
    for v in VARIANTS:
        msgs = v.edit(b, list(b.msgs), rng)
        out[v.name] = write(work / "corpus" / f"{v.name}.mcap", msgs, v.metadata(b) if v.metadata else b.metadata)
    return out


def selected(request, test_name: str) -> list[dict]:
    """The parameters of the selected (collected, not deselected) items of ``test_name``, so
    that a module fixture runs the commands of those only."""
    return [item.callspec.params for item in request.session.items
            if getattr(item, "originalname", None) == test_name and hasattr(item, "callspec")]




# --------------------------------------------------------------------------- every command on every variant

COMMANDS = {
    "info": lambda log: ("info", log),
    "info_json": lambda log: ("info", log, "--json"),
    "replay": lambda log: ("replay", log),
    "replay_json": lambda log: ("replay", log, "--json"),
    "replay_check": lambda log: ("replay", log, "--check", "--diff"),
    "step": lambda log: ("step", log, "--robot", "1"),
}


def _commands(v: Variant) -> list[str]:
    # --json replay only where the robots are the point (topics that must not be a robot's)
    return [c for c in COMMANDS if c != "replay_json" or v.robots != (1,) or v.name.startswith("topic_")]


def _job(v: Variant, command: str, log: Path) -> Job:
    return Job(tuple(map(str, COMMANDS[command](log))), stdin=STEP_KEYS if command == "step" else "")


@pytest.fixture(scope="module")
def matrix(request, pool, corpus) -> dict[tuple[str, str], Run]:
    wanted = [(p["variant"], p["command"]) for p in selected(request, "test_every_command_on_every_variant")]
    # the slow ones first, so that the two drivers end together
    wanted.sort(key=lambda vc: (vc[0] != "reason_50mb", vc[1] != "step"))
    jobs = {vc: _job(_BY_NAME[vc[0]], vc[1], corpus[vc[0]]) for vc in wanted}
    runs = pool.run_all(list(jobs.values()))
    return {vc: runs[job] for vc, job in jobs.items()}


def _cases():
    for v in VARIANTS:
        for cmd in _commands(v):
            yield pytest.param(v.name, cmd, id=f"{v.name}-{cmd}")


@pytest.mark.parametrize("variant, command", list(_cases()))
def test_every_command_on_every_variant(matrix, corpus, variant, command):
    v, log = _BY_NAME[variant], corpus[variant]
    run = matrix[(variant, command)]
    allowed = ((0,) if v.check_passes else (0, 1, 2)) if command == "replay_check" else (0, 2)
    if command == "info":       # text info says its warnings on stdout, in its own lines
        assert_clean(run, log, allowed=allowed, warn=())
        if run.rc != 0:
            return
        bad = [line for line in run.out.splitlines() if not INFO_LINE.match(line)]
        assert not bad, f"info printed a line it has no shape for (text from the log broke a line?) {bad[:3]}: {run}"
        said = [line for line in run.out.splitlines() if line.startswith("warning:")]
        for w in v.info_warnings() or ():
            assert any(w in line for line in said), f"info says no warning with {w!r}: {run}"
        if v.info_warnings() == ():
            assert not said, f"info warned on a clean log: {run}"
        return
    warn = v.info_warnings() if command == "info_json" else v.warn
    assert_clean(run, log, allowed=allowed, warn=warn)
    if run.rc != 0:
        return
    if command == "info_json":
        d = json.loads(run.out)
        assert sorted(x["robot"] for x in d["robots"]) == list(v.info_robots or v.robots), run.out[:2000]
        if v.info_warnings() == ():
            assert d["warnings"] == [] and d["invalid_messages"] == 0, run.out[:2000]
    elif command == "replay_json":
        assert json.loads(run.out)["summary"]["robots"] == list(v.robots), run.out[:2000]
    elif command == "step":
        bad = [line for line in run.out.splitlines() if not STEP_LINE.match(line)]
        assert not bad, f"step printed a line it has no shape for (text from the log broke a line?) {bad[:3]}: {run}"
        # n N s P: four answers after the first tick's line, each naming a tick or saying why not
        assert run.out.count("robot 1 frame") + run.out.count("decision change") >= 4, str(run)


def test_a_null_body_is_not_called_nan(pool, corpus):
    """A JSON ``null`` where a message belongs is an invalid message, not a NaN number."""
    run = pool.run(Job(("info", str(corpus["null_body"]), "--json")))
    assert_clean(run, corpus["null_body"], allowed=(0,), warn=INVALID)
    assert "NaN" not in run.err, str(run)


# --------------------------------------------------------------------------- exports

EXPORT_FLAG = {"rrd": "--rrd", "mcap": "--mcap", "video": "--video"}
EXPORT_NAME = {"rrd": "out.rrd", "mcap": "out.mcap", "video": "out.mp4"}


def _export_cases():
    for v in VARIANTS:
        for sink in v.exports:
            yield pytest.param(v.name, sink, id=f"{v.name}-{sink}")
    for name in ("unchanged", "topic_hostile"):
        yield pytest.param(name, "all", id=f"{name}-all")


def _export_job(variant: str, sink: str, log: Path, work: Path) -> Job:
    d = work / "exports" / f"{variant}-{sink}"
    sinks = ALL if sink == "all" else (sink,)
    argv = ["replay", str(log)]
    for s in sinks:
        argv += [EXPORT_FLAG[s], str(d / EXPORT_NAME[s])]
    return Job(tuple(argv), cwd=str(d))


@pytest.fixture(scope="module")
def export_runs(request, pool, corpus, work) -> dict[tuple[str, str], Run]:
    wanted = [(p["variant"], p["sink"]) for p in selected(request, "test_exports_are_whole_or_absent")]
    jobs = {}
    for variant, sink in wanted:
        jobs[(variant, sink)] = job = _export_job(variant, sink, corpus[variant], work)
        Path(job.cwd).mkdir(parents=True)
    runs = pool.run_all(list(jobs.values()))
    return {k: runs[j] for k, j in jobs.items()}


@pytest.mark.parametrize("variant, sink", list(_export_cases()))
def test_exports_are_whole_or_absent(export_runs, pool, corpus, work, variant, sink):
    """``replay --rrd/--mcap/--video``: exit 0 and every asked-for file whole (an .rrd with
    Rerun's header, an annotated log with its footer that reads back untruncated, an .mp4 that
    PyAV opens with one frame per tick), or exit 2 and none of them; no temporary file."""
    v, log = _BY_NAME[variant], corpus[variant]
    run = export_runs[(variant, sink)]
    outdir = work / "exports" / f"{variant}-{sink}"
    assert_clean(run, log, warn=v.warn)
    no_temporaries(outdir, log.parent)
    made = sorted(p.name for p in outdir.iterdir())
    sinks = ALL if sink == "all" else (sink,)
    if run.rc != 0:
        assert not made, f"exit {run.rc} but {made} were written: {run}"
        return
    # an export with nothing to draw is not written, and a warning says so
    skipped = {s for s in sinks if f"{EXPORT_NAME[s]} not written" in run.err}
    assert made == sorted(EXPORT_NAME[s] for s in sinks if s not in skipped), f"asked for {sinks}, wrote {made}: {run}"
    for s in set(sinks) - skipped:
        path = outdir / EXPORT_NAME[s]
        assert f"wrote {path}" in run.out, f"{path} written but not said: {run}"
        data = path.read_bytes()
        if s == "rrd":
            assert data[:4] == b"RRF2", f"{path} does not start with Rerun's magic: {data[:8]!r}"
        elif s == "mcap":
            assert data[:8] == data[-8:] == b"\x89MCAP0\r\n", f"{path} has no footer"
            back = pool.run(Job(("info", str(path), "--json")))
            assert_clean(back, path, allowed=(0,))
            d = json.loads(back.out)
            assert not d["truncated"] and d["messages"] > 0, str(back)
        else:
            import av
            with av.open(str(path)) as c:
                frames = sum(1 for _ in c.decode(video=0))
            ticks = int(re.search(r"replayed (\d+) ticks", run.out).group(1))
            assert frames == ticks, f"{path}: {frames} frames for {ticks} ticks"


# --------------------------------------------------------------------------- truncation

_MAGIC = b"\x89MCAP0\r\n"
_OPCODES = {0x01: "header", 0x02: "footer", 0x03: "schema", 0x04: "channel", 0x05: "message", 0x06: "chunk",
            0x07: "message_index", 0x08: "chunk_index", 0x09: "attachment", 0x0A: "attachment_index",
            0x0B: "statistics", 0x0C: "metadata", 0x0D: "metadata_index", 0x0E: "summary_offset", 0x0F: "data_end"}


def record_starts(data: bytes) -> list[tuple[int, str]]:
    """Where each top-level record starts (MCAP: opcode u8, length u64 LE, content), read here
    from the specification rather than through a library."""
    out, pos = [], len(_MAGIC)
    while pos + 9 <= len(data) - len(_MAGIC):
        op, n = struct.unpack_from("<BQ", data, pos)
        out.append((pos, _OPCODES.get(op, hex(op))))
        pos += 9 + n
    return out


def cut_points(data: bytes) -> list[tuple[int, str]]:
    """Every 64th of the file, the start of every chunk and of the first two records of every
    other kind (and 9 bytes on: a record's opcode and length without its content), and the
    edges: nothing, part of the magic, the magic alone, all but the last byte."""
    n = len(data)
    cuts = {i * n // 64: f"{i}/64" for i in range(64)}
    kinds: dict[str, int] = {}
    for pos, kind in record_starts(data):
        kinds[kind] = kinds.get(kind, 0) + 1
        if kind == "chunk" or kinds[kind] <= 2:
            cuts.setdefault(pos, f"before {kind} {kinds[kind]}")
            cuts.setdefault(pos + 9, f"{kind} {kinds[kind]} without content")
    for size, name in ((1, "1 byte"), (7, "7 bytes"), (len(_MAGIC), "magic only"), (n - 1, "all but 1 byte"),
                       (n - len(_MAGIC), "no footer magic")):
        cuts.setdefault(size, name)
    return sorted(cuts.items())


@pytest.fixture(scope="module")
def cuts(base, work) -> list[tuple[int, str, Path]]:
    _, path = base
    data = path.read_bytes()
    (work / "cut").mkdir()
    out = []
    for size, name in cut_points(data):
        p = work / "cut" / f"cut{size:07d}.mcap"
        p.write_bytes(data[:size])
        out.append((size, name, p))
    return out


def test_the_truncation_set_is_what_it_claims(cuts, base):
    """The cuts are distinct, inside the log, and at least ten fall on record boundaries (a
    log cut between two records as well as inside one)."""
    _, path = base
    data = path.read_bytes()
    sizes = [s for s, _, _ in cuts]
    assert len(set(sizes)) == len(sizes) >= 64 and all(0 <= s < len(data) for s in sizes)
    starts = [pos for pos, _ in record_starts(data)]
    assert sum(s in starts for s in sizes) >= 10
    assert {"header", "chunk", "data_end", "footer"} <= {k for _, k in record_starts(data)}
    assert starts[0] == len(_MAGIC) and data[-8:] == _MAGIC


def test_every_truncation_point_reads_a_prefix_or_fails_in_one_line(pool, cuts, base):
    """``info --json`` at every cut: exit 0 with one truncation warning that says how many
    messages it recovered (never more than the log has, and all of them only once the data is
    whole), or exit 2 naming the file. Every 16th cut also goes through text ``info``,
    ``replay --check`` (1: nothing logged to compare) and ``step``."""
    b, path = base
    data_end = [pos for pos, k in record_starts(path.read_bytes()) if k == "data_end"][0]
    jobs = []
    for i, (_size, _name, p) in enumerate(cuts):
        jobs.append(Job(("info", str(p), "--json")))
        if i % 16 == 3:
            jobs += [Job(("info", str(p))), Job(("replay", str(p), "--check")),
                     Job(("step", str(p), "--robot", "1"), stdin=STEP_KEYS)]
    runs = pool.run_all(jobs)
    failures, recovered = [], []
    for size, name, p in cuts:
        try:
            run = runs[Job(("info", str(p), "--json"))]
            assert_clean(run, p)
            if run.rc == 0:
                d = json.loads(run.out)
                assert d["messages"] <= len(b.msgs), f"{d['messages']} messages from a log of {len(b.msgs)}"
                if size < data_end:
                    assert d["truncated"], "a log cut before its data ended reads as whole"
                trunc = [line for line in run.err.splitlines() if "truncated" in line]
                assert len(trunc) == int(d["truncated"]), str(run)
                if d["truncated"]:
                    assert f"recovered {d['messages']} messages" in trunc[0], str(run)
                recovered.append((size, d["messages"]))
            for job in (j for j in runs if j.argv[1:2] == (str(p),) and j.argv != ("info", str(p), "--json")):
                assert_clean(runs[job], p, allowed=(0, 1, 2) if "--check" in job.argv else (0, 2))
        except AssertionError as e:
            failures.append(f"cut at {size} bytes ({name}): {e}")
    assert not failures, "\n".join(failures[:5]) + f"\n({len(failures)} of {len(cuts)} cuts failed)"
    # a prefix: the later the cut, the more is recovered, and a cut inside the data recovers part of it
    counts = [n for _, n in sorted(recovered)]
    assert counts == sorted(counts), recovered
    assert any(0 < n < len(b.msgs) for n in counts), recovered


# --------------------------------------------------------------------------- a broken ROS 2 bag

def _cut_db3(frac_num: int, frac_den: int):
    def edit(src: Path, dst: Path, rng: random.Random) -> None:
        data = src.read_bytes()
        dst.write_bytes(data[:len(data) * frac_num // frac_den])
    return edit


def _bytes_edit(fn):
    def edit(src: Path, dst: Path, rng: random.Random) -> None:
        dst.write_bytes(fn(bytearray(src.read_bytes()), rng))
    return edit


def _scribble(data: bytearray, rng: random.Random) -> bytes:
    for _ in range(256):
        data[rng.randrange(len(data) // 2, len(data))] = rng.randrange(256)
    return bytes(data)


def _sql_edit(*statements):
    def edit(src: Path, dst: Path, rng: random.Random) -> None:
        shutil.copyfile(src, dst)
        con = sqlite3.connect(dst)
        try:
            for st in statements:
                if callable(st):
                    st(con, rng)
                else:
                    con.execute(st)
            con.commit()
        finally:
            con.close()
    return edit


def _garbage_rows(con: sqlite3.Connection, rng: random.Random) -> None:
    ids = [r[0] for r in con.execute("SELECT id FROM messages ORDER BY id")]
    for i in ids[::5]:
        con.execute("UPDATE messages SET data = ? WHERE id = ?", (bytes(rng.randrange(256) for _ in range(40)), i))


BAG_VARIANTS = {
    "cut_1_8": _cut_db3(1, 8),
    "cut_1_2": _cut_db3(1, 2),
    "cut_7_8": _cut_db3(7, 8),
    "cut_first_page": _cut_db3(4096, 10**9),
    "zeroed_header": _bytes_edit(lambda d, rng: bytes(100) + bytes(d[100:])),
    "scribbled_second_half": _bytes_edit(_scribble),
    "empty": _bytes_edit(lambda d, rng: b""),
    "garbage_cdr_rows": _sql_edit(_garbage_rows),
    "truncated_cdr_rows": _sql_edit("UPDATE messages SET data = substr(data, 1, 3) WHERE id % 4 = 0"),
    "huge_and_negative_stamps": _sql_edit("UPDATE messages SET timestamp = 9223372036854775807 WHERE id % 7 = 0",
                                          "UPDATE messages SET timestamp = -9223372036854775808 WHERE id % 11 = 0"),
    "hostile_topic_names": _sql_edit("UPDATE topics SET name = name || char(27) || '[2J' || char(10) || char(8238) "
                                     "WHERE name = '/vision/VBalls'",
                                     "UPDATE topics SET type = 'evil' || char(27) || '/msg/X' WHERE name = '/joint_states'"),
}


@pytest.fixture(scope="module")
def bags(pool, work) -> dict[str, Path]:
    d = work / "bags"
    run = pool.run(Job(("sim", "penalty", "--shots", "1", "--seed", "3", "--format", "runswift-2025", "--out",
                        str(d / "sim"))))
    assert run.rc == 0, str(run)
    (src,) = (d / "sim").rglob("*.db3")
    rng = random.Random(SEED)
    out = {}
    for name, edit in BAG_VARIANTS.items():
        (d / name).mkdir()
        edit(src, d / name / f"{name}.db3", rng)
        out[name] = d / name / f"{name}.db3"
    return out


BAG_COMMANDS = ("import", "info", "replay")
BAG_REPLAYED = ("cut_1_2", "garbage_cdr_rows", "hostile_topic_names")   # replay = import + replay
def _bag_cases():
    for bag in BAG_VARIANTS:
        for command in BAG_COMMANDS:
            if command == "replay" and bag not in BAG_REPLAYED:
                continue
            yield pytest.param(bag, command, id=f"{bag}-{command}")


@pytest.fixture(scope="module")
def bag_runs(request, pool, bags) -> dict[tuple[str, str], Run]:
    jobs = {}
    for p in selected(request, "test_a_broken_bag_imports_or_fails_in_one_line"):
        bag = bags[p["bag"]]
        cwd = bag.parent / p["command"]
        cwd.mkdir()
        argv = {"import": ("import", str(bag), "--out", str(cwd / "out.mcap")), "info": ("info", str(bag)),
                "replay": ("replay", str(bag))}[p["command"]]
        jobs[(p["bag"], p["command"])] = Job(argv, cwd=str(cwd), timeout=BAG_TIMEOUT)
    runs = pool.run_all(list(jobs.values()))
    return {k: runs[j] for k, j in jobs.items()}


@pytest.mark.parametrize("bag, command", list(_bag_cases()))
def test_a_broken_bag_imports_or_fails_in_one_line(bag_runs, bags, pool, bag, command):
    """``import BAG --out X`` (and ``info``, ``replay`` of the bag): exit 0 with its problems
    in warning lines and X a whole offnao log, or exit 2 naming the bag and no X; no temporary
    file beside X, no imported log left in $TMPDIR."""
    path = bags[bag]
    run = bag_runs[(bag, command)]
    assert_clean(run, path)
    no_temporaries(path.parent, path.parent / command)
    wrote = sorted(p.name for p in (path.parent / command).iterdir())
    assert wrote in ([], ["out.mcap"]), f"wrote {wrote}, not only --out"
    if command != "import":
        return
    out = path.parent / command / "out.mcap"
    if run.rc != 0:
        assert not out.exists(), f"exit {run.rc} but {out} was written: {run}"
        return
    data = out.read_bytes()
    assert data[:8] == data[-8:] == _MAGIC, f"{out} has no footer"
    back = pool.run(Job(("info", str(out), "--json")))
    assert_clean(back, out, allowed=(0,), warn=())
    n = int(re.search(r"\((\d+) records\)", run.out).group(1))
    assert json.loads(back.out)["messages"] == n, f"says {n} records: {back}"


# --------------------------------------------------------------------------- the driver is the console script

AGREE = [("deep_nesting_extra_field", "info"), ("reason_hostile", "step"), ("vision_frame_string", "replay_check")]


def test_the_console_script_agrees_with_the_driver(pool, corpus, tmpdir_):
    """A sample of the corpus through the real ``offnao`` script: the same exit status, stdout
    and stderr as through the fuzz driver (which is what lets the driver stand for it)."""
    for variant, command in AGREE:
        job = _job(_BY_NAME[variant], command, corpus[variant])
        ran = pool.run(job)
        real = console_script(Job(job.argv, job.stdin, str(corpus[variant].parent)), tmpdir_)
        assert (real.rc, real.out, real.err) == (ran.rc, ran.out, ran.err), f"console script:\n{real}\ndriver:\n{ran}"
