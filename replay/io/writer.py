"""Writing offnao logs: MCAP with zstd chunks, message indexes and a summary; JSON messages
with their JSON Schemas (docs/log-format.md)."""

from __future__ import annotations

import math
from typing import IO, Optional, Union

import msgspec
from mcap.writer import CompressionType, Writer

from replay.core import records as r
from replay.core.schemas import schema_bytes
from replay.io.atomic import AtomicPath
from replay.io.formats import PathLike


class LogWriter:
    """Writes an offnao log. Use as a context manager; ``close`` writes the summary.

    A path is written atomically (``replay.io.atomic``): the log goes to a temporary file
    beside it and appears under its name only when ``close`` has finished it. ``abort``
    (or leaving the ``with`` block by an exception) throws the partial log away, so a failed
    or interrupted run never leaves a log that looks complete, and never replaces an older
    one. A stream is written as it is. ``mcap_options`` are passed to mcap's ``Writer``
    (tests build layout variants with them).
    """

    def __init__(self, path: Union[PathLike, IO[bytes]], *, chunk_size: int = 256 * 1024,
                 compression: CompressionType = CompressionType.ZSTD, library: str = "offnao",
                 metadata: Optional[dict[str, str]] = None, **mcap_options) -> None:
        self._own = not hasattr(path, "write")
        self._atomic = AtomicPath(path) if self._own else None  # type: ignore[arg-type]
        self._stream: IO[bytes] = open(self._atomic.tmp, "wb") if self._atomic else path  # type: ignore[assignment]
        self.path = str(path) if self._own else getattr(path, "name", "<stream>")
        try:    # from here on the temporary file exists: anything that stops the start removes it
            self._writer = Writer(self._stream, chunk_size=chunk_size, compression=compression,
                                  **mcap_options)
            self._writer.start(profile="", library=library)
            meta = {"format_version": r.FORMAT_VERSION}
            meta.update(metadata or {})
            self._writer.add_metadata("offnao", meta)
        except BaseException:   # a bad option, or Ctrl-C just after the open (tests/test_exit_codes.py)
            self._discard()
            raise
        self._schema_ids: dict[tuple[str, str, bytes], int] = {}
        # one channel per (topic, schema): a second record type on a topic gets its own
        # channel, never the first type's schema
        self._channel_ids: dict[tuple[str, str], int] = {}
        self._sequence = 0
        self._closed = False
        self._encoder = msgspec.json.Encoder()

    @property
    def temporary_path(self) -> Optional[str]:
        """The file being written until ``close`` renames it (None for a stream)."""
        return str(self._atomic.tmp) if self._atomic is not None else None

    def _channel(self, topic: str, name: str, data: bytes, encoding: str = "jsonschema",
                 message_encoding: str = "json") -> int:
        key = (topic, name, message_encoding)
        cid = self._channel_ids.get(key)
        if cid is None:
            if not name and not data:
                sid = 0  # a schemaless channel stays schemaless
            else:
                sid = self._schema_ids.get((name, encoding, data))
                if sid is None:
                    sid = self._writer.register_schema(name=name, encoding=encoding, data=data)
                    self._schema_ids[(name, encoding, data)] = sid
            cid = self._writer.register_channel(topic=topic, message_encoding=message_encoding,
                                                schema_id=sid)
            self._channel_ids[key] = cid
        return cid

    def write(self, topic: str, record: r.Record, log_time_ns: int) -> None:
        """Write one record. A NaN or infinity anywhere in it is refused (ValueError): JSON
        would carry it as null, which reads back as a different record or an invalid one."""
        rtype = type(record)
        name = r.schema_name(rtype)
        cid = self._channel(topic, name, schema_bytes(rtype))
        data = self._encoder.encode(record)
        if b"null" in data:  # NaN and inf encode as null; only then look closer
            where = _non_finite(msgspec.to_builtins(record))
            if where is not None:
                raise ValueError(f"{topic}: {r.schema_name(rtype)} has a non-finite number at {where}")
        self._sequence += 1
        self._writer.add_message(channel_id=cid, log_time=int(log_time_ns), data=data,
                                 publish_time=int(log_time_ns), sequence=self._sequence)

    def write_raw(self, topic: str, schema_name: str, schema_data: bytes, data: bytes,
                  log_time_ns: int, schema_encoding: str = "jsonschema",
                  message_encoding: str = "json") -> None:
        """Copy a message we do not interpret (an unknown topic kept in an export), with its
        schema and message encoding as they were."""
        cid = self._channel(topic, schema_name, schema_data, schema_encoding, message_encoding)
        self._sequence += 1
        self._writer.add_message(channel_id=cid, log_time=int(log_time_ns), data=data,
                                 publish_time=int(log_time_ns), sequence=self._sequence)

    def close(self) -> None:
        """Finish the log (summary, footer) and put it in place."""
        if self._closed:
            return
        self._closed = True
        try:
            self._writer.finish()
            if self._atomic is not None:
                self._stream.close()
                self._atomic.commit()
        except BaseException:
            self._discard()
            raise

    def abort(self) -> None:
        """Throw the partial log away; the file at the path (if any) is left as it was."""
        if self._closed:
            return
        self._closed = True
        self._discard()

    def _discard(self) -> None:
        if self._atomic is not None:
            try:
                self._stream.close()
            finally:
                self._atomic.abort()

    def __enter__(self) -> "LogWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


def _non_finite(x, path: str = "") -> Optional[str]:
    """The dotted path of the first NaN or infinity in a builtins tree, else None."""
    if isinstance(x, float):
        return None if math.isfinite(x) else (path or "(value)")
    if isinstance(x, dict):
        for k, v in x.items():
            w = _non_finite(v, f"{path}.{k}" if path else k)
            if w:
                return w
    elif isinstance(x, list):
        for i, v in enumerate(x):
            w = _non_finite(v, f"{path}[{i}]")
            if w:
                return w
    return None


