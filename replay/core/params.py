"""Declaring a step's parameters: default, allowed range and where the number comes from.

Every field of a step's config (``filters.config.FilterConfig``,
``behaviour.config.BehaviourConfig``) is declared with ``param``:

    mode_threshold: float = param(4.0, gt=0.0, cite="§3.2.2 (ours: calibrated, docs/filters.md)")

``validate(cfg)`` checks every declared field of a config object at once (its
``__post_init__`` calls it), so a bad value is refused wherever it came from (a preset, a
TOML file, ``--set``), with one message naming the key, the value and the allowed range.
``table(cls)`` lists the declarations for the docs.

The cite string names the report section a number comes from ("§4.1.4"), or says "(ours)"
and why when the report gives no number.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Iterable, Optional

from replay.core.errors import ConfigError

_KEY = "offnao_param"


@dataclass(frozen=True)
class Range:
    """Allowed values of one parameter: bounds (open or closed), or a set of choices."""

    ge: Optional[float] = None
    gt: Optional[float] = None
    le: Optional[float] = None
    lt: Optional[float] = None
    choices: Optional[tuple[str, ...]] = None
    subset: Optional[tuple[str, ...]] = None   # a comma-separated list of these

    def check(self, value: Any) -> bool:
        if self.choices is not None:
            return value in self.choices
        if self.subset is not None:
            items = [v for v in str(value).split(",") if v]
            return all(v in self.subset for v in items)
        if isinstance(value, bool):
            return True
        if isinstance(value, (int, float)):
            if not math.isfinite(value):
                return False
            return ((self.ge is None or value >= self.ge) and (self.gt is None or value > self.gt)
                    and (self.le is None or value <= self.le) and (self.lt is None or value < self.lt))
        return True

    def text(self) -> str:
        if self.choices is not None:
            return "one of " + ", ".join(self.choices)
        if self.subset is not None:
            return "comma-separated, each one of " + ", ".join(self.subset)
        lo = f"> {self.gt:g}" if self.gt is not None else f">= {self.ge:g}" if self.ge is not None else ""
        hi = f"< {self.lt:g}" if self.lt is not None else f"<= {self.le:g}" if self.le is not None else ""
        if lo and hi:
            return f"{lo} and {hi}"
        return lo or hi or "any finite value"


@dataclass(frozen=True)
class Param:
    range: Range
    cite: str


def param(default: Any, *, cite: str, ge: Optional[float] = None, gt: Optional[float] = None,
          le: Optional[float] = None, lt: Optional[float] = None,
          choices: Optional[Iterable[str]] = None, subset: Optional[Iterable[str]] = None) -> Any:
    """A dataclass field with its default, its allowed range and its citation."""
    if not cite:
        raise ValueError("every parameter cites a report section or says (ours)")
    rng = Range(ge, gt, le, lt, tuple(choices) if choices is not None else None,
                tuple(subset) if subset is not None else None)
    return dataclasses.field(default=default, metadata={_KEY: Param(rng, cite)})


def declaration(cls_or_obj: Any, name: str) -> Optional[Param]:
    for f in dataclasses.fields(cls_or_obj):
        if f.name == name:
            return f.metadata.get(_KEY)
    return None


def validate(cfg: Any, section: str = "") -> None:
    """Raise ConfigError for the first declared field whose value is out of its range."""
    for f in dataclasses.fields(cfg):
        p = f.metadata.get(_KEY)
        if p is None:
            continue
        v = getattr(cfg, f.name)
        key = f"{section}.{f.name}" if section else f.name
        if isinstance(f.default, bool) and not isinstance(v, bool):
            raise ConfigError(f"{key} = {_show(v)}: must be true or false")
        if isinstance(f.default, (int, float)) and not isinstance(f.default, bool):
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ConfigError(f"{key} = {_show(v)}: must be a number ({p.range.text()})")
            if isinstance(f.default, int) and not isinstance(v, int):
                raise ConfigError(f"{key} = {_show(v)}: must be a whole number ({p.range.text()})")
        if isinstance(f.default, str) and not isinstance(v, str):
            raise ConfigError(f"{key} = {_show(v)}: must be a string ({p.range.text()})")
        if isinstance(v, float) and not math.isfinite(v):
            raise ConfigError(f"{key} = {_show(v)}: must be finite ({p.range.text()})")
        if not p.range.check(v):
            raise ConfigError(f"{key} = {_show(v)} is out of range: allowed {p.range.text()}")


def _show(v: Any) -> str:
    """A value for an error message, shortened (an int of 1e308 has 309 digits)."""
    text = repr(v)
    return text if len(text) <= 40 else f"{text[:20]}...({len(text)} characters)"


def table(cls: Any, section: str = "") -> list[tuple[str, Any, str, str]]:
    """(key, default, allowed range, cite) for every declared field, in declaration order."""
    out = []
    for f in dataclasses.fields(cls):
        p = f.metadata.get(_KEY)
        if p is not None:
            out.append((f"{section}.{f.name}" if section else f.name, f.default, p.range.text(), p.cite))
    return out
