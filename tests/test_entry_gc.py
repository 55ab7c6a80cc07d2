"""The console script's garbage-collector thresholds (offnao.entry.tune_gc).

A replay allocates its records, states and arrays tick by tick, almost none in reference
cycles. At CPython's default threshold the collector ran ~410 times in a replay of the bench's
2-minute match, 10-15 % of the command (docs/performance.md, "Sixth pass"). The tests run the
real entry point in a fresh interpreter and count the collections it made; they also hold the
other side: the collector stays on, so cyclic garbage is still freed in a long replay."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from offnao.pipeline.simulate import simulate

PROBE = """
import atexit, gc, json, sys
START = 0
def report():
    s = gc.get_stats()
    print(json.dumps({"young": s[0]["collections"] - START, "enabled": gc.isenabled(),
                      "threshold": gc.get_threshold()}), file=sys.stderr)
atexit.register(report)
sys.argv = ["offnao"] + sys.argv[1:]
if sys.argv[1] == "--default-gc":          # the same command without the entry's tuning
    del sys.argv[1]
    import offnao.entry
    offnao.entry.tune_gc = lambda: None
from offnao.entry import run
START = gc.get_stats()[0]["collections"]   # the command's own, not the interpreter's start-up's
run()
"""


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    path = tmp_path_factory.mktemp("gc") / "penalty.mcap"
    simulate("penalty", seed=4, out=path, shots=2)
    return path


def _collections(*args: str) -> dict:
    p = subprocess.run([sys.executable, "-c", PROBE, *args], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    return json.loads(p.stderr.strip().splitlines()[-1])


def test_a_replay_runs_the_young_collection_rarely_and_keeps_the_collector_on(log):
    tuned = _collections("replay", str(log), "--json")
    default = _collections("--default-gc", "replay", str(log), "--json")
    assert tuned["enabled"] and default["enabled"]
    assert default["young"] > 20, default          # the log is long enough to show the difference
    assert tuned["young"] * 10 < default["young"], (tuned, default)
    assert tuned["threshold"][1:] == default["threshold"][1:]   # the older generations as CPython's


def test_the_library_leaves_a_users_interpreter_alone():
    """Importing offnao (a library user's notebook) does not touch the collector."""
    code = ("import gc; before = gc.get_threshold(); import offnao.entry, offnao.cli.main, offnao.pipeline; "
            "print(gc.get_threshold() == before and gc.isenabled())")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert p.stdout.strip() == "True", p.stderr
