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
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from typing import Any, Callable, Iterator, Optional


def enabled(functions: dict[str, Callable[..., Any]]) -> bool:
    """Whether to compile: not switched off, not under mutation testing, nothing wrapped."""
    if os.environ.get("OFFNAO_JIT", "1") == "0" or "MUTANT_UNDER_TEST" in os.environ:
        return False
    return not any(hasattr(f, "__wrapped__") for f in functions.values())


_HELD = tuple(getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, n))


@contextlib.contextmanager
def signals_held() -> Iterator[None]:
    """Python-level handlers of SIGINT, SIGTERM and SIGHUP deferred to the end of the block
    (the main thread only; elsewhere, and for ignored or default signals, nothing changes)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    got: list[int] = []
    old = {s: h for s in _HELD if callable(h := signal.getsignal(s))}
    for s in old:
        signal.signal(s, lambda signum, _frame: got.append(signum))
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        if got:
            old[got[0]](got[0], None)


def compile_in(namespace: dict[str, Any], names: list[str],
               signatures: Optional[dict[str, tuple[str, ...]]] = None) -> bool:
    """Replace each named function in ``namespace`` by its compiled version, in ``names``'
    order (a function must come after those it calls). Returns whether it did.

    A function without a signature is compiled at its first call for the types it gets. One
    in ``signatures`` (its argument types: ``"f8"`` a float, ``"roN"`` / ``"rwN"`` a C-ordered
    N-dimensional float64 array, read-only or writable; it returns an integer) is compiled
    once, at import, for exactly those: a writable array converts to a read-only parameter,
    so state arrays (read-only) and fresh ones (writable) share one compiled version instead
    of one each, which the first run on a machine would otherwise compile, ~9 s apiece."""
    functions = {n: namespace[n] for n in names}
    if not enabled(functions):
        return False
    import numba
    from numba import types as nt

    def typ(code: str):
        if code == "f8":
            return nt.float64
        return nt.Array(nt.float64, int(code[2:]), "C", readonly=code.startswith("ro"))

    with signals_held():                    # the entry points load (or compile) here, at import
        for n, f in functions.items():
            sig = (signatures or {}).get(n)
            if sig is None:
                namespace[n] = numba.njit(cache=True, nogil=True)(f)
            else:
                namespace[n] = numba.njit([nt.int64(*map(typ, sig))], cache=True, nogil=True)(f)
    return True
