"""Reading offnao logs (MCAP, JSON messages, JSON Schemas).

The reader streams any valid MCAP layout (chunked or not, with or without summary,
indexes or statistics), recovers what precedes a truncation, and yields typed records in log-time order; it never
holds a whole log in memory.
"""

from __future__ import annotations

import heapq
import os
import re
import struct
from dataclasses import dataclass, field
from typing import IO, Iterable, Iterator, Optional

import msgspec
from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.records import Channel, Chunk, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk

from replay.core import records as r
from replay.core import topics as tp
from replay.core.errors import LogError
from replay.io.writer import PathLike

MCAP_MAGIC = b"\x89MCAP0\r\n"


# ------------------------------------------------------------------ reading


@dataclass(frozen=True, slots=True)
class LogMessage:
    """One message as read: its topic, time, and typed record (None unless status is ok)."""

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


_DECODERS: dict[type, msgspec.json.Decoder] = {}
_NON_JSON_NUMBER = re.compile(rb'[:\[,]\s*-?(?:NaN|Infinity)\s*[,\]}]')


def decode(record_type: type[r.Record], data: bytes) -> r.Record:
    dec = _DECODERS.get(record_type)
    if dec is None:
        dec = _DECODERS[record_type] = msgspec.json.Decoder(record_type)
    return dec.decode(data)


def _check_magic(stream: IO[bytes], path: str) -> None:
    head = stream.read(len(MCAP_MAGIC))
    stream.seek(0)
    if head != MCAP_MAGIC:
        if not head:
            raise LogError(f"{path}: empty file, not an MCAP log")
        raise LogError(f"{path}: not an MCAP file (bad magic bytes)")


class _CorruptChunk(McapError):
    """A chunk whose sizes disagree: decompressing it would trust a corrupt length."""


def _expand_chunks(records: Iterable) -> Iterator:
    """The records of a stream with each chunk replaced by the records inside it.

    mcap's own expansion trusts the size in the compressed frame's header, which lz4 and
    zstd allocate up front: one flipped byte there is a MemoryError. Check that it agrees
    with the chunk record's ``uncompressed_size`` first.
    """
    for rec in records:
        if not isinstance(rec, Chunk):
            yield rec
            continue
        declared = None
        if rec.compression == "lz4":
            import lz4.frame
            declared = lz4.frame.get_frame_info(rec.data).get("content_size") or None
        elif rec.compression == "zstd":
            import zstandard
            declared = zstandard.frame_content_size(rec.data)
            declared = None if declared < 0 else declared
        if declared is not None and declared != rec.uncompressed_size:
            raise _CorruptChunk(f"chunk at log time {rec.message_start_time} says "
                                f"{rec.uncompressed_size} bytes uncompressed, its data {declared}")
        yield from breakup_chunk(rec, validate_crc=False)


class _Bounded:
    """A read-only file whose ``read(n)`` never asks for more than what is left.

    mcap reads ``length`` bytes as a record says; a corrupt length (up to 2**64) would
    otherwise allocate that much (MemoryError) or overflow. A short read then ends the
    stream as a truncation would, and the caller tells the two apart.
    """

    def __init__(self, f: IO[bytes]) -> None:
        self._f = f
        self.size = os.fstat(f.fileno()).st_size

    def fileno(self) -> int:
        return self._f.fileno()

    def tell(self) -> int:
        return self._f.tell()

    def seek(self, offset: int, whence: int = os.SEEK_SET) -> int:
        return self._f.seek(offset, whence)

    def read(self, n: int = -1) -> bytes:
        left = max(0, self.size - self._f.tell())
        return self._f.read(left if n is None or n < 0 or n > left else n)


class LogReader:
    """Typed, log-time-ordered messages of one log, streamed.

    ``topics``: exact topic names to keep; ``robots``: player numbers to keep (robot-less
    topics such as /game are always kept); ``start_ns``/``end_ns``: a half-open time range.
    Out-of-order messages are put back in order within a window of ``reorder_window``
    messages; later stragglers are yielded anyway and counted in ``stats.non_monotonic``.
    """

    def __init__(self, path: PathLike, *, topics: Optional[Iterable[str]] = None,
                 robots: Optional[Iterable[int]] = None, start_ns: Optional[int] = None,
                 end_ns: Optional[int] = None, reorder_window: int = 4096) -> None:
        self.path = str(path)
        self.topics = set(topics) if topics is not None else None
        self.robots = set(robots) if robots is not None else None
        self.start_ns = start_ns
        self.end_ns = end_ns
        self.reorder_window = reorder_window
        self.stats = ReadStats()
        try:
            with open(self.path, "rb") as f:
                _check_magic(f, self.path)
        except OSError as e:
            raise LogError(f"{self.path}: cannot open ({e.strerror or e})") from None

    # -- raw records --------------------------------------------------------------------
    def _records(self) -> Iterator[tuple[Schema | None, Channel, Message]]:
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        with open(self.path, "rb") as raw:
            f = _Bounded(raw)
            start, jumped = self._seek_start(f, schemas, channels)
            if jumped and f.tell() >= f.size:  # every message is before start_ns
                return
            reader = StreamReader(f, skip_magic=jumped, emit_chunks=True)
            latest = -1
            try:
                for rec in _expand_chunks(reader.records):
                    if isinstance(rec, Schema):
                        schemas[rec.id] = rec
                        self.stats.schemas[rec.name] = rec.encoding
                    elif isinstance(rec, Channel):
                        channels[rec.id] = rec
                    elif isinstance(rec, Message):
                        ch = channels.get(rec.channel_id)
                        if ch is None:
                            self._invalid(f"message on undeclared channel {rec.channel_id}")
                            continue
                        if start is not None and rec.log_time < start:
                            continue
                        if rec.log_time < latest:
                            self.stats.out_of_order += 1
                        else:
                            latest = rec.log_time
                        yield schemas.get(ch.schema_id), ch, rec
                    elif isinstance(rec, Metadata):
                        self.stats.metadata[rec.name] = dict(rec.metadata)
                    elif type(rec).__name__ == "Attachment":
                        self.stats.attachments += 1
            except (McapError, EOFError, struct.error) as e:
                # the end of the data in a file that ends with the footer magic is a corrupt
                # length, not a cut
                if _is_truncation(e) and self._ends_mid_record(f):
                    self.stats.truncated = True
                    self.stats.truncation = _describe(e)
                    return
                raise LogError(f"{self.path}: corrupt MCAP record ({_describe(e)})") from None
            except (UnicodeDecodeError, ValueError, KeyError, IndexError, OverflowError) as e:
                # mcap leaks these on cut strings and lengths; a cut file ends mid-record
                if self._ends_mid_record(f):
                    self.stats.truncated = True
                    self.stats.truncation = _describe(e)
                    return
                raise LogError(f"{self.path}: corrupt MCAP record ({_describe(e)})") from None
            except Exception as e:  # zstd/lz4 errors on a cut or damaged chunk
                if _is_decompression_error(e):
                    if self._ends_mid_record(f):
                        self.stats.truncated = True
                        self.stats.truncation = _describe(e)
                        return
                    raise LogError(f"{self.path}: corrupt chunk ({_describe(e)})") from None
                raise

    def _ends_mid_record(self, f) -> bool:
        """Heuristic: a cut file has no footer magic at its end."""
        try:
            size = os.fstat(f.fileno()).st_size
            if size <= len(MCAP_MAGIC):  # only the leading magic survived the cut
                return True
            with open(self.path, "rb") as g:
                g.seek(max(0, size - len(MCAP_MAGIC)))
                return g.read() != MCAP_MAGIC
        except OSError:
            return True

    def _seek_start(self, f, schemas: dict, channels: dict) -> tuple[Optional[int], bool]:
        """Position ``f`` for a read from ``start_ns``.

        With a summary that has chunk indexes and repeats every schema and channel, jump to
        the first chunk that can hold a message at or after ``start_ns`` (returns True: the
        stream is positioned past the magic). Otherwise stay at the start and skip.
        """
        if self.start_ns is None:
            return None, False
        try:
            summary = SeekingReader(f).get_summary()
        except Exception:  # noqa: BLE001 - no usable summary: stream from the start
            summary = None
        f.seek(0)
        if summary is None or not summary.chunk_indexes:
            return self.start_ns, False
        ids = {ci.chunk_start_offset for ci in summary.chunk_indexes}
        if len(ids) != len(summary.chunk_indexes):
            return self.start_ns, False
        needed = {cid for ci in summary.chunk_indexes for cid in ci.message_index_offsets}
        if not needed <= set(summary.channels) or any(
                ch.schema_id and ch.schema_id not in summary.schemas
                for ch in summary.channels.values()):
            return self.start_ns, False
        later = [ci for ci in summary.chunk_indexes if ci.message_end_time >= self.start_ns]
        if not later:
            f.seek(0, os.SEEK_END)
            return self.start_ns, True
        first = min(later, key=lambda ci: ci.chunk_start_offset)
        # messages outside chunks would be skipped by the jump: only jump in chunked files
        schemas.update(summary.schemas)
        channels.update(summary.channels)
        for s in summary.schemas.values():
            self.stats.schemas[s.name] = s.encoding
        try:  # metadata records before the first kept chunk would be jumped over
            for md in SeekingReader(f).iter_metadata():
                self.stats.metadata[md.name] = dict(md.metadata)
        except Exception:  # noqa: BLE001 - no metadata index: the stream may still hold some
            pass
        f.seek(first.chunk_start_offset)
        return self.start_ns, True

    # -- typed messages -------------------------------------------------------------------
    def _invalid(self, problem: str) -> None:
        self.stats.invalid += 1
        if len(self.stats.invalid_examples) < 5:
            self.stats.invalid_examples.append(problem)

    def _typed(self, schema: Schema | None, ch: Channel, msg: Message) -> Optional[LogMessage]:
        topic = ch.topic
        info = tp.parse(topic)
        robot = info.robot if info else None
        if self.topics is not None and topic not in self.topics:
            return None
        if self.robots is not None and robot is not None and robot not in self.robots:
            return None
        if self.end_ns is not None and msg.log_time >= self.end_ns:
            return None
        name = schema.name if schema else ""
        rtype = r.BY_SCHEMA_NAME.get(name)
        common = dict(topic=topic, log_time_ns=msg.log_time, robot=robot, schema_name=name)
        if info is None or rtype is None:
            self.stats.unknown_topics[topic] = self.stats.unknown_topics.get(topic, 0) + 1
            return LogMessage(record=None, status="unknown", data=bytes(msg.data),
                              schema_data=bytes(schema.data) if schema else b"",
                              schema_encoding=schema.encoding if schema else "",
                              message_encoding=ch.message_encoding, **common)
        if rtype is not info.record_type:
            problem = f"{topic}: schema {name}, expected {r.schema_name(info.record_type)}"
            self._invalid(problem)
            return LogMessage(record=None, status="invalid", problem=problem, **common)
        try:
            rec = decode(rtype, msg.data)
        except msgspec.ValidationError as e:
            if "got `null`" in str(e):
                self.stats.null_numbers += 1
            problem = f"{topic}@{msg.log_time}: {e}"
            self._invalid(problem)
            return LogMessage(record=None, status="invalid", problem=problem, **common)
        except msgspec.DecodeError as e:
            problem = f"{topic}@{msg.log_time}: {e}"
            if _NON_JSON_NUMBER.search(msg.data):  # a foreign writer's NaN / Infinity
                self.stats.null_numbers += 1
                problem += " (NaN or Infinity is not a JSON number)"
            self._invalid(problem)
            return LogMessage(record=None, status="invalid", problem=problem, **common)
        return LogMessage(record=rec, status="ok", **common)

    def __iter__(self) -> Iterator[LogMessage]:
        heap: list[tuple[int, int, LogMessage]] = []
        last = None
        n = 0
        for schema, ch, msg in self._records():
            lm = self._typed(schema, ch, msg)
            if lm is None:
                continue
            self.stats.messages += 1
            n += 1
            heapq.heappush(heap, (lm.log_time_ns, n, lm))
            if len(heap) > self.reorder_window:
                t, _, out = heapq.heappop(heap)
                if last is not None and t < last:
                    self.stats.non_monotonic += 1
                last = t if last is None else max(last, t)
                yield out
        while heap:
            t, _, out = heapq.heappop(heap)
            if last is not None and t < last:
                self.stats.non_monotonic += 1
            last = t if last is None else max(last, t)
            yield out


def _describe(e: BaseException) -> str:
    text = str(e).strip().splitlines()[0] if str(e).strip() else ""
    return f"{type(e).__name__}: {text}" if text else type(e).__name__


def _is_truncation(e: BaseException) -> bool:
    return isinstance(e, (EOFError, struct.error)) or type(e).__name__ == "EndOfFile"


def _is_decompression_error(e: BaseException) -> bool:
    mod = type(e).__module__ or ""
    if "zstd" in mod or "lz4" in mod or "zstandard" in mod or "ZstdError" in type(e).__name__:
        return True
    # lz4.frame raises a plain RuntimeError("LZ4F_decompress failed ...")
    return isinstance(e, RuntimeError) and "LZ4F_" in str(e)


def read_metadata(path: PathLike) -> dict[str, dict[str, str]]:
    """The log's metadata records (name -> key/value map), without reading its messages:
    from the summary's metadata index when there is one, else by streaming the records up
    to the first chunk or message (offnao writes its metadata first). A file that cannot be
    read gives ``{}``; reading it for real reports the problem."""
    out: dict[str, dict[str, str]] = {}
    try:
        with open(path, "rb") as raw:
            f = _Bounded(raw)
            try:
                for md in SeekingReader(f).iter_metadata():
                    out[md.name] = dict(md.metadata)
                return out
            except Exception:  # noqa: BLE001 - no usable summary: stream the head
                f.seek(0)
            for rec in StreamReader(f, emit_chunks=True).records:
                if isinstance(rec, Metadata):
                    out[rec.name] = dict(rec.metadata)
                elif isinstance(rec, (Chunk, Message)):
                    break
    except Exception:  # noqa: BLE001 - the real read reports it
        return out
    return out


def summary_counts(path: PathLike) -> Optional[dict[str, int]]:
    """Per-topic message counts from the summary's statistics, if the file has them."""
    try:
        with open(path, "rb") as f:
            summary = SeekingReader(f).get_summary()
    except Exception:  # noqa: BLE001 - any failure means "use the streaming count"
        return None
    if summary is None or summary.statistics is None:
        return None
    out: dict[str, int] = {}
    for cid, count in summary.statistics.channel_message_counts.items():
        ch = summary.channels.get(cid)
        if ch is None:
            return None
        out[ch.topic] = out.get(ch.topic, 0) + count
    return out
