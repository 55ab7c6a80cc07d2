"""Property tests for the configs (issue 13, section 4): every parameter a user can set
(``--set filters.NAME=V``, ``--set behaviour.NAME=V``, a ``[filters]``/``[behaviour]`` table of
``--config FILE.toml``) given NaN, +-inf, 0, negative, huge values and the values at and just
past its declared bounds is either

* refused with a ConfigError (exit 2 on the command line) whose one line names the key, the
  value and the allowed range, or
* accepted, and then a replay of a small simulated log finishes with finite, sane outputs:
  the ball estimate and both modes finite, every covariance (the reported one and each
  mode's) finite, symmetric and positive semi-definite, every goalie decision one the goalie can make.

The parameter x value grid is built from the config classes' fields (so a new parameter is
covered without editing this file); the replay runs over the first TICKS ticks only.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import os
import re
import subprocess
import sys
import warnings
from pathlib import Path
from typing import Any, Optional

import numpy as np
import pytest

from behaviour.config import BehaviourConfig
from filters.config import FilterConfig
from offnao.pipeline import open_replay
from offnao.pipeline.config import SECTIONS, load_config
from replay.core.errors import ConfigError
from replay.core.params import declaration

ROOT = Path(__file__).resolve().parents[1]
OFFNAO = str(Path(sys.executable).with_name("offnao"))
TICKS = 100          # the tiny log's kick-off (set, playing), shot, dive and the ball rolling out (ticks 0-90)
TIMEOUT = 120

SETTABLE = {"filters": FilterConfig, "behaviour": BehaviourConfig}
LABELS = {"preset"}   # names the preset a config started from: chosen with --preset, not a knob

# the brief's hostile values, as a user types them
HOSTILE = ("nan", "inf", "-inf", "0", "-1", "1e308")
HOSTILE_INT = HOSTILE + (str(2 ** 63), "-3")
NOT_BOOL = ("2", "-1", "nan", "1e308", "maybe", "")
TRUE_WORDS = ("1", "true", "yes", "on")
FALSE_WORDS = ("0", "false", "no", "off")

# what a decision may say (docs/behaviour.md, "state" and "action"; "penalised" is emitted by
# behaviour/goalie.py for a robot the GameController penalised, which the docs' table omits)
STATES = {"find_ball", "track_ball", "patrol", "localise", "defend", "attack", "reposition", "penalty", "penalised"}
ACTIONS = {"stand", "walk", "sit", "tall", "squat", "dive_left", "dive_right", "kick_forward", "kick_side", "none"}
HEAD_MODES = {"track", "scan", "localise_scan", "fixed"}
CAMERAS = {"top", "bottom"}

# the behaviour config's checks between two fields (behaviour/config.py __post_init__): lo <= hi
PAIRS = (("region_centre_deg", "region_side_deg"), ("camera_near_mm", "camera_far_mm"),
         ("kick_x_min_mm", "kick_x_max_mm"))

# values the declarations allow that the replay cannot survive (reported defects)
CRASHES = {
    ("filters.ukf_alpha", "5e-324"): "alpha^2 (n + kappa) rounds to 0 in filters/ukf.py merwe_weights: ValueError",
    ("filters.max_dt_s", "5e-324"): "head speed = dhead / dt overflows in filters/models.py: non-finite covariance",
    ("filters.imm_clutter_per_m2", "5e-324"): "math.log(imm_clutter_per_m2 * 1e-6) = log(0) in filters/imm.py",
}


# ------------------------------------------------------------------ the grid
@dataclasses.dataclass(frozen=True)
class Case:
    key: str
    text: str
    kind: str                       # bool, int, float, str
    must_refuse: bool = False       # outside the declared range: a refusal is the only right answer
    xfail: Optional[str] = None

    @property
    def section(self) -> str:
        return self.key.split(".", 1)[0]

    @property
    def name(self) -> str:
        return self.key.split(".", 1)[1]


def _kind(default: Any) -> str:
    if isinstance(default, bool):
        return "bool"
    return {int: "int", float: "float", str: "str"}.get(type(default), "other")


def _fmt(kind: str, v: float) -> str:
    return str(int(v)) if kind == "int" else repr(float(v))


def _edges(kind: str, rng) -> list[tuple[str, bool]]:
    """(value, must be refused) at each declared bound: a closed bound and the nearest value
    past it, an open bound and the nearest value inside it."""
    out = []
    step_in = {"ge": 1, "gt": 1, "le": -1, "lt": -1}
    for attr in ("ge", "gt", "le", "lt"):
        b = getattr(rng, attr)
        if b is None:
            continue
        d = step_in[attr]
        if kind == "int":
            inside, outside = (b, b - d) if attr in ("ge", "le") else (b + d, b)
        else:
            nxt = math.nextafter(float(b), d * math.inf)
            prv = math.nextafter(float(b), -d * math.inf)
            inside, outside = (b, prv) if attr in ("ge", "le") else (nxt, b)
        out += [(_fmt(kind, inside), False), (_fmt(kind, outside), True)]
    return out


def _violates_pair(name: str, value: float) -> bool:
    """Whether NAME=VALUE breaks one of PAIRS against the other field's default."""
    defaults = {f.name: f.default for f in dataclasses.fields(BehaviourConfig)}
    for lo, hi in PAIRS:
        if name == lo and value > defaults[hi]:
            return True
        if name == hi and value < defaults[lo]:
            return True
    return False


def _xfail(key: str, kind: str, text: str) -> Optional[str]:
    if (key, text) in CRASHES:
        return "defect: accepted but the replay fails: " + CRASHES[(key, text)]
    section, name = key.split(".", 1)
    if kind == "int" and text in ("nan", "inf", "-inf"):
        return ("defect: offnao/pipeline/config.py _coerce says \"bad value 'nan' for NAME (expected int)\": "
                "neither the section nor the allowed range")
    if kind == "bool" and text.lower() not in TRUE_WORDS + FALSE_WORDS:
        return ("defect: offnao/pipeline/config.py _coerce says \"bad value '2' for NAME (expected bool)\": "
                "the key without its section")
    if section == "behaviour" and kind in ("int", "float"):
        try:
            v = float(text)
        except ValueError:
            return None
        declared = declaration(BehaviourConfig, name)
        if math.isfinite(v) and (declared is None or declared.range.check(v)) and _violates_pair(name, v):
            return ("defect: behaviour/config.py __post_init__'s cross-field checks raise ValueError "
                    "\"A must not exceed B\" (wrapped as 'behaviour: ...'): neither value is named")
    return None


def build_cases() -> list[Case]:
    cases: list[Case] = []
    for section, cls in SETTABLE.items():
        for f in dataclasses.fields(cls):
            if f.name in LABELS:
                continue
            key, kind = f"{section}.{f.name}", _kind(f.default)
            p = declaration(cls, f.name)
            grid: list[tuple[str, bool]]
            if kind == "bool":
                grid = [(t, True) for t in NOT_BOOL] + [("false" if f.default else "true", False)]
            elif kind == "int":
                grid = [(t, False) for t in HOSTILE_INT]
            elif kind == "float":
                grid = [(t, False) for t in HOSTILE]
            else:
                grid = [(t, False) for t in HOSTILE + ("x", "")]
                if p is not None:
                    items = p.range.choices or p.range.subset or ()
                    grid += [(c, False) for c in items if c != f.default]
            if p is not None and kind in ("int", "float"):
                grid += _edges(kind, p.range)
            merged: dict[str, tuple[str, bool]] = {}     # one case per value: "0" and "0.0" are one
            for text, refuse in grid:
                same = _same_value(kind, text)
                first, was = merged.get(same, (text, False))
                merged[same] = (first, was or refuse)
            cases += [Case(key, text, kind, refuse, _xfail(key, kind, text)) for text, refuse in merged.values()]
    return cases


def _same_value(kind: str, text: str) -> str:
    if kind in ("int", "float"):
        try:
            v = float(text)
        except ValueError:
            return text
        return repr(v) if math.isfinite(v) else text
    return text


CASES = build_cases()


def _params(cases):
    return [pytest.param(c, id=f"{c.key}={c.text}",
                         marks=[pytest.mark.defect(reason=c.xfail)] if c.xfail else [])
            for c in cases]


# ------------------------------------------------------------------ the log and the checks
@pytest.fixture(scope="module")
def tiny_log(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("props") / "tiny.mcap"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    p = subprocess.run([OFFNAO, "sim", "penalty", "--shots", "1", "--seed", "3", "--out", str(out)],
                       capture_output=True, text=True, timeout=TIMEOUT, env=env)
    assert p.returncode == 0 and out.exists(), p.stderr
    return out


def _value_spellings(case: Case) -> set[str]:
    out = {case.text, repr(case.text)}
    try:
        v = float(case.text)
    except ValueError:
        return out
    out |= {repr(v), f"{v:g}", str(v)}
    if math.isfinite(v) and v.is_integer():
        out.add(str(int(v)))
    return out


def message_problems(case: Case, msg: str) -> list[str]:
    """What a refusal's message fails to say (the key, the value, the allowed range)."""
    problems = []
    if "\n" in msg.strip():
        problems.append("more than one line")
    pair = next((p for p in PAIRS if case.name in p), None)
    if case.key not in msg and not (case.section in msg and case.name in msg):
        problems.append(f"the key {case.key!r} is not named")
    if not any(s in msg for s in _value_spellings(case)):
        problems.append(f"the value {case.text!r} is not named")
    p = declaration(SETTABLE[case.section], case.name)
    if case.kind == "bool":
        if not ("bool" in msg or ("true" in msg and "false" in msg)):
            problems.append("does not say it must be true or false")
    elif p is not None and (p.range.choices or p.range.subset):
        missing = [c for c in (p.range.choices or p.range.subset) if c not in msg]
        if missing:
            problems.append(f"the allowed values {missing} are not named")
    elif p is not None:
        bounds = [f"{b:g}" for b in (p.range.ge, p.range.gt, p.range.le, p.range.lt) if b is not None]
        other = [x for x in (pair or ()) if x != case.name]
        if not all(b in msg for b in bounds) and not (other and other[0] in msg):
            problems.append(f"the allowed range ({', '.join(bounds)}) is not named")
    return problems


def _finite(*xs) -> bool:
    return all(x is None or math.isfinite(x) for x in xs)


def _matrix_problem(name: str, m, n: int) -> Optional[str]:
    a = np.asarray(m, dtype=float)
    if a.shape != (n, n):
        return f"{name} has shape {a.shape}, not {(n, n)}"
    if not np.all(np.isfinite(a)):
        return f"{name} is not finite: {a.tolist()}"
    scale = max(1.0, float(np.max(np.abs(a))))
    if np.max(np.abs(a - a.T)) > 1e-9 * scale:
        return f"{name} is not symmetric: {a.tolist()}"
    low = float(np.min(np.linalg.eigvalsh((a + a.T) / 2)))
    if low < -1e-9 * scale:
        return f"{name} is not positive semi-definite (eigenvalue {low:g}): {a.tolist()}"
    return None


def result_problems(results) -> list[str]:
    """What is wrong with a replay's outputs (empty: finite and sane)."""
    out: list[str] = []
    for res in results:
        where = f"robot {res.robot} frame {res.frame}"
        b = res.outputs.ball
        if not _finite(b.weight, b.x_mm, b.y_mm, b.vx_mm_s, b.vy_mm_s, b.field_x_mm, b.field_y_mm, b.mode_probability):
            out.append(f"{where}: ball estimate not finite: {b}")
        if b.mode not in ("moving", "stationary"):
            out.append(f"{where}: ball mode {b.mode!r}")
        if b.mode_probability is not None and not 0.0 <= b.mode_probability <= 1.0:
            out.append(f"{where}: P(moving) = {b.mode_probability}")
        if len(b.moving.x) != 4 or len(b.stationary.x) != 2 or not _finite(*b.moving.x, *b.stationary.x):
            out.append(f"{where}: mode states {b.moving.x} {b.stationary.x}")
        # the reported covariance: the chosen mode's (4x4 when the dual model says moving) or the
        # IMM's combined position (2x2)
        mats = (("cov", b.cov, 4 if len(b.cov) == 4 else 2), ("moving.cov", b.moving.cov, 4),
                ("stationary.cov", b.stationary.cov, 2))
        for name, m, n in mats:
            p = _matrix_problem(name, m, n)
            if p:
                out.append(f"{where}: {p}")
        if b.frames_since_seen < 0:
            out.append(f"{where}: frames_since_seen {b.frames_since_seen}")
        t = res.outputs.team_ball
        if not _finite(t.x_mm, t.y_mm, t.var_mm2) or t.var_mm2 < 0:
            out.append(f"{where}: team ball {t}")
        d = res.outputs.decision
        if d is None:
            out.append(f"{where}: the goalie made no decision")
            continue
        if d.state not in STATES or d.action not in ACTIONS:
            out.append(f"{where}: decision state {d.state!r} action {d.action!r}")
        if d.head.mode not in HEAD_MODES or d.head.camera not in CAMERAS or not _finite(d.head.yaw_rad, d.head.pitch_rad):
            out.append(f"{where}: head command {d.head}")
        if d.walk is not None and not _finite(d.walk.forward_mm, d.walk.left_mm, d.walk.turn_rad):
            out.append(f"{where}: walk command {d.walk}")
        if not _finite(d.target_x_mm, d.target_y_mm, d.target_theta_rad, d.rel_intercept_y_mm,
                       d.field_intercept_x_mm, d.field_intercept_y_mm):
            out.append(f"{where}: decision targets {d}")
        if d.confirm_frames < 0 or not isinstance(d.reason, str) or not d.reason:
            out.append(f"{where}: confirm {d.confirm_frames} reason {d.reason!r}")
    return out


# the dual-mode model's own parameters (filters/ball.py; the IMM has its imm_* ones)
DUAL_ONLY = {"mode_threshold", "mode_exit_ratio", "mode_min_dwell_s", "unseen_hold", "hold_unconfirmed",
             "lost_reinit_frames", "lost_reinit_var_mm2", "reinit_velocity"}


def presets_for(case: Case) -> tuple[Optional[str], ...]:
    """The presets a replay runs with: a ball-model parameter under the IMM (the default) and
    the dual-mode model (physical); each model's own parameters under that model only."""
    if case.section != "filters" or case.name == "model":
        return (None,)
    if case.name.startswith("imm_"):
        return ("imm",)
    if case.name in DUAL_ONLY:
        return ("physical",)
    return ("imm", "physical")


FP_WARNINGS = ("overflow", "invalid value", "divide by zero", "underflow")


def replay_problems(log: Path, case: Case) -> list[str]:
    problems = []
    for preset in presets_for(case):
        cfg = load_config(preset, overrides=[f"{case.key}={case.text}"])
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            results = list(itertools.islice(open_replay(log, cfg), TICKS))
        if len(results) != TICKS:
            problems.append(f"preset {preset}: {len(results)} ticks replayed, not {TICKS}")
        problems += [f"preset {preset}: {p}" for p in result_problems(results)[:3]]
        fp = sorted({str(w.message) for w in caught if any(s in str(w.message) for s in FP_WARNINGS)})
        if fp:
            problems.append(f"preset {preset}: floating-point warnings {fp}")
    return problems


# ------------------------------------------------------------------ the property
@pytest.mark.parametrize("case", _params(CASES))
def test_a_value_is_refused_with_one_clear_line_or_replays_sanely(case, tiny_log):
    try:
        cfg = load_config(None, overrides=[f"{case.key}={case.text}"])
    except ConfigError as e:
        problems = message_problems(case, str(e))
        assert not problems, f"{case.key}={case.text!r} refused with {str(e)!r}: " + "; ".join(problems)
        return
    assert not case.must_refuse, f"{case.key}={case.text!r} is outside its declared range but was accepted"
    value = getattr(getattr(cfg, case.section), case.name)
    if case.kind in ("int", "float"):
        assert isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value), \
            f"{case.key}={case.text!r} accepted as {value!r}"
    if case.kind == "bool":
        assert isinstance(value, bool)
    try:
        problems = replay_problems(tiny_log, case)
    except Exception as e:          # the command line would say "internal error" (exit 3)
        pytest.fail(f"{case.key}={case.text!r} accepted, then the replay raised {type(e).__name__}: {e}")
    assert not problems, f"{case.key}={case.text!r} accepted, then: " + "; ".join(problems)


def test_the_grid_covers_every_key_the_loader_accepts():
    """The grid is built from the config classes; the loader's own list of keys (its message
    for an unknown one) and its sections must be exactly those, or a settable key is untested."""
    assert set(SECTIONS) == set(SETTABLE)
    for section in SETTABLE:
        with pytest.raises(ConfigError) as e:
            load_config(None, overrides=[f"{section}.no_such_key=1"])
        m = re.search(r"known: ([^)]*)\)", str(e.value))
        assert m, str(e.value)
        assert set(m.group(1).split(", ")) == {c.name for c in CASES if c.section == section}
    assert len({c.key for c in CASES}) >= 100 and len(CASES) >= 700


@pytest.mark.parametrize("key, text", [
    ("behaviour.intercept_t_s", "-1"),
    ("filters.mode_threshold", "nan"),
    ("filters.gate_reinit_frames", "-3"),
    ("filters.max_obs_distance_mm", "-5"),
    ("behaviour.intercept_t_s", "0"),
    ("filters.max_obs_distance_mm", "0"),
    ("filters.mode_threshold", "inf"),
    ("filters.gate_reinit_frames", "0"),
])
def test_the_issues_examples_are_refused(key, text):
    """The values the issue found silently accepted (section 4)."""
    with pytest.raises(ConfigError) as e:
        load_config(None, overrides=[f"{key}={text}"])
    assert key in str(e.value) and text in str(e.value), str(e.value)


# names whose unit makes a negative value meaningless (docs: units are mm, mm/s, s, frames, ...)
_MAGNITUDE_SUFFIXES = ("_frames", "_s", "_mm2", "_mm2_s", "_mm2_s2", "_mm2_s3", "_per_s", "_per_m2", "_mm_s",
                       "_mm_s2", "_frac", "_gain", "_chi2", "_distance_mm", "_sd_mm", "_margin_mm", "_width_mm",
                       "_reach_mm", "_sigma_mm", "_var_mm2")
MAGNITUDES = sorted(c.key for c in CASES if c.text == "-1" and c.kind in ("int", "float")
                    and c.name.endswith(_MAGNITUDE_SUFFIXES))


@pytest.mark.parametrize("key", MAGNITUDES)
def test_a_negative_duration_count_variance_or_distance_is_refused(key):
    """An oracle independent of the declarations: a time, a frame count, a variance, a rate or
    a distance below zero is nonsense, whatever range the declaration states."""
    with pytest.raises(ConfigError):
        load_config(None, overrides=[f"{key}=-1"])


def test_only_the_settable_sections_are_settable():
    """sim2d's world model is not a pipeline parameter: a key for it (or a bare name) is refused
    naming the key, never ignored."""
    for key in ("sim2d.ball.deceleration_mm_s2", "skill.kick_angle_deg", "mode_threshold", "filters.", "filters.nope"):
        with pytest.raises(ConfigError) as e:
            load_config(None, overrides=[f"{key}=1"])
        assert key.split(".")[-1] in str(e.value) or key in str(e.value), str(e.value)


# ------------------------------------------------------------------ the command line
def _run(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    env.pop("OFFNAO_DEBUG", None)
    return subprocess.run([OFFNAO, *args], capture_output=True, text=True, timeout=TIMEOUT, cwd=cwd, env=env)


def _one_clean_line(p: subprocess.CompletedProcess) -> str:
    err = p.stderr.strip()
    assert "Traceback" not in p.stderr and "internal error" not in p.stderr, p.stderr
    assert err and "\n" not in err, f"not one line: {p.stderr!r}"
    return err


@pytest.mark.parametrize("setting", ["filters.mode_threshold=nan", "behaviour.intercept_t_s=-1",
                                     "filters.gate_reinit_frames=-3"])
def test_set_a_bad_value_exits_2_with_one_line_before_replaying(setting, tiny_log):
    p = _run(["replay", str(tiny_log), "--set", setting], tiny_log.parent)
    assert p.returncode == 2, (p.returncode, p.stderr)
    line = _one_clean_line(p)
    assert setting.split("=")[0] in line and "replayed" not in p.stdout, line


CLI_CRASHES = {
    "filters.ukf_alpha=5e-324": "exit 3, internal error: ValueError: alpha^2 (n + kappa) must be positive",
    "filters.imm_clutter_per_m2=5e-324": "exit 3, internal error: ValueError: math domain error",
    "filters.max_dt_s=1e-300": "exit 3, internal error: OverflowError in filters/models.py polar_cov3",
    "filters.max_dt_s=5e-324": "exit 0 but numpy's multi-line RuntimeWarnings (invalid value) on stderr",
}


@pytest.mark.parametrize("setting", [
    pytest.param(s, marks=pytest.mark.defect(reason="defect: " + why)) for s, why in CLI_CRASHES.items()]
    + ["filters.ukf_alpha=10", "behaviour.intercept_t_s=60"])
def test_set_an_accepted_value_replays_with_nothing_but_warning_lines(setting, tiny_log):
    p = _run(["replay", str(tiny_log), "--set", setting], tiny_log.parent)
    assert p.returncode in (0, 2), (p.returncode, p.stderr)
    if p.returncode == 2:
        _one_clean_line(p)
    else:
        assert "replayed" in p.stdout, p.stdout
        stray = [line for line in p.stderr.splitlines() if not line.startswith("offnao: warning: ")]
        assert not stray, p.stderr


TOML_CASES = {"filters-nan": ("filters", "mode_threshold = nan"),
              "filters-negative-int": ("filters", "gate_reinit_frames = -3"),
              "filters-inf-int": ("filters", "lost_reinit_frames = inf"),
              "behaviour-negative": ("behaviour", "intercept_t_s = -1.0")}


@pytest.fixture(scope="module")
def toml_runs(tiny_log):
    out = {}
    for name, (section, line) in TOML_CASES.items():
        path = tiny_log.parent / f"bad-{name}.toml"
        path.write_text(f'preset = "physical"\n\n[{section}]\n{line}\n')
        out[name] = (path, _run(["replay", str(tiny_log), "--config", path.name], tiny_log.parent))
    return out


@pytest.mark.parametrize("name", list(TOML_CASES))
def test_toml_bad_value_exits_2_with_one_line_naming_the_key(name, toml_runs):
    path, p = toml_runs[name]
    assert p.returncode == 2, (p.returncode, p.stderr)
    line = _one_clean_line(p)
    assert TOML_CASES[name][1].split(" =")[0] in line, line


@pytest.mark.defect(reason="defect: offnao/pipeline/config.py load_config applies the TOML tables "
                   "through apply_all like --set: the message names neither the file nor its [section]")
@pytest.mark.parametrize("name", list(TOML_CASES))
def test_toml_bad_value_names_the_file_and_the_section(name, toml_runs):
    path, p = toml_runs[name]
    line = p.stderr.strip()
    assert path.name in line and TOML_CASES[name][0] in line, line
