"""JSON Schemas of the offnao records, generated from their msgspec definitions.

The same text is shipped as ``replay/core/jsonschema/<name>.json`` (a test keeps the two equal);
files written by offnao embed it. Reading never trusts a file's embedded schema text: a
message's type is known by its schema name and checked against our own definition.
"""

from __future__ import annotations

import functools
import json
from pathlib import Path

import msgspec

from replay.core import records as r

SCHEMA_DIR = Path(__file__).with_name("jsonschema")


@functools.cache
def schema_dict(record_type: type[r.Record]) -> dict:
    (body,), components = msgspec.json.schema_components([record_type], ref_template="#/$defs/{name}")
    sch = dict(components.get(record_type.__name__, body))
    defs = {k: v for k, v in components.items() if k != record_type.__name__}
    out = {"$schema": "https://json-schema.org/draft/2020-12/schema"}
    out.update(sch)
    out["title"] = r.schema_name(record_type)  # msgspec's title is the bare class name
    if defs:
        out["$defs"] = defs
    return out


@functools.cache
def schema_bytes(record_type: type[r.Record]) -> bytes:
    return json.dumps(schema_dict(record_type), indent=1, sort_keys=True).encode()


def write_schema_files(directory: Path = SCHEMA_DIR) -> list[Path]:
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    for t in r.ALL_TYPES:
        p = directory / f"{r.schema_name(t)}.json"
        p.write_bytes(schema_bytes(t) + b"\n")
        paths.append(p)
    return paths


if __name__ == "__main__":
    for p in write_schema_files():
        print(p)
