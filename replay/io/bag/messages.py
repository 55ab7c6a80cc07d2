"""ROS 2 messages built for the bag export: every field given, the ones not named zero, empty
or false (rosbags' serialiser needs them all), from the type store's field definitions."""

from __future__ import annotations

from typing import Any

import numpy as np
from rosbags.interfaces import Nodetype


def default_message(ts: Any, msgtype: str) -> Any:
    """A message of ``msgtype`` with every field zero, empty or false (rosbags needs all)."""
    return ts.types[msgtype](**{name: zero_of(ts, desc) for name, desc in ts.fielddefs[msgtype][1]})


def zero_of(ts: Any, desc: tuple) -> Any:
    kind, detail = desc
    if kind == Nodetype.BASE:
        typ = detail[0]
        return "" if typ == "string" else False if typ == "bool" else 0.0 if typ.startswith("float") else 0
    if kind == Nodetype.NAME:
        return default_message(ts, detail)
    sub, length = detail
    if kind == Nodetype.ARRAY:
        if sub[0] == Nodetype.BASE and sub[1][0] != "string":
            return np.zeros(length, dtype=_dtype(sub[1][0]))
        return [zero_of(ts, sub) for _ in range(length)]
    if sub[0] == Nodetype.BASE and sub[1][0] != "string":   # a sequence
        return np.zeros(0, dtype=_dtype(sub[1][0]))
    return []


def _dtype(typ: str) -> Any:
    return {"bool": np.bool_, "char": np.uint8, "byte": np.uint8, "octet": np.uint8}.get(typ, getattr(np, typ, None))


def make_message(ts: Any, msgtype: str, **values: Any) -> Any:
    """A message of ``msgtype``: the fields given, every other one zero."""
    fields = {name: values.pop(name) if name in values else zero_of(ts, desc) for name, desc in ts.fielddefs[msgtype][1]}
    if values:
        raise TypeError(f"{msgtype} has no field {', '.join(values)}")
    return ts.types[msgtype](**fields)


def time_message(ts: Any, t_ns: int) -> Any:
    sec, nsec = divmod(int(t_ns), 1_000_000_000)
    return make_message(ts, "builtin_interfaces/msg/Time", sec=sec, nanosec=nsec)


def header_message(ts: Any, t_ns: int, frame_id: str = "") -> Any:
    return make_message(ts, "std_msgs/msg/Header", stamp=time_message(ts, t_ns), frame_id=frame_id)
