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
from offnao.errors import printable
from offnao.pipeline.step import PipelineConfig
from replay.core.errors import ConfigError
from replay.core.params import table as param_table

PRESETS = ("physical", "seed", "imm")
# the default, by measurement: `offnao eval match` (docs/filters.md, "Which preset is the default")
DEFAULT_PRESET = "imm"


SECTIONS = ("filters", "behaviour")
_LABELS = ("preset",)  # fields that name a preset: choose it with --preset instead


_KINDS = {bool: "true or false", int: "a whole number", float: "a number", str: "a string"}


def _coerce(cls, section: str, name: str, value: Any) -> Any:
    """VALUE (a CLI string or a TOML value) as the type of ``cls``'s field ``name``."""
    hints = typing.get_type_hints(cls)
    if name not in hints or name in _LABELS:
        known = ", ".join(sorted(f.name for f in dataclasses.fields(cls) if f.name not in _LABELS))
        hint = " (choose a preset with --preset)" if name in _LABELS else ""
        raise ConfigError(f"unknown key {name!r} in {section}{hint} (known: {known})")
    t = hints[name]
    if typing.get_origin(t) is typing.Union:
        args = [a for a in typing.get_args(t) if a is not type(None)]
        if value is None or (isinstance(value, str) and value.lower() in ("none", "null")):
            return None
        t = args[0] if args else t
    allowed = {k: rng for k, _d, rng, _c in param_table(cls)}.get(name)
    kind = _KINDS.get(t, getattr(t, "__name__", str(t)))
    bad = ConfigError(f"{section}.{name} = {printable(value, 60)!s}: must be {kind}"
                      + (f" ({allowed})" if allowed else ""))
    if t is bool:
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.lower() in ("1", "true", "yes", "on"):
            return True
        if isinstance(value, str) and value.lower() in ("0", "false", "no", "off"):
            return False
        raise bad
    if isinstance(value, bool):  # TOML true for a number is a mistake, not 1
        raise bad
    try:
        if t is int:
            f = float(value)
            if not f.is_integer() or abs(f) >= 2.0 ** 63:     # 1e308 is not a frame count
                raise ValueError
            return int(f)
        if t is float:
            return float(value)
        if t is str:
            if not isinstance(value, str):
                raise ValueError
            return value
        if typing.get_origin(t) is tuple and isinstance(value, str):
            inner = typing.get_args(t)[0]
            return tuple(inner(v) for v in value.split(",") if v)
        return value
    except (TypeError, ValueError, OverflowError):
        raise bad from None


def _split(key: str) -> tuple[str, str]:
    section, _, name = key.partition(".")
    if section not in SECTIONS or not name:
        raise ConfigError(f"bad key {key!r}: use filters.NAME or behaviour.NAME")
    return section, name


def apply_all(cfg: PipelineConfig, items: Iterable[tuple[str, Any]],
              origins: Optional[dict[str, str]] = None) -> PipelineConfig:
    """Apply KEY=VALUE pairs; each section is rebuilt (and validated) once, with all its
    changes, so overrides that are only consistent together are accepted. ``origins`` says
    where a key came from (a TOML file and section), for the error message."""
    origins = origins or {}

    def where(keys: Iterable[str], text: str) -> str:
        for k in keys:
            if k in origins and k in text:
                return f"{origins[k]}: {text}"
        return text

    changes: dict[str, dict[str, Any]] = {s: {} for s in SECTIONS}
    for key, value in items:
        section, name = _split(key)
        try:
            changes[section][name] = _coerce(type(getattr(cfg, section)), section, name, value)
        except ConfigError as e:
            raise ConfigError(where([key], str(e))) from None
    for section, fields in changes.items():
        if not fields:
            continue
        keys = [f"{section}.{n}" for n in fields]
        try:
            new = dataclasses.replace(getattr(cfg, section), **fields)
        except ConfigError as e:           # names the key, the value and the allowed range
            raise ConfigError(where(keys, str(e))) from None
        except (TypeError, ValueError) as e:
            text = str(e) if str(e).startswith(f"{section}.") else f"{section}: {e}"
            raise ConfigError(where(keys, text)) from None
        cfg = dataclasses.replace(cfg, **{section: new})
    return cfg


def apply(cfg: PipelineConfig, key: str, value: Any) -> PipelineConfig:
    return apply_all(cfg, [(key, value)])


def preset(name: str = DEFAULT_PRESET) -> PipelineConfig:
    if name not in PRESETS:
        raise ConfigError(f"unknown preset {name!r} (known: {', '.join(PRESETS)})")
    # the imm preset changes the ball model only: its goalie is the physical one
    return PipelineConfig(filters=filter_preset(name), behaviour=behaviour_preset("physical" if name == "imm" else name))


def parse_override(text: str) -> tuple[str, str]:
    key, eq, value = text.partition("=")
    if not eq:
        raise ConfigError(f"bad override {text!r}: use KEY=VALUE")
    return key.strip(), value.strip()


def _read_toml(path: str | Path) -> dict[str, Any]:
    try:
        table = tomllib.loads(Path(path).read_text())
    except OSError as e:
        raise ConfigError(f"{path}: cannot read ({e.strerror or e})") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise ConfigError(f"{path}: not valid TOML ({e})") from None
    extra = sorted(set(table) - {"preset", *SECTIONS})
    if extra:
        raise ConfigError(f"{path}: unknown top-level keys {extra} (use preset, [filters], [behaviour])")
    for section in SECTIONS:
        if section in table and not isinstance(table[section], dict):
            raise ConfigError(f"{path}: {section} must be a table ([{section}])")
    if "preset" in table and not isinstance(table["preset"], str):
        raise ConfigError(f"{path}: preset must be a string")
    return table


def load_config(preset_name: Optional[str] = None, toml_path: Optional[str | Path] = None,
                overrides: Iterable[str] = (), log_field: Optional[str] = None) -> PipelineConfig:
    """The preset, then the TOML file's tables, then the KEY=VALUE overrides (later wins).

    ``log_field``: the field the log was recorded on (its metadata); the goalie plays on it
    unless the TOML file or an override sets ``behaviour.field``."""
    table = _read_toml(toml_path) if toml_path is not None else {}
    cfg = preset(preset_name or table.get("preset", DEFAULT_PRESET))
    items: dict[str, Any] = {}
    origins: dict[str, str] = {}
    if log_field is not None:
        items["behaviour.field"] = log_field
    for section in SECTIONS:
        for k, v in (table.get(section) or {}).items():
            items[f"{section}.{k}"] = v
            origins[f"{section}.{k}"] = f"{toml_path} [{section}]"
    for text in overrides:
        k, v = parse_override(text)
        items[k] = v
        origins.pop(k, None)                     # the command line's value is the one that counts
    return apply_all(cfg, items.items(), origins)


def to_dict(cfg: PipelineConfig) -> dict[str, dict[str, Any]]:
    return {"filters": dataclasses.asdict(cfg.filters), "behaviour": dataclasses.asdict(cfg.behaviour)}
