"""numba for ``filters.kernels`` (ours): compile once, cache beside the code, or run as Python.

``OFFNAO_JIT=0`` runs the kernels as plain Python (slow, same results: tests/test_kernels.py).
So does mutation testing: mutmut wraps each function it mutates in a trampoline, which numba
cannot compile, and mutates only undecorated functions, which is why the kernels are compiled
here by name rather than under a decorator. The compiled code is cached (numba's ``cache=True``:
beside the source, or in the user's cache directory where that is read-only), so only the
first run on a machine pays the compilation (docs/performance.md, "Third pass").

While numba loads or compiles, LLVM calls back into Python through ctypes, and ctypes drops
an exception raised there: a SIGINT or SIGTERM whose handler raised inside such a callback
was lost, and the interrupted command went on to finish and exit 0 (found by
tests/test_exit_codes.py). ``signals_held()`` records the signals that arrive meanwhile and
hands the first one to its own handler once the work is done: Ctrl-C during a machine's first
compilation (20-30 s) takes effect when it ends.

The entry points with a signature are compiled ahead of time (``filters.aot``): a process that
finds the module built imports it without numba, about 1 s less start-up. ``OFFNAO_JIT=jit``
skips that and uses numba's JIT, which is also the fallback when the module cannot be built.
The functions without a signature (helpers a test calls) are then compiled by the JIT at
their first call.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from pathlib import Path
from typing import Any, Callable, Iterator, Optional

from filters import aot


def enabled(functions: dict[str, Callable[..., Any]]) -> bool:
    """Whether to compile: not switched off, not under mutation testing, nothing wrapped."""
    if backend() == "python" or "MUTANT_UNDER_TEST" in os.environ:
        return False
    return not any(hasattr(f, "__wrapped__") for f in functions.values())


_HELD = tuple(getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, n))


@contextlib.contextmanager
def signals_held() -> Iterator[list[int]]:
    """Python-level handlers of SIGINT, SIGTERM and SIGHUP deferred to the end of the block
    (the main thread only; elsewhere, and for ignored or default signals, nothing changes).
    Yields the list of the signals held so far."""
    got: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield got
        return
    old = {s: h for s in _HELD if callable(h := signal.getsignal(s))}
    for s in old:
        signal.signal(s, lambda signum, _frame: got.append(signum))
    try:
        yield got
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        if got:
            old[got[0]](got[0], None)


def backend() -> str:
    """What ``OFFNAO_JIT`` asks for: "python" (0), "jit" (numba's JIT only) or "aot"."""
    v = os.environ.get("OFFNAO_JIT", "1")
    return "python" if v == "0" else ("jit" if v == "jit" else "aot")


def compile_in(namespace: dict[str, Any], names: list[str],
               signatures: Optional[dict[str, tuple[str, ...]]] = None,
               returns: Optional[dict[str, Any]] = None) -> bool:
    """Replace each named function in ``namespace`` by its compiled version, in ``names``'
    order (a function must come after those it calls). Returns whether it did, and sets
    ``namespace["BACKEND"]`` ("aot", "jit" or "python") and ``namespace["UNCHECKED"]``: the
    functions with a signature, for callers that pass only arrays they made (``filters.aot``:
    the ahead-of-time ones check nothing themselves; elsewhere these are the public ones).

    A function without a signature is compiled at its first call for the types it gets. One
    in ``signatures`` (its argument types: ``"f8"`` a float, ``"roN"`` / ``"rwN"`` a C-ordered
    N-dimensional float64 array, read-only or writable; it returns an integer, or what
    ``returns`` says in the same codes) is compiled once for exactly those: ahead of time
    (``filters.aot``), or by the JIT at import. A writable array converts to a read-only
    parameter, so state arrays (read-only) and fresh ones (writable) share one compiled
    version instead of one each, which the first run on a machine would otherwise compile,
    ~9 s apiece."""
    functions = {n: namespace[n] for n in names}
    signatures = signatures or {}
    namespace["BACKEND"] = "python"
    namespace["UNCHECKED"] = {n: functions[n] for n in signatures}
    if not enabled(functions):
        return False
    sigs = {n: (tuple(a), (returns or {}).get(n, "i8")) for n, a in signatures.items()}
    with signals_held() as got:             # the entry points load (or compile) here, at import
        if sigs and backend() == "aot" and namespace.get("__file__") and _ahead_of_time(namespace, functions, sigs,
                                                                                          lambda: bool(got)):
            return True
        if got:                             # interrupted while building: the handler runs now, not
            return False                    # after 20-30 s of the JIT's compilation
        import numba

        for n, f in functions.items():
            if n in sigs:
                namespace[n] = numba.njit([aot.signature(*sigs[n])], cache=True, nogil=True)(f)
            else:
                namespace[n] = numba.njit(cache=True, nogil=True)(f)
    namespace["BACKEND"] = "jit"
    namespace["UNCHECKED"] = {n: namespace[n] for n in sigs}
    return True


def _ahead_of_time(namespace: dict[str, Any], functions: dict[str, Callable[..., Any]],
                   sigs: dict[str, tuple[tuple[str, ...], Any]], interrupted: Callable[[], bool]) -> bool:
    source = Path(namespace["__file__"])
    module = aot.find(source, sigs)
    if module is None and aot.failed_before(source, sigs) is None:
        module = aot.build(namespace, functions, sigs, source, interrupted)
    if module is None:
        return False
    helpers = {n: f for n, f in functions.items() if n not in sigs}
    for n in functions:
        namespace[n] = aot.guarded(n, getattr(module, n), sigs[n][0]) if n in sigs else _at_first_call(namespace, n, helpers)
    namespace["BACKEND"] = "aot"
    namespace["UNCHECKED"] = {n: getattr(module, n) for n in sigs}
    return True


def _at_first_call(namespace: dict[str, Any], name: str, helpers: dict[str, Callable[..., Any]]) -> Callable[..., Any]:
    """``helpers[name]``, compiled by numba's JIT when it is first called. All the helpers are
    put in their places then, since they call one another by their global names (none calls
    an entry point compiled ahead of time)."""
    f = helpers[name]

    def first(*args):
        import numba

        with signals_held():
            for n, g in helpers.items():
                if getattr(namespace[n], "__offnao_first_call__", False):
                    namespace[n] = numba.njit(cache=True, nogil=True)(g)
            return namespace[name](*args)

    first.__name__ = first.__qualname__ = name
    first.__doc__ = f.__doc__
    first.__offnao_first_call__ = True      # type: ignore[attr-defined]
    return first
