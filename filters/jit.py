"""numba for ``filters.kernels`` (ours): compile once, cache beside the code, or run as Python.

``OFFNAO_JIT=0`` runs the kernels as plain Python (slow, same results: tests/test_kernels.py).
So does mutation testing: mutmut wraps each function it mutates in a trampoline, which numba
cannot compile, and mutates only undecorated functions, which is why the kernels are compiled
here by name rather than under a decorator. The compiled code is cached (numba's ``cache=True``:
beside the source, or in the user's cache directory where that is read-only), so only the
first run on a machine pays the compilation (docs/performance.md, "Third pass").
"""

from __future__ import annotations

import os
from typing import Any, Callable


def enabled(functions: dict[str, Callable[..., Any]]) -> bool:
    """Whether to compile: not switched off, not under mutation testing, nothing wrapped."""
    if os.environ.get("OFFNAO_JIT", "1") == "0" or "MUTANT_UNDER_TEST" in os.environ:
        return False
    return not any(hasattr(f, "__wrapped__") for f in functions.values())


def compile_in(namespace: dict[str, Any], names: list[str]) -> bool:
    """Replace each named function in ``namespace`` by its compiled version (lazily compiled
    at the first call, then cached). Returns whether it did."""
    functions = {n: namespace[n] for n in names}
    if not enabled(functions):
        return False
    import numba

    for n, f in functions.items():
        namespace[n] = numba.njit(cache=True, nogil=True)(f)
    return True
