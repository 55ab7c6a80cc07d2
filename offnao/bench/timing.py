"""Running a command the way a user does, and measuring it: wall time and the peak resident
memory of that one process. On Linux the peak is the child's ``VmHWM`` (/proc/PID/status),
polled while it runs: it belongs to the program the child exec'd, whereas ``ru_maxrss``
carries over the parent's size at the fork (a bench that has just written a 400 MB log
would be measured, not the replay). Elsewhere ``ru_maxrss`` from ``os.wait4``."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Run:
    wall_s: float
    peak_rss_mb: float
    stdout: str
    stderr: str
    code: int

    def json(self) -> Any:
        return json.loads(self.stdout)


def offnao(*args: Any, timeout_s: float = 3600.0) -> Run:
    """``python -m offnao ARGS`` in a fresh process (imports included: a user's cold start)."""
    cmd = [sys.executable, "-m", "offnao", *map(str, args)]
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, stdout=out, stderr=err)
        deadline = t0 + timeout_s
        hwm_kib = 0
        while True:
            hwm_kib = max(hwm_kib, _vm_hwm_kib(proc.pid))
            pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
            if pid:
                break
            if time.perf_counter() > deadline:
                proc.kill()
                os.wait4(proc.pid, 0)
                raise RuntimeError(f"bench: offnao {' '.join(cmd[3:])} took longer than {timeout_s:g} s")
            time.sleep(0.01)
        wall = time.perf_counter() - t0
        proc.returncode = os.waitstatus_to_exitcode(status)   # reaped here; keep Popen from waiting again
        out.seek(0)
        err.seek(0)
        stdout, stderr = out.read(), err.read()
    kib = 1024.0 * (1024.0 if sys.platform == "darwin" else 1.0)    # ru_maxrss: bytes on macOS, KiB on Linux
    if proc.returncode != 0:
        raise RuntimeError(f"bench: offnao {' '.join(cmd[3:])} exited {proc.returncode}: {stderr.strip()[-300:]}")
    peak = hwm_kib / 1024.0 if hwm_kib else usage.ru_maxrss / kib
    return Run(wall, peak, stdout, stderr, proc.returncode)


def _vm_hwm_kib(pid: int) -> int:
    """The process's peak resident set so far (KiB), 0 where /proc has no such field."""
    try:
        with open(f"/proc/{pid}/status", "rb") as f:
            for line in f:
                if line.startswith(b"VmHWM:"):
                    return int(line.split()[1])
    except (OSError, ValueError, IndexError):
        pass
    return 0
