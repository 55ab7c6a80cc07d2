"""Live Rerun viewers: the native viewer (--spawn) and the web viewer bound to 127.0.0.1
(--serve). Recordings to files are rrd.py's; both share sink.py's RerunSink."""

from __future__ import annotations

import atexit
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.parse
from pathlib import Path
from typing import Any, Iterable, Optional

import rerun as rr

from offnao.sinks.rerun.blueprint import default_blueprint
from offnao.sinks.rerun.sink import RrdSummary, make_sink, peek_robots
from replay.core.field import SPL2011, FieldGeometry


class StreamHandle(str):
    """What `stream` returns: the URL to open (the web viewer page when serving, else the
    gRPC URL), as a str, carrying the recording, the render summary and the `rerun`
    server process, if any. Keep it referenced while viewing; `close()` stops what
    `stream` started (also done at interpreter exit)."""

    recording: rr.RecordingStream
    summary: RrdSummary
    grpc_url: Optional[str]
    process: Optional[subprocess.Popen]

    def __new__(cls, url: str, recording, summary, grpc_url=None, process=None):
        self = super().__new__(cls, url)
        self.recording, self.summary, self.grpc_url, self.process = recording, summary, grpc_url, process
        return self

    @property
    def url(self) -> str:
        return str(self)

    def close(self) -> None:
        try:
            self.recording.flush()
            self.recording.disconnect()
        finally:
            _stop(self.process)


def _stop(proc: Optional[subprocess.Popen]) -> None:
    """Stop a process `serve_process` started, with its children (the `rerun` entry point
    is a Python wrapper around the real binary): it runs in its own process group."""
    if proc is None or proc.poll() is not None:
        return
    for sig in (signal.SIGTERM, signal.SIGKILL):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(timeout=5)
            return
        except subprocess.TimeoutExpired:
            continue


def _rerun_exe() -> str:
    """The rerun binary itself (rerun_cli's), else the `rerun` entry point."""
    try:
        import rerun_cli
        exe = Path(rerun_cli.__file__).parent / "rerun"
        if exe.exists():
            return str(exe)
    except ImportError:
        pass
    here = Path(sys.executable).parent / "rerun"
    return str(here) if here.exists() else (shutil.which("rerun") or "rerun")


def _wait_port(host: str, port: int, timeout: float) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        with socket.socket() as s:
            s.settimeout(0.2)
            if s.connect_ex((host, port)) == 0:
                return True
        time.sleep(0.05)
    return False


def _port_free(host: str, port: int) -> bool:
    """Whether nothing listens on host:port (a listener there makes bind fail even with
    SO_REUSEADDR; sockets left in TIME_WAIT do not)."""
    with socket.socket() as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((host, port))
        except OSError:
            return False
        return True


def _any_free_port(host: str) -> int:
    with socket.socket() as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def spawn_problem() -> str:
    """Why a native viewer cannot be spawned here ("" if it can): on Linux without a display
    it never comes up, and the recording would wait for it for good."""
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return ("--spawn needs a display (neither DISPLAY nor WAYLAND_DISPLAY is set); "
                "use --serve for the web viewer or --rrd for a file")
    return ""


def serve_process(bind: str = "127.0.0.1", grpc_port: Optional[int] = 9876, web_port: int = 9090,
                  timeout: float = 15.0) -> tuple[subprocess.Popen, str, str]:
    """Start `rerun --serve-web --bind BIND`: a gRPC proxy and the web viewer, both bound
    to BIND (the in-process rr.serve_web_viewer of 0.41 always binds 0.0.0.0). Returns the
    process, the gRPC URL to log to and the browser URL. `grpc_port=None`: 9876, or a free
    port when 9876 is taken. A taken port is an error up front: waiting for the port to
    answer would otherwise succeed against whatever already listens there (another viewer
    would receive the recording while our server exits unnoticed)."""
    if grpc_port is None:   # 9876 (Rerun's default) unless it is taken, or is the web viewer's port
        grpc_port = 9876 if web_port != 9876 and _port_free(bind, 9876) else _any_free_port(bind)
    if grpc_port == web_port:
        raise RuntimeError(f"cannot serve: the web viewer and the gRPC proxy cannot share port {web_port}")
    for what, port in (("web viewer", web_port), ("gRPC", grpc_port)):
        if not _port_free(bind, port):
            raise RuntimeError(f"cannot serve: {bind}:{port} ({what} port) is already in use")
    proc = subprocess.Popen(
        [_rerun_exe(), "--serve-web", "--bind", bind, "--port", str(grpc_port),
         "--web-viewer-port", str(web_port)],
        stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        start_new_session=True)
    ok = _wait_port(bind, grpc_port, timeout) and _wait_port(bind, web_port, timeout)
    if not ok or proc.poll() is not None:
        _stop(proc)
        raise RuntimeError(f"rerun --serve-web did not start on {bind}:{grpc_port}/{web_port}")
    atexit.register(_stop, proc)
    grpc_url = f"rerun+http://{bind}:{grpc_port}/proxy"
    url = f"http://{bind}:{web_port}/?url={urllib.parse.quote(grpc_url, safe='')}"
    return proc, grpc_url, url


def stream(results: Iterable[Any], *, spawn: bool = False, serve: bool = False,
           field: FieldGeometry = SPL2011, application_id: str = "offnao",
           recording_name: Optional[str] = None, robots: Optional[Iterable[int]] = None,
           threshold: Optional[float] = None, config: Any = None, bind: str = "127.0.0.1",
           grpc_port: Optional[int] = None, web_port: Optional[int] = None, port: Optional[int] = None,
           connect: Optional[str] = None, flush_every: int = 512, whatif: bool = False,
           scenario: Optional[str] = None, follow: Optional[int] = None) -> StreamHandle:
    """Send `results` to a live viewer as they come (flushing every `flush_every` ticks).

    spawn: start the native viewer (needs a display) and stream to it.
    serve: start a web viewer and gRPC proxy bound to `bind` (127.0.0.1 by default); the
           returned handle's `url` is the page to open. Keep the process alive while
           viewing; `handle.close()` stops it.
    connect: stream to an existing viewer/proxy at this rerun+http:// URL instead.
    port: the web viewer's HTTP port when serving (default 9090), else the native
          viewer's gRPC port (default `grpc_port`). `web_port` overrides it for serving.
    grpc_port: the gRPC port (default 9876; when serving, a free one if 9876 is taken).
    whatif, scenario, follow: as for write_rrd. The layout is sent first (whole field) and
    again when the data is in (the field view's start, camera tabs).
    Returns the URL (a str, see StreamHandle).
    """
    if web_port is None:
        web_port = port if (serve and port is not None) else 9090
    if port is not None and not serve:
        grpc_port = port
    if grpc_port is None and not serve:
        grpc_port = 9876
    robot_list, roles, results = peek_robots(results, robots)
    bp = default_blueprint(robot_list, field=field, roles=roles, whatif=whatif)
    rec = rr.RecordingStream(application_id)
    proc = url = grpc_url = None
    if serve:
        proc, grpc_url, url = serve_process(bind, grpc_port, web_port)
        rec.connect_grpc(grpc_url, default_blueprint=bp)
        if spawn:  # a native viewer on the same proxy
            subprocess.Popen([_rerun_exe(), grpc_url], stdin=subprocess.DEVNULL,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    elif spawn:
        why = spawn_problem()
        if why:
            raise RuntimeError(why)
        rec.spawn(port=grpc_port, default_blueprint=bp)
        grpc_url = f"rerun+http://127.0.0.1:{grpc_port}/proxy"
    elif connect:
        grpc_url = connect
        rec.connect_grpc(connect, default_blueprint=bp)
    else:
        raise ValueError("stream: pass spawn=True, serve=True or connect=URL (or use write_rrd)")
    if recording_name:
        rec.send_recording_name(str(recording_name))
    rec.send_blueprint(bp, make_active=True, make_default=True)
    sink = make_sink(rec, results, field, robots, threshold, config, flush_every, whatif)
    summary = sink.finish()
    bounds = sink.field_view(scenario, follow)
    rec.send_blueprint(default_blueprint(robot_list, field=field, roles=roles, cameras=sink.cameras,
                                         bounds=bounds, whatif=whatif), make_active=True, make_default=True)
    rec.flush()
    return StreamHandle(url or grpc_url or "", rec, summary, grpc_url=grpc_url, process=proc)
