"""Configuration: presets, TOML files and KEY=VALUE overrides, validated as a whole."""

from __future__ import annotations

import pytest

from offnao.pipeline.config import load_config, preset
from replay.core.errors import ConfigError


def test_presets_differ_where_the_report_does():
    seed, phys = preset("seed"), preset("physical")
    assert seed.filters.mode_threshold == 3.5e-3
    assert phys.filters.mode_threshold != seed.filters.mode_threshold
    with pytest.raises(ConfigError, match="unknown preset"):
        preset("nope")


def test_overrides_are_typed_and_later_ones_win():
    cfg = load_config(overrides=["filters.mode_threshold=8", "filters.mode_threshold=9",
                                 "behaviour.confirm_frames=5", "filters.head_compensation=false"])
    assert cfg.filters.mode_threshold == 9.0
    assert cfg.behaviour.confirm_frames == 5 and isinstance(cfg.behaviour.confirm_frames, int)
    assert cfg.filters.head_compensation is False


def test_overrides_consistent_only_together_are_accepted():
    cfg = load_config(overrides=["behaviour.camera_near_mm=1500", "behaviour.camera_far_mm=2000"])
    assert (cfg.behaviour.camera_near_mm, cfg.behaviour.camera_far_mm) == (1500.0, 2000.0)


@pytest.mark.parametrize("text, match", [
    ("behaviour.confirm_frames=2.7", r"behaviour.confirm_frames = 2.7: must be a whole number \(>= 1"),
    ("behaviour.intercept_frame=bogus", "intercept_frame"),
    ("behaviour.dive_distance_mm=nan", "finite"),
    ("filters.no_such_key=3", "unknown key 'no_such_key'"),
    ("filters.preset=seed", "--preset"),
    ("nonsense", "KEY=VALUE"),
    ("other.x=1", "filters.NAME or behaviour.NAME"),
])
def test_bad_overrides_are_config_errors(text, match):
    with pytest.raises(ConfigError, match=match):
        load_config(overrides=[text])


def test_toml_tables_and_overrides(tmp_path):
    p = tmp_path / "c.toml"
    p.write_text('preset = "seed"\n[filters]\nmode_threshold = 8\n[behaviour]\nconfirm_frames = 3\n')
    cfg = load_config(toml_path=p, overrides=["behaviour.confirm_frames=4"])
    assert cfg.filters.mode_threshold == 8.0 and cfg.behaviour.confirm_frames == 4
    assert cfg.behaviour.dive_distance_mm == preset("seed").behaviour.dive_distance_mm


@pytest.mark.parametrize("text, match", [
    ("[filter]\nmode_threshold = 8\n", "unknown top-level keys"),
    ("mode_threshold = 8\n", "unknown top-level keys"),
    ("filters = 3\n", "must be a table"),
    ("[filters]\nmode_threshold = true\n", r"bad.toml \[filters\]: filters.mode_threshold = True: must be a number"),
    ("[behaviour]\nconfirm_frames = 2.5\n", r"bad.toml \[behaviour\]: behaviour.confirm_frames = 2.5: must be a whole number"),
    ("[filters\n", "not valid TOML"),
])
def test_bad_toml_is_a_config_error(tmp_path, text, match):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(ConfigError, match=match):
        load_config(toml_path=p)


def test_missing_toml_names_the_file_once(tmp_path):
    with pytest.raises(ConfigError) as e:
        load_config(toml_path=tmp_path / "none.toml")
    assert str(e.value).count("none.toml") == 1 and "cannot read" in str(e.value)
