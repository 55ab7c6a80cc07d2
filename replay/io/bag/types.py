"""The ``rosbags`` type store a rUNSWift bag needs: ROS 2 Humble's standard types, plus the
team's and two third-party definitions offnao ships (``replay/io/bag/msg/``, see its
README for their licences), registered from their ``.msg`` text.

A bag that carries its own definitions (rosbag2 MCAP files, metadata v8+) may describe a
type differently from ours; ``typestore_for(connections)`` registers the bag's own text
for any type ours does not define, and keeps ours where both exist (the bag's text is
then checked only by decoding: a message that fails is counted, not fatal).
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Iterable

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

MSG_DIR = Path(__file__).with_name("msg")


def shipped_definitions() -> dict[str, str]:
    """type name (``pkg/msg/Name``) -> .msg text, for every definition shipped."""
    out = {}
    for p in sorted(MSG_DIR.glob("*/msg/*.msg")):
        out[f"{p.parent.parent.name}/msg/{p.stem}"] = p.read_text()
    return out


@functools.cache
def base_typestore() -> Typestore:
    """Humble's standard types and every shipped definition (cached: build it once)."""
    ts = get_typestore(Stores.ROS2_HUMBLE)
    types: dict = {}
    for name, text in shipped_definitions().items():
        types.update(get_types_from_msg(text, name))
    ts.register(types)
    return ts


def typestore_for(connections: Iterable) -> Typestore:
    """The base store, plus the definitions a bag carries for types it does not know."""
    ts = base_typestore()
    extra: dict = {}
    for c in connections:
        text = getattr(getattr(c, "msgdef", None), "data", "") or ""
        if c.msgtype not in ts.types and text:
            try:
                extra.update(get_types_from_msg(text, c.msgtype))
            except Exception:  # noqa: BLE001 - an unreadable definition: that topic is unknown
                continue
    if not extra:
        return ts
    store = get_typestore(Stores.ROS2_HUMBLE)
    store.register({**{k: v for k, v in ts.fielddefs.items()}, **extra})
    return store
