"""The kernels' entry points compiled ahead of time (ours): numba's ``pycc`` builds them into an
extension module once per machine, and every later process imports that module without
importing numba at all.

Why: importing numba and loading its cached kernels was about 1 s of every command's start-up
(import numba 0.4 s; then, at the first cached kernel, numba's whole target context, which
imports scipy.linalg, 0.6 s), more than the whole replay of a 2-minute log's ticks. The
extension module imports in about 0.01 s beside numpy (docs/performance.md, "Seventh pass").
It is numba's code for the same functions, compiled for a generic CPU of the machine's
architecture (the JIT compiles for the host's); that the results are the same bit for bit is
what tests/test_kernels.py checks, all three ways, not a consequence of that.

The module's name holds a key: the kernels' source, their signatures, this file's ``FORMAT``,
Python's version and platform, numpy's and numba's versions. A change of any of them looks for
a module of another name, so a stale one is never loaded. It is kept beside the source in
``__pycache__`` (or in the user's cache directory where that is read-only), built in a
temporary directory and renamed into place, so processes that build at once each rename a
complete file and a reader never sees half of one (there is no lock: processes that start at
once on a fresh machine each build it). When the build fails (no C compiler, a compiler
without Python's headers, no ``numba.pycc`` in a later numba), ``filters.jit`` falls back to
numba's JIT, and a marker beside the module stops later processes from trying again.

numba's ahead-of-time wrappers do not check their arguments as its dispatcher does: a float32
or non-contiguous array is read as if it were float64 and C-ordered, and can crash the process.
``guarded`` checks what the dispatcher would, for every caller; ``filters.imm`` calls the
unchecked entry points, with arrays it checked or made itself.
"""

from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import os
import platform
import shutil
import sys
import tempfile
import warnings
from pathlib import Path
from types import ModuleType
from typing import Any, Callable, Optional

import numpy as np

FORMAT = 1                       # bump when the way the module is built changes
_F8 = np.dtype(np.float64)


def c_float64(x: Any) -> bool:
    """Whether ``x`` is what the compiled code reads an array argument as: a C-contiguous
    float64 ndarray (its dimensions and shape are the caller's to check)."""
    return isinstance(x, np.ndarray) and x.dtype == _F8 and x.flags.c_contiguous


def _numba_fingerprint() -> bytes:
    """numba's version file, found without importing numba (importlib.metadata takes 0.05 s)."""
    spec = importlib.util.find_spec("numba")
    if spec is None or spec.origin is None:
        return b"no numba"
    version = Path(spec.origin).parent / "_version.py"
    try:
        return version.read_bytes()
    except OSError:
        return spec.origin.encode()


def environment_key() -> str:
    """What the module is built with: the build format, Python, the platform, numpy, numba."""
    h = hashlib.sha256()
    for part in (FORMAT, sys.version, sys.platform, platform.machine(), np.__version__):
        h.update(str(part).encode() + b"\0")
    h.update(_numba_fingerprint())
    return h.hexdigest()[:10]


def key(source: Path, signatures: dict[str, Any]) -> str:
    """The environment's key, then the source's and the signatures' (so that a newer source
    replaces only the modules of the same environment: venvs sharing a source tree keep theirs)."""
    h = hashlib.sha256(source.read_bytes())
    h.update(b"\0" + repr(sorted(signatures.items())).encode())
    return f"{environment_key()}_{h.hexdigest()[:12]}"


def directories(source: Path) -> list[Path]:
    """Where the module may be: beside the source, then the user's cache directory."""
    cache = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return [source.parent / "__pycache__", Path(cache) / "offnao" / "aot"]


def module_name(source: Path, signatures: dict[str, Any]) -> str:
    return f"_{source.stem}_aot_{key(source, signatures)}"


def filename(name: str) -> str:
    return name + importlib.machinery.EXTENSION_SUFFIXES[0]


def load(path: Path, name: str) -> Optional[ModuleType]:
    """The extension module at ``path``, or None when it is missing or cannot be loaded
    (truncated, built for another machine)."""
    if not path.is_file():
        return None
    try:
        spec = importlib.util.spec_from_file_location(name, path)
        if spec is None or spec.loader is None:
            return None
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    except (ImportError, OSError):
        return None
    return module


def find(source: Path, signatures: dict[str, Any]) -> Optional[ModuleType]:
    name = module_name(source, signatures)
    for d in directories(source):
        module = load(d / filename(name), name)
        if module is not None:
            return module
    return None


def failed_before(source: Path, signatures: dict[str, Any]) -> Optional[Path]:
    """The marker a failed build of this module left (its first line says why), if any: a
    machine that cannot build it (a C compiler without Python's headers) would otherwise
    repeat the ~20 s LLVM compilation that comes before the link at every start. Delete the
    marker to try again; a change of source or environment tries again by itself."""
    name = module_name(source, signatures)
    for d in directories(source):
        marker = d / (name + ".failed")
        if marker.is_file():
            return marker
    return None


def numba_type(code: str):
    """``"f8"`` a float, ``"i8"`` an integer, ``"roN"`` / ``"rwN"`` a C-ordered N-dimensional
    float64 array, read-only or writable; a tuple of codes, a tuple of those."""
    from numba import types as nt

    if isinstance(code, tuple):
        return nt.Tuple(tuple(numba_type(c) for c in code))
    if code == "f8":
        return nt.float64
    if code == "i8":
        return nt.int64
    return nt.Array(nt.float64, int(code[2:]), "C", readonly=code.startswith("ro"))


def signature(args: tuple[str, ...], returns: Any = "i8"):
    return numba_type(returns)(*map(numba_type, args))


def build(namespace: dict[str, Any], functions: dict[str, Callable[..., Any]],
          signatures: dict[str, tuple[tuple[str, ...], Any]], source: Path,
          interrupted: Callable[[], bool] = lambda: False) -> Optional[ModuleType]:
    """Compile the functions in ``signatures`` (name -> (argument codes, return code)) into the
    extension module, in the first directory that can take it, and load it. The functions they
    call must be in ``functions``; they are compiled into the module with them. Returns None
    when it cannot be built, and leaves a marker (``failed_before``) unless ``interrupted()``
    says a signal arrived meanwhile (Ctrl-C reaches the C compiler too, and fails the link)."""
    name = module_name(source, signatures)
    try:
        import numba
        from numba.core.errors import NumbaPendingDeprecationWarning
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NumbaPendingDeprecationWarning)   # "replacement being developed"
            from numba.pycc import CC
    except ImportError:
        return None
    saved = {n: namespace[n] for n in functions}
    try:
        # the exported functions call the others by their global names: while the module is
        # built, those names must be numba functions
        for n, f in functions.items():
            namespace[n] = numba.njit(nogil=True)(f)
        for d in directories(source):
            try:
                d.mkdir(parents=True, exist_ok=True)
                tmp = tempfile.mkdtemp(prefix=f".{name}.", dir=d)
            except OSError:
                continue
            try:
                cc = CC(name)
                cc.output_dir = tmp
                for n, (args, returns) in signatures.items():
                    cc.export(n, signature(args, returns))(functions[n])
                cc.compile()
                final = d / filename(name)
                os.replace(Path(tmp) / cc.output_file, final)
                _remove_stale(d, name, final)
            except Exception as e:     # a compiler or linker error (distutils raises its own kinds)
                _failed(d, name, e, interrupted())
                return None
            finally:
                shutil.rmtree(tmp, ignore_errors=True)
            return load(final, name)
        return None
    finally:
        namespace.update(saved)


def _failed(directory: Path, name: str, error: BaseException, interrupted: bool) -> None:
    """After a failed build: pycc's own build directory (it removes it only on success), and
    the marker, unless a signal may have caused the failure."""
    for leftover in Path(tempfile.gettempdir()).glob(f"pycc-build-{name}-*"):
        shutil.rmtree(leftover, ignore_errors=True)
    if interrupted:
        return
    why = " ".join(f"{type(error).__name__}: {error}".split())[:500]
    try:
        (directory / (name + ".failed")).write_text(why + "\n")
    except OSError:
        pass


def _remove_stale(directory: Path, name: str, keep: Path) -> None:
    """The modules (and failure markers) of earlier sources built in the same environment: the
    name up to the source's key is the same (a process still running one keeps its mapping;
    where the system refuses, e.g. a DLL in use, it stays)."""
    for old in directory.glob(name[:name.rindex("_") + 1] + "*"):
        if old != keep and old.is_file():
            try:
                old.unlink()
            except OSError:
                pass


def guarded(name: str, raw: Callable[..., Any], args: tuple[str, ...]) -> Callable[..., Any]:
    """``raw`` (an ahead-of-time entry point) behind the checks numba's dispatcher makes: each
    array a C-contiguous float64 ndarray of its dimensions, writable where it is written, each
    float a number. A TypeError names the argument otherwise."""
    arrays = tuple((i, int(c[2:]), c.startswith("rw")) for i, c in enumerate(args) if c != "f8")
    numbers = tuple(i for i, c in enumerate(args) if c == "f8")
    count = len(args)

    def call(*a):
        if len(a) != count:
            raise TypeError(f"{name}() takes {count} arguments ({len(a)} given)")
        for i, ndim, written in arrays:
            x = a[i]
            if not (c_float64(x) and x.ndim == ndim and (x.flags.writeable or not written)):
                kind = "writable " if written else ""
                raise TypeError(f"{name}: argument {i + 1} must be a {kind}C-contiguous float64 array of "
                                f"{ndim} dimensions, not {_describe(x)}")
        for i in numbers:
            if isinstance(a[i], bool) or not isinstance(a[i], (int, float, np.integer, np.floating)):
                raise TypeError(f"{name}: argument {i + 1} must be a number, not {type(a[i]).__name__}")
        return raw(*a)

    call.__name__ = call.__qualname__ = name
    call.__doc__ = f"{name}, compiled ahead of time (filters.aot), its arguments checked."
    call.unchecked = raw            # type: ignore[attr-defined]
    return call


def _describe(x: Any) -> str:
    if isinstance(x, np.ndarray):
        order = "C-contiguous" if x.flags.c_contiguous else "not C-contiguous"
        return f"a {x.dtype} array of shape {x.shape}, {order}{'' if x.flags.writeable else ', read-only'}"
    return type(x).__name__
