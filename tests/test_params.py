"""Every step parameter is declared once: a range that refuses nonsense, and a citation
that is honest about where its number comes from (the report's section, or "(ours)")."""

from __future__ import annotations

import dataclasses
import math
import re

import pytest

from behaviour.config import BehaviourConfig, behaviour_preset
from filters.config import FilterConfig, filter_preset
from offnao.pipeline.config import load_config
from replay.core.errors import ConfigError
from replay.core.params import declaration, table

from conftest import need_shared

CONFIGS = (FilterConfig, BehaviourConfig)
LABELS = {"preset"}   # names a preset, not a knob


@pytest.mark.parametrize("cls", CONFIGS)
def test_every_field_is_declared_with_a_citation(cls):
    for f in dataclasses.fields(cls):
        if f.name in LABELS:
            continue
        p = declaration(cls, f.name)
        assert p is not None, f"{cls.__name__}.{f.name} has no param() declaration"
        assert "§" in p.cite or "(ours)" in p.cite, (f.name, p.cite)


def _numbers(text: str) -> set[float]:
    return {float(x) for x in re.findall(r"(?<![\w.§])-?\d+(?:\.\d+)?(?:e-?\d+)?", text)}


@pytest.mark.parametrize("cls", CONFIGS)
def test_a_report_citation_quotes_a_number_the_report_has(cls):
    """A cite that names a section and no '(ours)' must quote a number found in the report
    (in the same unit or the report's cm/m): no citing the report for a number it lacks."""
    report = need_shared("seed", "000_0015c6dc47b54c22.txt").read_text()
    in_report = _numbers(report)
    scaled = in_report | {v * 10 for v in in_report} | {v * 1000 for v in in_report}   # cm, m -> mm
    for key, default, _rng, cite in table(cls):
        if "(ours)" in cite or isinstance(default, (bool, str)):
            continue
        quoted = _numbers(re.sub(r"§[\d.]+", "", cite))
        assert quoted & scaled, f"{key}: cites {cite!r} but quotes no number the report contains"


@pytest.mark.parametrize("key, value", [
    ("behaviour.intercept_t_s", "-1"),             # the review's example: was accepted
    ("behaviour.intercept_t_s", "0"),
    ("behaviour.confirm_frames", "0"),
    ("filters.mode_threshold", "nan"),
    ("filters.mode_threshold", "-1"),
    ("filters.gate_reinit_frames", "-3"),
    ("filters.max_obs_distance_mm", "-5"),
    ("filters.ukf_alpha", "0"),
    ("filters.friction_per_s", "1.5"),
    ("filters.unstable_stances", "fallen,flying"),
    ("behaviour.field", "spl1999"),
    ("behaviour.intercept_frame", "sideways"),
])
def test_out_of_range_values_are_refused_naming_key_value_and_range(key, value):
    with pytest.raises(ConfigError) as e:
        load_config("physical", overrides=[f"{key}={value}"])
    text = str(e.value)
    assert key in text and "allowed" in text or "must be" in text, text


def test_boundaries_are_where_the_declaration_says():
    load_config("physical", overrides=["behaviour.intercept_t_s=0.001"])      # > 0
    load_config("physical", overrides=["filters.mode_exit_ratio=1"])         # <= 1
    with pytest.raises(ConfigError):
        load_config("physical", overrides=["filters.mode_exit_ratio=1.0001"])


@pytest.mark.parametrize("preset", ["seed", "physical"])
def test_presets_are_within_their_own_ranges(preset):
    filter_preset(preset)
    behaviour_preset(preset)     # __post_init__ validates: building them is the test
    assert math.isfinite(filter_preset(preset).mode_threshold)
