"""The ``offnao`` console script: as little as possible runs before the error handling, so
that even a Ctrl-C while Python imports offnao ends with one line, not a traceback."""

from __future__ import annotations

import gc
import sys

# The cyclic garbage collector's youngest-generation threshold for a command (ours). At
# CPython's 700 container allocations it ran ~410 times in a replay of the bench's match2 (11,073
# ticks, each allocating its records, states and numpy arrays), each pass walking the young
# objects, and its full passes walking numba's and LLVM's hundred thousand objects: 10-15 % of
# the command (docs/performance.md, "Sixth pass"; with the kernels built ahead of time numba
# is not loaded and a command holds ~27,000 objects after its imports, but the JIT fallback
# still loads it). None of it is cyclic garbage: after that
# replay with the collector off, gc.collect() found 0 unreachable objects. At 50,000 it runs a
# few times per replay; cyclic garbage, if any, waits for a young pass (50,000 net allocations)
# or, once it has survived one, for an older generation's pass: bounded, and the peak RSS did
# not change.
GC_YOUNG_THRESHOLD = 50_000


def tune_gc() -> None:
    """The collector's thresholds for one offnao command: the youngest generation's raised to
    GC_YOUNG_THRESHOLD, the older ones as CPython's. Process-wide, so only the console script
    calls it (a library user's interpreter keeps its own)."""
    _, older, oldest = gc.get_threshold()
    gc.set_threshold(GC_YOUNG_THRESHOLD, older, oldest)


def run() -> None:
    tune_gc()
    try:
        from offnao.cli.main import main
        code = main()
    except KeyboardInterrupt:
        print("offnao: interrupted", file=sys.stderr)
        code = 130
    finish(code)


def finish(code: int) -> None:
    """Exit with ``code``, skipping the interpreter's teardown when nothing else runs.

    Tearing down the modules after numba has loaded the kernels (LLVM's objects) took 0.15-0.4
    s of every command (`python -c "import filters.imm"`: 1.11-1.40 s against 0.90-1.00 s with
    the exit handlers run and os._exit, docs/performance.md, "Fourth pass"). The exit handlers
    (atexit, weakref finalizers: temporary directories) still run and the standard streams are
    flushed; every output file is closed and renamed before a command returns. The normal
    exit runs instead with a non-daemon thread alive (it waits for it) or under a profiler or
    tracer (``python -m cProfile -o OUT -m offnao ...`` writes OUT after the command returns;
    coverage)."""
    import threading
    main = threading.main_thread()
    if (sys.getprofile() is not None or sys.gettrace() is not None
            or any(t is not main and t.is_alive() and not t.daemon for t in threading.enumerate())):
        sys.exit(code)
    import atexit
    import os
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            if stream is not None:
                stream.flush()
        except (OSError, ValueError):       # a closed pipe or stream: nothing more to say
            pass
    os._exit(code if isinstance(code, int) else 1)
