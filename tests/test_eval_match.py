"""offnao eval match: the per-robot measures and their combination on hand-made rows, the
issue-12 targets at their thresholds, and one small CLI run (docs/eval.md, "match").

Every expected number below is worked out by hand from the rows (3-4-5 style offsets, so the
errors are whole numbers; percentiles by linear interpolation between closest ranks, as
numpy's default: rank = q/100 * (n - 1)).
"""

import json
import math

import numpy as np
import pytest

from offnao.cli.main import main
from offnao.eval.match import _per_robot, combine, targets

NAN = math.nan
# the columns _collect returns, with the value of a quiet tick: true ball 1 m ahead and still,
# a valid still estimate exactly on it, no detection, no filterpy output
DEFAULTS = {"t": 0.0, "tx": 1000.0, "ty": 0.0, "tv": 0.0, "valid": 1.0, "moving": 0.0, "ex": 1000.0, "ey": 0.0,
            "evx": 0.0, "evy": 0.0, "mvx": 0.0, "mvy": 0.0, "zx": NAN, "zy": NAN, "fss": 0.0, "fx": NAN, "fy": NAN,
            "p": NAN, "fvx": 0.0, "fvy": 0.0}


def _rows(ticks: list[dict], dt: float = 1 / 30) -> dict[str, np.ndarray]:
    """One robot's rows: tick i at time i * dt, DEFAULTS overridden by ticks[i]."""
    return {k: np.asarray([tk.get(k, i * dt if k == "t" else d) for i, tk in enumerate(ticks)], dtype=float)
            for k, d in DEFAULTS.items()}


def _err_tick(tv: float, raw=None, est=(0.0, 0.0), fp=None, valid: bool = True) -> dict:
    """A tick with true speed tv whose detection / estimate / filterpy output are offset from the
    true ball (1000, 0) by the given (dx, dy); raw=None: no detection, fp=None: no filterpy output."""
    tk = {"tv": tv, "valid": float(valid), "ex": 1000.0 + est[0], "ey": est[1]}
    if raw is not None:
        tk.update(zx=1000.0 + raw[0], zy=raw[1])
    if fp is not None:
        tk.update(fx=1000.0 + fp[0], fy=fp[1])
    return tk


def _stats(ticks, rmse, p50, p90, p99):
    return {"ticks": ticks, "rmse": rmse, "p50": p50, "p90": p90, "p99": p99}


def test_position_error_per_speed_class_over_two_robots():
    """Position errors only where there is a detection, split at 50 and 500 mm/s, invalid
    estimates left out of the estimate's errors; RMSE and percentiles of both robots together."""
    big = (700.0, 0.0)   # an error that must never be counted
    robot1 = [
        # still (< 50): raw 5, 10, 20, 40; estimate 1, 2, (invalid), 4; filterpy -, 6, 8, 10
        _err_tick(0.0, raw=(3, 4), est=(1, 0)),
        _err_tick(10.0, raw=(-6, 8), est=(0, -2), fp=(6, 0)),
        _err_tick(20.0, raw=(0, 20), est=big, fp=(0, 8), valid=False),
        _err_tick(49.9, raw=(40, 0), est=(4, 0), fp=(-6, -8)),
        # slow (50 to < 500): raw 30, 40, 50; estimate 3, 4, 13; filterpy 1, 1, 1
        _err_tick(50.0, raw=(30, 0), est=(3, 0), fp=(1, 0)),
        _err_tick(100.0, raw=(0, 40), est=(0, 4), fp=(0, 1)),
        # no detection: not counted in any class, whatever the estimate and filterpy say
        _err_tick(0.0, est=big, fp=big),
        _err_tick(200.0, est=big, fp=big),
        _err_tick(2000.0, est=big, fp=big),
    ]
    robot2 = [
        _err_tick(499.9, raw=(30, 40), est=(12, 5), fp=(-1, 0)),
        # fast (>= 500): raw 7, 24; estimate 10, 20; filterpy 2, 2
        _err_tick(500.0, raw=(7, 0), est=(6, 8), fp=(2, 0)),
        _err_tick(2000.0, raw=(0, -24), est=(0, 20), fp=(0, 2)),
        _err_tick(700.0, est=big, fp=big),
    ]
    parts = [_per_robot(_rows(robot1)), _per_robot(_rows(robot2))]
    assert sorted(parts[0]["errors"]["still"]["raw"]) == [5.0, 10.0, 20.0, 40.0]
    assert sorted(parts[0]["errors"]["still"]["estimate"]) == [1.0, 2.0, 4.0]
    assert sorted(parts[1]["errors"]["fast"]["estimate"]) == [10.0, 20.0]
    c = combine(parts)["classes"]
    # still raw [5, 10, 20, 40]: RMSE sqrt(2125 / 4) = 23.05; p50 rank 1.5, p90 rank 2.7, p99 rank 2.97
    assert c["still"]["raw"] == _stats(4, 23.0, 15.0, 34.0, 39.4)
    # still estimate [1, 2, 4]: RMSE sqrt(21 / 3) = 2.65; p90 rank 1.8 -> 3.6, p99 rank 1.98 -> 3.96
    assert c["still"]["estimate"] == _stats(3, 2.6, 2.0, 3.6, 4.0)
    # still filterpy [6, 8, 10]: RMSE sqrt(200 / 3) = 8.16; p90 8 + 0.8 * 2, p99 8 + 0.98 * 2 = 9.96
    assert c["still"]["filterpy"] == _stats(3, 8.2, 8.0, 9.6, 10.0)
    # slow raw [30, 40, 50]: RMSE sqrt(5000 / 3) = 40.82
    assert c["slow"]["raw"] == _stats(3, 40.8, 40.0, 48.0, 49.8)
    # slow estimate [3, 4, 13]: RMSE sqrt(194 / 3) = 8.04; p90 4 + 0.8 * 9, p99 4 + 0.98 * 9
    assert c["slow"]["estimate"] == _stats(3, 8.0, 4.0, 11.2, 12.8)
    assert c["slow"]["filterpy"] == _stats(3, 1.0, 1.0, 1.0, 1.0)
    # fast raw [7, 24]: RMSE sqrt(625 / 2) = 17.68; p50 15.5, p90 7 + 0.9 * 17, p99 7 + 0.99 * 17
    assert c["fast"]["raw"] == _stats(2, 17.7, 15.5, 22.3, 23.8)
    # fast estimate [10, 20]: RMSE sqrt(250) = 15.81
    assert c["fast"]["estimate"] == _stats(2, 15.8, 15.0, 19.0, 19.9)
    assert c["fast"]["filterpy"] == _stats(2, 2.0, 2.0, 2.0, 2.0)


def test_empty_class_has_no_statistics():
    """A class without a detected tick reports 0 ticks and no numbers (null in --json)."""
    c = combine([_per_robot(_rows([_err_tick(0.0, raw=(3, 4)), _err_tick(800.0)]))])["classes"]
    assert c["still"]["raw"] == _stats(1, 5.0, 5.0, 5.0, 5.0)
    for cls in ("slow", "fast"):
        for k in ("raw", "estimate", "filterpy"):
            assert c[cls][k] == _stats(0, None, None, None, None)


def test_mode_accuracy_and_recall():
    """'moving' iff true speed > 100; 50 and 150 are counted, 51..149 are not; recall over
    > 300; invalid ticks nowhere; the headline numbers over detected ticks, *_all_ticks over all."""
    z = {"zx": 1000.0, "zy": 0.0}   # a detection

    def tk(tv, moving, seen=True, valid=True):
        return {"tv": tv, "moving": float(moving), "valid": float(valid), **(z if seen else {})}

    ticks = [
        tk(0, 0),                   # clear, right
        tk(50, 0),                  # clear (exactly 50 from the line), still, right
        tk(50, 1, seen=False),      # clear, wrong, not seen
        tk(51, 1),                  # within the band: excluded
        tk(100, 1),                 # excluded
        tk(149, 0),                 # excluded
        tk(150, 1),                 # clear, moving, right
        tk(150, 0),                 # clear, wrong
        tk(300, 0),                 # clear, wrong; not a recall tick (not > 300)
        tk(301, 1),                 # clear, right; recall, called moving
        tk(1000, 0),                # clear, wrong; recall, missed
        tk(500, 1),                 # clear, right; recall, called moving
        tk(1000, 1, seen=False),    # clear, right, not seen; recall (all ticks), called moving
        tk(1000, 0, seen=False),    # clear, wrong, not seen; recall (all ticks), missed
        tk(1000, 1, valid=False),   # invalid: nowhere
        tk(0, 1, valid=False),      # invalid: nowhere
    ]
    d = combine([_per_robot(_rows(ticks))])
    # seen & clear: 0, 50, 150, 150, 300, 301, 1000, 500 -> 8 ticks, right at 0, 50, 150, 301, 500
    assert d["mode_ticks"] == 8
    assert d["accuracy_pct"] == 62.5
    # seen & > 300: 301 (moving), 1000 (not), 500 (moving)
    assert d["recall_pct"] == 66.67
    # all clear: the 8 above + 50 (wrong) + 1000 (right) + 1000 (wrong): 6 of 11
    assert d["accuracy_all_ticks_pct"] == 54.55
    # all > 300: 301, 1000, 500, 1000, 1000 -> moving at 301, 500 and the unseen 1000: 3 of 5
    assert d["recall_all_ticks_pct"] == 60.0


def test_mode_with_no_clear_tick_is_none():
    d = combine([_per_robot(_rows([{"tv": 100.0, "zx": 1000.0, "zy": 0.0}]))])
    assert d["accuracy_pct"] is None and d["recall_pct"] is None and d["mode_ticks"] == 0


DT = 1 / 32   # exact binary times, so the 100 ms and 1 s windows have no rounding at their edges


def _kick_rows() -> dict[str, np.ndarray]:
    """Segments of `still` ticks at 0 mm/s, then a tick at `onset_tv` and 40 ticks at 1000 mm/s;
    `events` maps a tick offset from that tick to overrides (a detection, 'moving', invalid)."""
    z = {"zx": 1000.0, "zy": 0.0}
    mv = {"moving": 1.0}
    segments = [
        # A: seen at the kick; a false 'moving' before it does not count; moving from +2 -> 62.5 ms
        (15, 1000.0, {-1: mv, 0: z, 2: mv, 3: mv}),
        # B: seen only 3 ticks (93.75 ms) after; invalid 'moving' at +2 ignored; moving at +4 -> 125 ms
        (15, 1000.0, {2: {"moving": 1.0, "valid": 0.0}, 3: z, 4: mv, 5: mv}),
        # C: only 14 ticks still before it: not a kick
        (14, 1000.0, {0: z, 1: mv}),
        # D: seen only 4 ticks (125 ms) after: unseen
        (15, 1000.0, {1: mv, 4: z}),
        # E: seen; moving only 33 ticks (1.03 s) after: missed
        (15, 1000.0, {0: z, 33: mv}),
        # F: seen; moving exactly 1 s after -> 1000 ms
        (15, 1000.0, {0: z, 32: mv}),
        # G: the speed reaches exactly 300 after the still run, then 1000: not a kick
        (15, 300.0, {0: z, 1: mv}),
        # H: seen 2 ticks (62.5 ms) *before* the kick only: nothing to see the kick with, unseen
        (15, 1000.0, {-2: z, 1: mv}),
    ]
    ticks: list[dict] = []
    for still, onset_tv, events in segments:
        seg = [{"tv": 0.0} for _ in range(still)] + [{"tv": onset_tv}] + [{"tv": 1000.0} for _ in range(40)]
        for off, over in events.items():
            seg[still + off].update(over)
        ticks += seg
    return _rows(ticks, dt=DT)


def test_kick_delay():
    """Kick onsets (> 300 after 15 ticks < 50), seen within 100 ms or unseen, delay to the first
    valid 'moving' at or after the kick within 1 s, else missed; median and p90."""
    part = _per_robot(_kick_rows())
    assert part["kicks"] == {"delays_ms": [62.5, 125.0, 1000.0], "missed": 1, "unseen": 2}
    # median of [62.5, 125, 1000] = 125; p90 rank 1.8 -> 125 + 0.8 * 875 = 825
    assert combine([part])["kicks"] == {"seen": 4, "unseen": 2, "missed": 1, "median_ms": 125.0, "p90_ms": 825.0}


def test_still_ball_velocity():
    """|v| of the output and of the moving mode over ticks still (< 50) for 15 ticks, with
    frames_since_seen <= 5 and a valid estimate; p95."""
    ticks = [{"tv": 0.0, "evx": 900.0, "mvx": 900.0} for _ in range(24)]   # 900: must not be sampled
    ticks[5]["tv"] = 49.9          # still (< 50)
    ticks[20]["tv"] = 50.0         # not still: 21-23 are still for 1-3 ticks only
    # the 15th to 20th ticks of the still run (14-19):
    quiet = {14: ((3, 4), (1, 0), 0), 15: ((6, 8), (0, 2), 3), 17: ((0, 20), (0, 4), 5), 19: ((-30, 40), (12, 0), 0)}
    for i, (v, m, fss) in quiet.items():
        ticks[i].update(evx=v[0], evy=v[1], mvx=m[0], mvy=m[1], fss=fss)
    ticks[16].update(fss=6)        # not seen in the last 5 frames
    ticks[18].update(valid=0.0)    # no estimate
    part = _per_robot(_rows(ticks))
    assert part["still_v"] == {"output": [5.0, 10.0, 20.0, 50.0], "moving_mode": [1.0, 2.0, 4.0, 12.0]}
    # p95: rank 2.85 -> output 20 + 0.85 * 30 = 45.5, moving mode 4 + 0.85 * 8 = 10.8
    assert combine([part])["still_v"] == {"samples": 4, "output_p95": 45.5, "moving_mode_p95": 10.8}


TARGET_KEYS = {"still_rmse", "still_p99", "slow_rmse", "slow_p99", "fast_rmse", "fast_p99", "accuracy", "recall",
               "kick_median", "still_v"}


def _passing() -> dict:
    """A preset result that meets every target with room to spare."""
    cls = {c: {"raw": {"rmse": 100.0, "p99": 200.0}, "estimate": {"rmse": 10.0, "p99": 100.0}, "filterpy": {}}
           for c in ("still", "slow", "fast")}
    return {"classes": cls, "accuracy_pct": 99.0, "recall_pct": 99.0, "kicks": {"median_ms": 50.0},
            "still_v": {"output_p95": 10.0}}


def _set(d: dict, path: str, v) -> dict:
    *head, last = path.split(".")
    for k in head:
        d = d[k]
    d[last] = v


# (target, where in the result, a value exactly at the threshold (met), just past it (not met))
FLIPS = [
    ("still_rmse", "classes.still.estimate.rmse", 50.0, 50.1),     # <= 0.5 x raw 100
    ("slow_rmse", "classes.slow.estimate.rmse", 80.0, 80.1),       # <= 0.8 x raw 100
    ("fast_rmse", "classes.fast.estimate.rmse", 80.0, 80.1),
    ("still_p99", "classes.still.estimate.p99", 200.0, 200.1),     # <= raw p99 200
    ("slow_p99", "classes.slow.estimate.p99", 200.0, 200.1),
    ("fast_p99", "classes.fast.estimate.p99", 200.0, 200.1),
    ("accuracy", "accuracy_pct", 97.0, 96.99),                     # >= 97 %
    ("recall", "recall_pct", 90.0, 89.99),                         # >= 90 %
    ("kick_median", "kicks.median_ms", 100.0, 100.1),              # <= 100 ms
    ("still_v", "still_v.output_p95", 60.0, 60.1),                 # <= 60 mm/s
]


@pytest.mark.parametrize("name,path,at,past", FLIPS, ids=[f[0] for f in FLIPS])
def test_each_target_flips_at_its_threshold(name, path, at, past):
    base = targets(_passing())
    assert set(base) == TARGET_KEYS and all(base.values())
    for value, met in ((at, True), (past, False), (None, False)):
        d = _passing()
        _set(d, path, value)
        got = targets(d)
        assert got[name] is met, (name, value)
        assert all(got[k] for k in TARGET_KEYS - {name}), (name, value, got)


def test_targets_need_a_raw_reference():
    """No detection in a class (raw rmse/p99 None): that class's targets are not met."""
    d = _passing()
    d["classes"]["slow"]["raw"] = {"rmse": None, "p99": None}
    got = targets(d)
    assert not got["slow_rmse"] and not got["slow_p99"]
    assert all(got[k] for k in TARGET_KEYS - {"slow_rmse", "slow_p99"})


def test_recall_split_by_situation_over_two_robots():
    """Only seen, valid ticks faster than 300 mm/s are counted, each under its situation; the
    counts of both robots add up and the missed are the ticks not called moving."""
    z = {"zx": 1000.0, "zy": 0.0}

    def tk(v, moving, seen=True, valid=True):
        return {"tv": abs(v), "fvx": v, "moving": float(moving), "valid": float(valid), **(z if seen else {})}

    # robot 1: still for 2 ticks, then kicked: ticks 2..4 are within 0.5 s of the still ticks
    kicked = [tk(0.0, 0), tk(0.0, 0), tk(1000.0, 0), tk(1000.0, 1), tk(1000.0, 1, seen=False)]
    # then unseen for 17 ticks (0.57 s since tick 3) and seen again (one tick not > 300, one invalid)
    kicked += [tk(1000.0, 1, seen=False)] * 16 + [tk(1000.0, 1), tk(900.0, 0), tk(300.0, 0), tk(1000.0, 0, valid=False)]
    # robot 2: a roll, then a bounce straight back: deflected
    bounced = [tk(800.0, 1)] * 3 + [tk(-800.0, 0), tk(-800.0, 1)]
    d = combine([_per_robot(_rows(kicked)), _per_robot(_rows(bounced))])["recall_by_situation"]
    assert d["kick"] == {"ticks": 2, "moving": 1, "missed": 1, "recall_pct": 50.0}
    # robot 1's 1000 (moving) and 900 (not) at ticks 21-22, 0.67 s after the last still tick:
    # re-acquired, not a kick
    assert d["reacquired"] == {"ticks": 2, "moving": 1, "missed": 1, "recall_pct": 50.0}
    assert d["deflected"] == {"ticks": 2, "moving": 1, "missed": 1, "recall_pct": 50.0}
    assert d["smooth"] == {"ticks": 3, "moving": 3, "missed": 0, "recall_pct": 100.0}   # robot 2's first rolls


def test_cli_match_json(capsys):
    """One small match through the CLI: one JSON object, the three presets on the same ticks,
    the raw and filterpy references, finite positive errors in every class."""
    assert main(["eval", "match", "--matches", "1", "--minutes", "0.1", "--seed", "6", "--json"]) == 0
    out = capsys.readouterr().out
    assert out.count("\n") == 1, "exactly one JSON object on stdout"
    d = json.loads(out)
    assert d["experiment"] == "match" and d["matches"] == 1 and d["minutes"] == 0.1 and d["seed"] == 6
    assert list(d["presets"]) == ["seed", "physical", "imm"]
    assert d["sim_seconds"] > 0
    phys = d["presets"]["physical"]
    for cls in ("still", "slow", "fast"):
        raw = phys["classes"][cls]["raw"]
        assert raw["ticks"] > 0, cls   # seed 6 has ticks of every class
        # the raw reference does not depend on the preset replayed
        assert all(p["classes"][cls]["raw"] == raw for p in d["presets"].values()), cls
        stats = [phys["classes"][cls]["filterpy"]] + [p["classes"][cls]["estimate"] for p in d["presets"].values()]
        for e in [raw] + stats:
            assert e["ticks"] == raw["ticks"], (cls, e)
            assert math.isfinite(e["rmse"]) and e["rmse"] > 0, (cls, e)
            assert 0 < e["p50"] <= e["p90"] <= e["p99"], (cls, e)
    for name, p in d["presets"].items():
        assert 0 <= p["accuracy_pct"] <= 100 and 0 <= p["recall_pct"] <= 100, name
        assert p["mode_ticks"] > 0 and p["kicks"]["seen"] > 0 and p["still_v"]["samples"] > 0, name
        assert set(p["targets"]) == TARGET_KEYS, name
        by = p["recall_by_situation"]
        assert list(by) == ["kick", "reacquired", "deflected", "smooth"], name
        # the split covers exactly the ticks of the recall
        seen_fast = sum(s["ticks"] for s in by.values())
        assert seen_fast > 0 and p["recall_pct"] == round(100.0 * sum(s["moving"] for s in by.values()) / seen_fast, 2)
    assert d["targets"] == {"rmse_ratio": 0.8, "still_rmse_ratio": 0.5, "accuracy_pct": 97.0, "recall_pct": 90.0,
                            "kick_median_ms": 100.0, "still_v_p95": 60.0}


BAD_ARGS = [(["--matches", "0"], "--matches"), (["--minutes", "-1"], "--minutes"), (["--minutes", "0"], "--minutes"),
            (["--minutes", "nan"], "--minutes")]


@pytest.mark.parametrize("argv,option", BAD_ARGS, ids=[" ".join(a) for a, _ in BAD_ARGS])
def test_bad_size_exits_2(capsys, argv, option):
    assert main(["eval", "match", *argv, "--json"]) == 2
    cap = capsys.readouterr()
    assert cap.out == "" and "Traceback" not in cap.err
    last = cap.err.strip().splitlines()[-1]
    assert "error" in last and option in last and repr(argv[1]) in last


@pytest.mark.parametrize("argv", [a for a, _ in BAD_ARGS[:2]], ids=[" ".join(a) for a, _ in BAD_ARGS[:2]])
def test_bad_size_is_one_line_on_stderr(capsys, argv):
    assert main(["eval", "match", *argv]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
