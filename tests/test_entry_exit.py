"""offnao.entry.finish: the exit without the interpreter's teardown loses nothing.

It skips the module teardown (slow once numba has loaded), so what a normal exit would
still have done must be done before it: the exit handlers run, the standard streams are
flushed (buffered output to a pipe is complete), the exit code is kept, and a live
non-daemon thread is waited for."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

# block-buffered standard streams, as a user's shell gives a pipe (PYTHONUNBUFFERED would hide
# a missing flush)
ENV = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}


def _run(body: str) -> subprocess.CompletedProcess:
    code = "import sys\nfrom offnao.entry import finish\n" + textwrap.dedent(body)
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, env=ENV)


def test_exit_handlers_run_and_buffered_output_is_complete():
    p = _run("""
        import atexit, tempfile, os
        d = tempfile.TemporaryDirectory()          # removed by its finalizer at exit
        print(d.name, file=sys.stderr)
        atexit.register(lambda: print("handler ran"))
        sys.stdout.write("x" * 200_000)            # more than any buffer: must be flushed
        sys.stdout.write("\\nend\\n")
        finish(3)
        print("not reached")
    """)
    assert p.returncode == 3
    assert p.stdout == "x" * 200_000 + "\nend\nhandler ran\n"
    assert not os.path.exists(p.stderr.strip())


def test_a_closed_pipe_is_not_an_error():
    """Buffered output whose reader has gone (`| true`) when it is flushed: exit 0, quietly."""
    code = ("import sys, time\nfrom offnao.entry import finish\n"
            "sys.stdout.write('y' * 1000)\ntime.sleep(0.5)\nfinish(0)\n")
    p = subprocess.run(["bash", "-c", f"{sys.executable} -c \"{code}\" | true; echo ${{PIPESTATUS[0]}}"],
                       capture_output=True, text=True, timeout=60, env=ENV)
    assert p.stdout == "0\n" and p.stderr == ""


def test_a_live_thread_is_waited_for():
    p = _run("""
        import threading, time
        def late():
            time.sleep(0.5)
            print("thread finished", flush=True)
        threading.Thread(target=late).start()
        finish(0)
    """)
    assert p.returncode == 0 and p.stdout == "thread finished\n"


def test_the_console_script_keeps_its_exit_code_and_one_line():
    """`offnao` exits through finish with the command's code: 2 and one line for a user error."""
    p = subprocess.run([sys.executable, "-m", "offnao", "replay", "/nonexistent/x.mcap"], capture_output=True,
                       text=True, timeout=120)
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "cannot open" in p.stderr


def test_a_profiler_still_writes_its_profile(tmp_path):
    """`python -m cProfile -o OUT -m offnao ...` (how docs/performance.md profiles) writes OUT,
    which it does after the command returns: under a profiler the normal exit runs."""
    out = tmp_path / "p.prof"
    p = subprocess.run([sys.executable, "-m", "cProfile", "-o", str(out), "-m", "offnao", "--help"],
                       capture_output=True, text=True, timeout=120, env=ENV)
    assert p.returncode == 0 and "usage" in p.stdout
    import pstats
    assert pstats.Stats(str(out)).total_calls > 1000
