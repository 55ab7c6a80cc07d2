"""``offnao bench --quick``: the smoke run a test keeps from rotting, and the pieces it is
made of (the repeated log, the target verdicts)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from mcap.reader import make_reader

from offnao.bench.corpus import repeat_log
from offnao.bench.suite import PACKAGES, TARGETS, compile_bytecode, verdicts

OFFNAO = str(Path(sys.executable).with_name("offnao"))
KEYS = ("replay_ticks_per_s", "replay_warm_ticks_per_s", "replay_goalie_only_ticks_per_s", "jobs2_speedup",
        "filterpy_pipeline_ticks_per_s", "speedup_vs_filterpy", "render_rrd_s", "render_mp4_fps",
        "sim_realtime_factor", "replay_peak_rss_mb_10min", "replay_peak_rss_mb_60min")


def test_quick_bench_writes_every_key_with_its_verdict(tmp_path):
    out = tmp_path / "deep" / "results.json"
    p = subprocess.run([OFFNAO, "bench", "--quick", "--json", "--out", str(out)],
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    res = json.loads(p.stdout)
    assert json.loads(out.read_text()) == res
    assert sorted(x.name for x in out.parent.iterdir()) == ["results.json"]      # no temporary left
    for k in KEYS:
        assert k in res, k
    for k in ("replay_ticks_per_s", "replay_warm_ticks_per_s", "render_rrd_s", "render_mp4_fps",
              "sim_realtime_factor", "replay_peak_rss_mb_10min", "replay_peak_rss_mb_60min",
              "replay_ticks_per_s_match10", "goalie_only_speedup_match10", "jobs2_speedup_match10"):
        assert isinstance(res[k], (int, float)) and res[k] > 0, (k, res[k])
    assert res["machine"]["cores"] >= 1 and res["machine"]["python"].count(".") == 2
    assert res["machine"]["kernels_compiled"] is True and res["machine"]["numba"].count(".") >= 1
    assert res["machine"]["kernels_backend"] in ("aot", "jit")
    assert res["machine"]["bytecode_compiled"] is True
    # the replay counted real ticks, and the memory of the 6x log was measured separately
    assert res["replay_ticks"] > 100 and res["logs"]["match60"]["bytes"] > 5 * res["logs"]["match10"]["bytes"]
    for k, (op, v) in TARGETS.items():
        got = res[k]
        want = None if got is None else (got >= v if op == ">=" else got <= v)
        assert res["met"][k] is want, k
    assert isinstance(res["jobs2_speedup"], float) and res["jobs2_speedup"] > 0
    micro = res["micro"]
    assert set(micro) == {"ball_model_us_per_frame", "goalie_step_us", "bag_decode_us_per_message"}
    assert all(v > 0 for group in micro.values() for v in group.values())
    assert any(k.startswith("ball_step imm") for k in micro["ball_model_us_per_frame"])


def test_verdicts_compare_in_the_target_direction():
    good = {"replay_ticks_per_s": 15_000.0, "render_rrd_s": 5.0, "jobs2_speedup": None}
    bad = {"replay_ticks_per_s": 14_999.9, "render_rrd_s": 5.01}
    assert verdicts(good)["replay_ticks_per_s"] is True and verdicts(good)["render_rrd_s"] is True
    assert verdicts(bad)["replay_ticks_per_s"] is False and verdicts(bad)["render_rrd_s"] is False
    assert verdicts(good)["jobs2_speedup"] is None


def test_a_repeated_log_holds_every_message_times_over_later_each_time(tmp_path):
    src, dst = tmp_path / "a.mcap", tmp_path / "b.mcap"
    p = subprocess.run([OFFNAO, "sim", "penalty", "--shots", "1", "--seed", "2", "--out", str(src)],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    repeat_log(src, dst, 3)

    def messages(path):
        with open(path, "rb") as f:
            r = make_reader(f)
            return [(c.topic, m.log_time, m.data) for _s, c, m in r.iter_messages(log_time_order=False)], \
                [m.name for m in r.iter_metadata()]

    a, meta_a = messages(src)
    b, meta_b = messages(dst)
    assert len(b) == 3 * len(a) and meta_b == meta_a
    span = a[-1][1] - min(t for _, t, _ in a)
    assert span > 0
    for k in range(3):
        chunk = b[k * len(a):(k + 1) * len(a)]
        assert [(t, d) for t, _, d in chunk] == [(t, d) for t, _, d in a]
        shifts = {tb - ta for (_, tb, _), (_, ta, _) in zip(chunk, a)}
        assert len(shifts) == 1 and shifts.pop() == k * (span + 33_333_334)
    p = subprocess.run([OFFNAO, "replay", str(dst), "--json"], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    one = subprocess.run([OFFNAO, "replay", str(src), "--json"], capture_output=True, text=True, timeout=300)
    assert json.loads(p.stdout)["summary"]["ticks"] == 3 * json.loads(one.stdout)["summary"]["ticks"]


def test_the_filterpy_baseline_is_the_median_of_alternating_passes_after_a_warm_up(monkeypatch):
    """``speedup_vs_filterpy``: an untimed pass of ours first (the first replay in a process
    imports and loads what the filterpy pass would find loaded), then ours and filterpy's
    in turn, median over median. The passes' durations are scripted on a fake clock."""
    import types

    import offnao.pipeline
    from offnao.bench import filterpy_pipeline, suite

    clock = [0.0]
    durations = iter([100.0, 1.0, 4.0, 2.0, 5.0, 9.0, 30.0])      # warm-up, then ours / theirs in turn
    seen = []

    def fake_replay(path, cfg):
        seen.append(filterpy_pipeline.imm.predict is filterpy_pipeline.numpy_imm_predict)
        clock[0] += next(durations)
        return iter(range(100))

    monkeypatch.setattr(offnao.pipeline, "open_replay", fake_replay)
    monkeypatch.setattr(suite, "time", types.SimpleNamespace(perf_counter=lambda: clock[0]))
    out, notes = {}, {}
    suite._in_process_figures(types.SimpleNamespace(match2="m2.mcap"), out, notes, rounds=3)
    assert seen == [False, False, True, False, True, False, True]   # which pipeline each pass ran
    assert out["pipeline_ticks_per_s"] == 50.0 and out["filterpy_pipeline_ticks_per_s"] == 20.0
    assert out["speedup_vs_filterpy"] == 2.5
    assert "3 alternating passes" in notes["speedup_vs_filterpy"]


def test_the_bench_compiles_the_packages_bytecode_first(monkeypatch):
    """So that each timed process starts as an installed copy would, not compiling offnao's
    modules from source (which every process does with PYTHONDONTWRITEBYTECODE set): one
    module of each package."""
    import importlib
    import importlib.util

    mods = [importlib.import_module(n) for n in ("offnao.cli.replay", "replay.io.reader", "filters.imm",
                                                   "behaviour.goalie", "sim2d.engine")]
    assert {m.__name__.split(".")[0] for m in mods} == set(PACKAGES)
    pycs = [Path(importlib.util.cache_from_source(m.__file__)) for m in mods]
    for pyc in pycs:
        pyc.unlink(missing_ok=True)
    monkeypatch.setattr(sys, "dont_write_bytecode", True)
    assert compile_bytecode() is True
    for pyc, m in zip(pycs, mods):
        assert pyc.is_file() and pyc.stat().st_mtime >= Path(m.__file__).stat().st_mtime, m.__name__
