"""Loading a pipeline configuration: a preset, a TOML file, then KEY=VALUE overrides.

Keys are ``filters.<field>`` or ``behaviour.<field>``; a TOML file has ``[filters]`` and
``[behaviour]`` tables (and may name a ``preset`` at top level).
"""

from __future__ import annotations

import dataclasses
import tomllib
import typing
from pathlib import Path
from typing import Any, Iterable, Optional

from behaviour.config import behaviour_preset
from filters.config import filter_preset

from .errors import ConfigError
from .pipeline import PipelineConfig

PRESETS = ("physical", "seed")


def _coerce(cls, name: str, value: Any) -> Any:
    hints = typing.get_type_hints(cls)
    if name not in hints:
        known = ", ".join(sorted(f.name for f in dataclasses.fields(cls)))
        raise ConfigError(f"unknown key {name!r} (known: {known})")
    t = hints[name]
    origin = typing.get_origin(t)
    if origin is typing.Union:
        args = [a for a in typing.get_args(t) if a is not type(None)]
        if isinstance(value, str) and value.lower() in ("none", "null"):
            return None
        t = args[0] if args else t
    try:
        if t is bool:
            if isinstance(value, str):
                if value.lower() in ("1", "true", "yes", "on"):
                    return True
                if value.lower() in ("0", "false", "no", "off"):
                    return False
                raise ValueError(value)
            return bool(value)
        if t in (int, float, str):
            if t is int and isinstance(value, str):
                return int(float(value)) if float(value).is_integer() else int(value)
            return t(value)
        if typing.get_origin(t) is tuple and isinstance(value, str):
            inner = typing.get_args(t)[0]
            return tuple(inner(v) for v in value.split(","))
        return value
    except (TypeError, ValueError):
        raise ConfigError(f"bad value {value!r} for {name} (expected {getattr(t, '__name__', t)})") from None


def apply(cfg: PipelineConfig, key: str, value: Any) -> PipelineConfig:
    section, _, name = key.partition(".")
    if section not in ("filters", "behaviour") or not name:
        raise ConfigError(f"bad key {key!r}: use filters.NAME or behaviour.NAME")
    sub = getattr(cfg, section)
    new = dataclasses.replace(sub, **{name: _coerce(type(sub), name, value)})
    return dataclasses.replace(cfg, **{section: new})


def preset(name: str = "physical") -> PipelineConfig:
    if name not in PRESETS:
        raise ConfigError(f"unknown preset {name!r} (known: {', '.join(PRESETS)})")
    return PipelineConfig(filters=filter_preset(name), behaviour=behaviour_preset(name))


def parse_override(text: str) -> tuple[str, str]:
    key, eq, value = text.partition("=")
    if not eq:
        raise ConfigError(f"bad override {text!r}: use KEY=VALUE")
    return key.strip(), value.strip()


def load_config(preset_name: Optional[str] = None, toml_path: Optional[str | Path] = None,
                overrides: Iterable[str] = ()) -> PipelineConfig:
    table: dict[str, Any] = {}
    if toml_path is not None:
        try:
            table = tomllib.loads(Path(toml_path).read_text())
        except (OSError, tomllib.TOMLDecodeError) as e:
            raise ConfigError(f"{toml_path}: {e}") from None
    cfg = preset(preset_name or table.get("preset", "physical"))
    for section in ("filters", "behaviour"):
        for k, v in (table.get(section) or {}).items():
            cfg = apply(cfg, f"{section}.{k}", v)
    for text in overrides:
        cfg = apply(cfg, *parse_override(text))
    return cfg


def to_dict(cfg: PipelineConfig) -> dict[str, dict[str, Any]]:
    return {"filters": dataclasses.asdict(cfg.filters), "behaviour": dataclasses.asdict(cfg.behaviour)}
