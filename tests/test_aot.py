"""filters.aot: the kernels' entry points compiled ahead of time, so that a command starts
without numba (docs/performance.md, "Seventh pass"). What is checked: a real replay in a fresh
interpreter never imports numba; the module is keyed by its source, built atomically, and a
stale or corrupt one is never loaded; the entry points refuse, with a TypeError, the arguments
that would crash the unchecked ahead-of-time wrappers; a failed build falls back to the JIT."""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
import subprocess
import sys
import tempfile
import types
from pathlib import Path

import numpy as np
import pytest

from filters import aot, imm, jit, kernels
from filters.config import filter_preset
from offnao.pipeline.simulate import simulate

ROOT = Path(__file__).resolve().parents[1]
HAVE_CC = shutil.which("cc") is not None
COMPILING = jit.backend() == "aot" and "MUTANT_UNDER_TEST" not in os.environ

PROBE = """
import atexit, json, sys
atexit.register(lambda: print(json.dumps({"numba": "numba" in sys.modules, "llvmlite": "llvmlite" in sys.modules,
                                           "backend": sys.modules["filters.kernels"].BACKEND}), file=sys.stderr))
sys.argv = ["offnao"] + sys.argv[1:]
from offnao.entry import run
run()
"""

SOURCE = '''
def _square(x):
    return x * x


def entry(a, b, out):
    out[0] = _square(a[0]) + b
    out[1] = a.shape[0]
    return 7
'''
SIGS = {"entry": (("ro1", "f8", "rw1"), "i8")}


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    path = tmp_path_factory.mktemp("aot") / "penalty.mcap"
    simulate("penalty", seed=4, out=path, shots=2)
    return path


@pytest.mark.skipif(not (COMPILING and HAVE_CC), reason="OFFNAO_JIT is not the default, or no C compiler")
def test_a_replay_in_a_fresh_interpreter_never_imports_numba(log):
    env = {k: v for k, v in os.environ.items() if k != "OFFNAO_JIT"}
    p = subprocess.run([sys.executable, "-c", PROBE, "replay", str(log), "--json"], capture_output=True,
                       text=True, timeout=600, cwd=ROOT, env=env)
    assert p.returncode == 0, p.stderr[-2000:]
    assert json.loads(p.stdout)["summary"]["ticks"] > 100
    seen = json.loads(p.stderr.strip().splitlines()[-1])
    assert seen == {"numba": False, "llvmlite": False, "backend": "aot"}


def _module(tmp_path: Path, text: str = SOURCE):
    src = tmp_path / "tiny_kernels.py"
    src.write_text(text)
    spec = importlib.util.spec_from_file_location("tiny_kernels", src)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return src, vars(mod)


@pytest.mark.skipif(not HAVE_CC or "MUTANT_UNDER_TEST" in os.environ,
                    reason="no C compiler to build with, or mutation testing (two builds, ~16 s, per mutant)")
def test_build_is_keyed_by_the_source_leaves_no_temporary_and_replaces_the_stale_module(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    src, ns = _module(tmp_path)
    functions = {n: ns[n] for n in ("_square", "entry")}
    assert aot.find(src, SIGS) is None
    built = aot.build(ns, functions, SIGS, src)
    assert built is not None
    assert ns["_square"] is functions["_square"] and ns["entry"] is functions["entry"]   # put back
    out = np.zeros(2)
    assert built.entry(np.array([3.0, 1.0, 1.0]), 0.5, out) == 7 and out.tolist() == [9.5, 3.0]
    cache = tmp_path / "__pycache__"
    name = aot.module_name(src, SIGS)
    first = aot.filename(name)
    assert sorted(p.name for p in cache.iterdir()) == [first]          # no temporary directory left
    assert aot.find(src, SIGS) is not None                              # found again, by its key

    src.write_text(SOURCE.replace("+ b", "- b"))                        # another source: another key
    assert aot.module_name(src, SIGS) != name
    assert aot.find(src, SIGS) is None
    _, ns2 = _module(tmp_path, SOURCE.replace("+ b", "- b"))
    again = aot.build(ns2, {n: ns2[n] for n in ("_square", "entry")}, SIGS, src)
    again.entry(np.array([3.0]), 0.5, out)
    assert out.tolist() == [8.5, 1.0]
    assert sorted(p.name for p in cache.iterdir()) == [aot.filename(aot.module_name(src, SIGS))]   # stale gone


@pytest.mark.skipif(not HAVE_CC or "MUTANT_UNDER_TEST" in os.environ,
                    reason="no C compiler to build with, or mutation testing (a build, ~8 s, per mutant)")
def test_where_the_source_directory_cannot_take_it_the_module_goes_to_the_next(tmp_path, monkeypatch):
    """A read-only install: the first directory cannot be created (here a file stands in its
    way, which stops root too), so the module is built into, and found in, the user cache."""
    src, ns = _module(tmp_path)
    (tmp_path / "blocked").write_text("a file, not a directory")
    places = [tmp_path / "blocked" / "__pycache__", tmp_path / "cache"]
    monkeypatch.setattr(aot, "directories", lambda source: places)
    built = aot.build(ns, {n: ns[n] for n in ("_square", "entry")}, SIGS, src)
    assert built is not None
    assert [p.name for p in places[1].iterdir()] == [aot.filename(aot.module_name(src, SIGS))]
    assert aot.find(src, SIGS) is not None


def test_a_failed_build_leaves_a_marker_and_is_not_repeated(tmp_path, monkeypatch):
    """A C compiler without Python's headers fails at the link, after the whole LLVM
    compilation: the marker stops every later start from repeating it; a failure while a
    signal was held (Ctrl-C reaches the compiler too) leaves none."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")                                 # pycc's "pending deprecation"
        from numba.pycc import CC

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    monkeypatch.delenv("OFFNAO_JIT", raising=False)
    monkeypatch.delenv("MUTANT_UNDER_TEST", raising=False)
    src, ns = _module(tmp_path)
    functions = {n: ns[n] for n in ("_square", "entry")}

    def no_headers(self):
        os.makedirs(os.path.join(tempfile.gettempdir(), f"pycc-build-{self._basename}-x"), exist_ok=True)
        raise RuntimeError("fatal error: Python.h: No such file or directory")

    monkeypatch.setattr(CC, "compile", no_headers)
    assert aot.build(ns, functions, SIGS, src, interrupted=lambda: True) is None
    assert aot.failed_before(src, SIGS) is None                        # interrupted: no verdict
    assert aot.build(ns, functions, SIGS, src) is None
    marker = aot.failed_before(src, SIGS)
    assert marker is not None and "Python.h" in marker.read_text()
    name = aot.module_name(src, SIGS)
    assert not list(Path(tempfile.gettempdir()).glob(f"pycc-build-{name}-*"))   # pycc's build directory too
    built = []
    monkeypatch.setattr(aot, "build", lambda *a: built.append(1))
    assert jit.compile_in(ns, ["_square", "entry"], {"entry": SIGS["entry"][0]}) is True
    assert ns["BACKEND"] == "jit" and built == []                      # the JIT, without trying again


def test_a_newer_source_removes_only_the_modules_of_its_own_environment(tmp_path):
    src, _ = _module(tmp_path)
    cache = tmp_path / "__pycache__"
    cache.mkdir()
    name = aot.module_name(src, SIGS)
    env, _, _ = name.rpartition("_")
    ours_old = cache / aot.filename(env + "_0123456789ab")
    marker_old = cache / (env + "_0123456789ab.failed")
    other_env = cache / aot.filename("_tiny_kernels_aot_ffffffffff_0123456789ab")
    keep = cache / aot.filename(name)
    for p in (ours_old, marker_old, other_env, keep):
        p.write_bytes(b"x")
    aot._remove_stale(cache, name, keep)
    assert sorted(p.name for p in cache.iterdir()) == sorted([other_env.name, keep.name])


def test_a_corrupt_or_foreign_module_file_is_not_loaded(tmp_path):
    src, _ = _module(tmp_path)
    cache = tmp_path / "__pycache__"
    cache.mkdir()
    name = aot.module_name(src, SIGS)
    (cache / aot.filename(name)).write_bytes(b"\x7fELF truncated")
    assert aot.load(cache / aot.filename(name), name) is None
    assert aot.find(src, SIGS) is None


def test_the_key_follows_the_signatures_and_the_source(tmp_path):
    src, _ = _module(tmp_path)
    k = aot.key(src, SIGS)
    assert aot.key(src, SIGS) == k
    assert aot.key(src, {"entry": (("ro1", "f8", "ro1"), "i8")}) != k
    src.write_text(SOURCE + "\n# a comment\n")
    assert aot.key(src, SIGS) != k


def test_a_failed_build_falls_back_to_the_jit(tmp_path, monkeypatch):
    monkeypatch.delenv("OFFNAO_JIT", raising=False)
    monkeypatch.delenv("MUTANT_UNDER_TEST", raising=False)
    src, ns = _module(tmp_path)
    monkeypatch.setattr(aot, "find", lambda *a: None)
    monkeypatch.setattr(aot, "build", lambda *a: None)
    assert jit.compile_in(ns, ["_square", "entry"], {"entry": SIGS["entry"][0]}) is True
    assert ns["BACKEND"] == "jit" and ns["UNCHECKED"]["entry"] is ns["entry"]
    out = np.zeros(2)
    assert ns["entry"](np.array([2.0]), 1.0, out) == 7 and out.tolist() == [5.0, 1.0]
    assert ns["entry"].py_func is not None


def test_the_guard_refuses_what_the_unchecked_wrapper_would_misread():
    calls = []

    def raw(*a):
        calls.append(a)
        return 3

    g = aot.guarded("f", raw, ("ro2", "f8", "rw1"))
    ok = (np.zeros((2, 4)), 1.0, np.zeros(3))
    assert g(*ok) == 3 and len(calls) == 1
    assert g(np.zeros((2, 4)), 2, np.zeros(3)) == 3                      # an int is a number
    ro = np.zeros(3)
    ro.flags.writeable = False
    bad = [
        ((np.zeros((2, 4), dtype=np.float32), 1.0, np.zeros(3)), "float32"),
        ((np.zeros((4, 4))[:, ::2], 1.0, np.zeros(3)), "not C-contiguous"),
        ((np.zeros(8), 1.0, np.zeros(3)), "2 dimensions"),
        ((np.zeros((2, 4)), 1.0, ro), "writable"),
        ((np.zeros((2, 4)), "1", np.zeros(3)), "a number, not str"),
        ((np.zeros((2, 4)), True, np.zeros(3)), "a number, not bool"),
        (([[0.0] * 4] * 2, 1.0, np.zeros(3)), "not list"),
        ((np.zeros((2, 4)), 1.0), "takes 3 arguments"),
    ]
    for args, why in bad:
        with pytest.raises(TypeError, match=why):
            g(*args)
    assert len(calls) == 2                                              # none of them reached it
    ro2 = np.zeros((2, 4))
    ro2.flags.writeable = False
    assert g(ro2, 1.0, np.zeros(3)) == 3                                 # read-only where only read


@pytest.mark.skipif(kernels.BACKEND == "python", reason="the plain Python kernels take any array")
def test_the_public_entry_points_refuse_a_float32_array_instead_of_crashing():
    X, P = np.zeros((2, 4)), np.tile(np.eye(4), (2, 1, 1))
    outs = (np.empty((2, 4)), np.empty((2, 4, 4)), np.empty(4))
    assert kernels.imm_update(X, P, np.ones(2), np.eye(2), *outs) == 0
    with pytest.raises(TypeError):
        kernels.imm_update(X.astype(np.float32), P, np.ones(2), np.eye(2), *outs)
    with pytest.raises(TypeError):
        kernels.mix(X, P[:, ::2], np.array([0.5, 0.5]), np.eye(2))


def test_imm_checks_the_arrays_it_hands_the_unchecked_kernels():
    cfg = filter_preset("imm")
    X, P = np.zeros((2, 4)), np.tile(np.eye(4), (2, 1, 1)) * 100.0
    Xn, Pn, fits, rep = imm.update(X, P, np.array([10.0, 0.0]), np.eye(2) * 50.0)
    assert fits[0][0] == pytest.approx(100.0 / 150.0) and rep == 0
    z0, R0 = np.array([10.0, 0.0]), np.eye(2)
    for args, named in (((X, P, np.array([10.0, 0.0, 0.0]), R0), r"z float64 \(3,\), R float64 \(2, 2\)"),
                        ((X, P, z0, np.eye(2, dtype=np.float32)), r"R float32 \(2, 2\)$"),
                        ((X, P, np.array([10, 0]), R0), r"z int64 \(2,\)"),
                        ((X.astype(np.float32), P, z0, R0), r": X float32 \(2, 4\), P float64 \(2, 4, 4\), z")):
        with pytest.raises(TypeError, match="^imm.update takes C-contiguous float64 arrays .*" + named):
            imm.update(*args)
    Pi = imm._transitions(1 / 30, cfg, 0.0)
    tick = types.SimpleNamespace(dt=1 / 30, unstable=False, dodo=None, dhead=None)
    assert imm.predict(X, P, (0.5, 0.5), Pi, tick, cfg)[4] is True
    for mu, dodo, dhead, named in ((0.5, None, None, r"mu float64 \(\)"),
                                   ((0.5, 0.5), (1.0, 2.0), None, r"odometry float64 \(2,\)"),
                                   ((0.5, 0.5), None, ((0.1, 0.2),), r"head float64 \(1, 2\)"),
                                   (("a", 0.5), None, (0.1, 0.2),
                                    r"mu object \(2,\), odometry NoneType , head float64 \(2,\), dt"),
                                   ((0.5, 0.5), (1.0, [2.0], 3.0), None,
                                    r"odometry object \(3,\), head NoneType , dt float64 \(\)$"),
                                   # a string, a set or a dict of two unpacks into two values: none is read as numbers
                                   ("12", None, None, r"mu float64 \(\), "), ({0.5, 0.25}, None, None, r"mu object \(\), "),
                                   ({0.5: 1.0, 0.25: 2.0}, None, None, r"mu object \(\), "),
                                   ((0.5, 0.5), "123", None, r"odometry float64 \(\), "),
                                   ((np.array([0.5]), np.array([0.5])), None, None, r"mu float64 \(2, 1\), ")):
        t = types.SimpleNamespace(dt=1 / 30, unstable=False, dodo=dodo, dhead=dhead)
        with pytest.raises(TypeError, match=r"^imm.predict takes .*" + named):
            imm.predict(X, P, mu, Pi, t, cfg)
    # numbers that are not plain floats in tuples are read as arrays: the same prediction
    want = imm.predict(X, P, (0.75, 0.25), Pi, types.SimpleNamespace(dt=0.25, unstable=False, dodo=(10.0, 0.0, 0.0),
                                                                     dhead=(0.0, 0.1)), cfg)
    for mu, dodo, dhead, dt in (([0.75, 0.25], [10, 0, 0], [0, 0.1], 0.25), (np.array([0.75, 0.25]), (10, 0.0, 0.0),
                                                                             np.array([0.0, 0.1]), np.float64(0.25))):
        got = imm.predict(X, P, mu, Pi, types.SimpleNamespace(dt=dt, unstable=False, dodo=dodo, dhead=dhead), cfg)
        assert all(np.array_equal(a, b) for a, b in zip(got[:3], want[:3])) and got[3:] == want[3:]
    none = types.SimpleNamespace(dt=0.25, unstable=False, dodo=None, dhead=None)
    got = imm.predict(X, P, [0.75, 0.25], Pi, none, cfg)                  # a list and no motions: the array way
    assert np.array_equal(got[2], imm.predict(X, P, (0.75, 0.25), Pi, none, cfg)[2])
    with pytest.raises(TypeError, match=r"dt object \(\)$"):
        imm.predict(X, P, (0.5, 0.5), Pi, types.SimpleNamespace(dt="x", unstable=False, dodo=None, dhead=None), cfg)
    with pytest.raises(TypeError, match=r"^imm.predict takes .*: X float64 \(2, 4\), P float64 \(4, 4\), Pi float64"):
        imm.predict(X, np.asfortranarray(P[0]), (0.5, 0.5), Pi, None, cfg)
    with pytest.raises(TypeError, match=r"imm.predict .* Pi float64 \(2, 2\)$"):
        imm.predict(X, P, (0.5, 0.5), Pi.T, None, cfg)                 # a transposed view


def test_imm_predict_takes_tuples_of_floats_without_arrays(monkeypatch):
    """What the step gives (tuples of plain floats, or None for no motion) goes to the kernel
    as it is: the array way (``imm._numbers``, ~10 us) is only for anything else."""
    cfg = filter_preset("imm")
    X, P = np.zeros((2, 4)), np.tile(np.eye(4), (2, 1, 1)) * 100.0
    Pi = imm._transitions(1 / 30, cfg, 0.0)
    want = [imm.predict(X, P, (0.75, 0.25), Pi, types.SimpleNamespace(dt=0.25, unstable=False, dodo=o, dhead=h), cfg)
            for o, h in ((None, None), ((10.0, 0.0, 0.0), (0.0, 0.1)))]

    def refuse(*_a):
        raise AssertionError("predict took the array way")
    monkeypatch.setattr(imm, "_numbers", refuse)
    for (o, h), w in zip(((None, None), ((10.0, 0.0, 0.0), (0.0, 0.1))), want):
        got = imm.predict(X, P, (0.75, 0.25), Pi, types.SimpleNamespace(dt=0.25, unstable=False, dodo=o, dhead=h), cfg)
        assert np.array_equal(got[2], w[2]) and np.array_equal(got[0], w[0])
    with pytest.raises(AssertionError, match="array way"):
        imm.predict(X, P, [0.75, 0.25], Pi, types.SimpleNamespace(dt=0.25, unstable=False, dodo=None, dhead=None), cfg)


def test_offnao_jit_chooses_the_backend(monkeypatch):
    for value, want in ((None, "aot"), ("1", "aot"), ("", "aot"), ("jit", "jit"), ("0", "python")):
        if value is None:
            monkeypatch.delenv("OFFNAO_JIT", raising=False)
        else:
            monkeypatch.setenv("OFFNAO_JIT", value)
        assert jit.backend() == want, value


def test_the_module_is_looked_for_beside_the_source_then_in_the_user_cache(monkeypatch, tmp_path):
    src = tmp_path / "pkg" / "kern.py"
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert aot.directories(src) == [tmp_path / "pkg" / "__pycache__", tmp_path / "xdg" / "offnao" / "aot"]
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert aot.directories(src)[1] == tmp_path / "home" / ".cache" / "offnao" / "aot"


def test_the_key_holds_numbas_version_without_importing_it():
    from importlib.metadata import version

    code = ("import sys, json; from filters import aot; fp = aot._numba_fingerprint(); "
            "print(json.dumps([fp.decode(), 'numba' in sys.modules]))")
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OFFNAO_JIT": "0"}
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=ROOT, env=env)
    fp, imported = json.loads(p.stdout)
    assert version("numba") in fp and imported is False


def test_signature_codes_become_numba_types():
    from numba import types as nt

    assert aot.numba_type("f8") == nt.float64 and aot.numba_type("i8") == nt.int64
    ro = aot.numba_type("ro3")
    assert (ro.ndim, ro.layout, ro.mutable, ro.dtype) == (3, "C", False, nt.float64)
    rw = aot.numba_type("rw1")
    assert (rw.ndim, rw.mutable) == (1, True)
    t = aot.numba_type(("rw2", "f8"))
    assert isinstance(t, nt.BaseTuple) and tuple(t) == (aot.numba_type("rw2"), nt.float64)
    sig = aot.signature(("ro2", "f8"), ("rw1", "i8"))
    assert sig.args == (aot.numba_type("ro2"), nt.float64) and sig.return_type == aot.numba_type(("rw1", "i8"))
    assert aot.signature(("f8",)).return_type == nt.int64


def test_a_signal_during_the_build_is_handled_at_once_not_after_the_jit(tmp_path, monkeypatch):
    """Ctrl-C while the module builds: the build fails (the compiler got the signal too), and
    the handler runs when the loading ends, without 20-30 s of JIT compilation first."""
    import signal

    class Stop(Exception):
        pass

    def stop(signum, _frame):
        raise Stop(signum)

    monkeypatch.delenv("OFFNAO_JIT", raising=False)
    monkeypatch.delenv("MUTANT_UNDER_TEST", raising=False)
    src, ns = _module(tmp_path)
    original = ns["entry"]

    def interrupted_build(namespace, functions, sigs, source, interrupted):
        os.kill(os.getpid(), signal.SIGTERM)
        assert interrupted() is True                                    # held, and seen by the build
        return None

    monkeypatch.setattr(aot, "find", lambda *a: None)
    monkeypatch.setattr(aot, "failed_before", lambda *a: None)
    monkeypatch.setattr(aot, "build", interrupted_build)
    before = signal.signal(signal.SIGTERM, stop)
    try:
        with pytest.raises(Stop):
            jit.compile_in(ns, ["_square", "entry"], {"entry": SIGS["entry"][0]})
    finally:
        signal.signal(signal.SIGTERM, before)
    assert ns["BACKEND"] == "python" and ns["entry"] is original      # no JIT compilation ran
