"""A message as the log reader yields it, the statistics of a read, and the typed decoders
(replay.io.reader reads; this module is what its callers hold)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import msgspec

from replay.core import records as r


class LogMessage(msgspec.Struct, frozen=True, gc=False):
    """One message as read: its topic, time, and typed record (None unless status is ok).

    A frozen msgspec Struct (built in a tenth of the time of a frozen dataclass)."""

    topic: str
    log_time_ns: int
    record: Optional[r.Record]
    status: str  # "ok", "unknown" (not an offnao schema or topic), "invalid"
    robot: Optional[int] = None
    schema_name: str = ""
    problem: str = ""
    data: bytes = b""
    schema_data: bytes = b""
    schema_encoding: str = ""
    message_encoding: str = ""


@dataclass
class ReadStats:
    """What a read found; filled in as the iteration proceeds."""

    messages: int = 0
    invalid: int = 0
    invalid_examples: list[str] = field(default_factory=list)
    unknown_topics: dict[str, int] = field(default_factory=dict)
    non_monotonic: int = 0
    out_of_order: int = 0  # messages whose log time is below an earlier one in file order
    null_numbers: int = 0
    truncated: bool = False
    truncation: str = ""
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    schemas: dict[str, str] = field(default_factory=dict)  # name -> encoding
    attachments: int = 0

    def warnings(self, path: str) -> list[str]:
        out = []
        if self.truncated:
            out.append(f"{path}: log is truncated ({self.truncation}); "
                       f"recovered {self.messages} messages before the cut")
        if self.invalid:
            ex = "; ".join(self.invalid_examples[:3])
            out.append(f"{path}: {self.invalid} invalid messages skipped ({ex})")
        if self.null_numbers:
            out.append(f"{path}: {self.null_numbers} messages had NaN, Infinity or null numbers")
        if self.out_of_order:
            fixed = self.out_of_order - self.non_monotonic
            out.append(f"{path}: {self.out_of_order} messages out of log-time order in the file"
                       f" ({fixed} put back in order, {self.non_monotonic} too late to reorder)")
        if self.unknown_topics:
            names = ", ".join(sorted(self.unknown_topics)[:5])
            more = "" if len(self.unknown_topics) <= 5 else f" and {len(self.unknown_topics) - 5} more"
            out.append(f"{path}: {len(self.unknown_topics)} unknown topics kept ({names}{more})")
        return out


DECODERS: dict[type, msgspec.json.Decoder] = {}    # one typed decoder per record type, shared


def decode(record_type: type[r.Record], data: bytes) -> r.Record:
    dec = DECODERS.get(record_type)
    if dec is None:
        dec = DECODERS[record_type] = msgspec.json.Decoder(record_type)
    return dec.decode(data)
