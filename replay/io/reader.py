"""Reading offnao logs (MCAP, JSON messages, JSON Schemas).

The reader streams any valid MCAP layout (chunked or not, with or without summary,
indexes or statistics), recovers what precedes a truncation, and yields typed records in log-time order; it never
holds a whole log in memory.

Two paths read the same messages with the same statistics: mcap's (``fast=False``: every
record an mcap object) and the lean one (``fast=True``, the default; ``OFFNAO_FAST_READ=0``
turns it off), which walks each chunk's messages with ``struct`` (``replay.io.fastmcap``),
decodes them with one typed decoder per channel, and skips, through the message index,
chunks that hold nothing the read keeps (in a file whose data-section CRC matches). It
hands anything unusual back to mcap's path.
"""

from __future__ import annotations

import heapq
import os
import re
import struct
from collections import deque
from dataclasses import dataclass, field
from typing import IO, Callable, Iterable, Iterator, Optional

import msgspec
from mcap.exceptions import McapError
from mcap.reader import FOOTER_SIZE, SeekingReader
from mcap.records import Channel, Chunk, Message, MessageIndex, Metadata, Schema
from mcap.stream_reader import MAGIC_SIZE, StreamReader, breakup_chunk
from mcap.summary import Summary

from replay.core import records as r
from replay.core import topics as tp
from replay.core.errors import LogError
from replay.io import fastmcap
from replay.io.formats import MCAP_MAGIC, PathLike

# ------------------------------------------------------------------ reading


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


_DECODERS: dict[type, msgspec.json.Decoder] = {}
_MAX_TIME_NS = 2 ** 63 - 1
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
        _check_size(rec)
        yield from breakup_chunk(rec, validate_crc=False)


def _check_size(rec: Chunk) -> None:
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


class _Bounded:
    """A read-only file whose ``read(n)`` never asks for more than what is left.

    mcap reads ``length`` bytes as a record says; a corrupt length (up to 2**64) would
    otherwise allocate that much (MemoryError) or overflow. A short read then ends the
    stream as a truncation would, and the caller tells the two apart.

    The position is kept here: a buffered file's ``tell`` is a system call (lseek), and mcap
    and the lean walk ask for it at every record (~25,000 times in a 2-minute match, ~3 us
    per tick; docs/performance.md, "Eighth pass"). Every read and seek goes through this
    object, so the count stays exact.
    """

    def __init__(self, f: IO[bytes]) -> None:
        self._f = f
        self.size = os.fstat(f.fileno()).st_size
        self._pos = f.tell()

    def fileno(self) -> int:
        return self._f.fileno()

    def tell(self) -> int:
        return self._pos

    def seek(self, offset: int, whence: int = os.SEEK_SET) -> int:
        self._pos = self._f.seek(offset, whence)
        return self._pos

    def read(self, n: int = -1) -> bytes:
        left = max(0, self.size - self._pos)
        data = self._f.read(left if n is None or n < 0 or n > left else n)
        self._pos += len(data)
        return data


_SUMMARIES: dict[tuple, Summary] = {}   # this process's parsed summaries, by file identity (_Summaries)
_SUMMARIES_KEPT = 4


class _Summaries(SeekingReader):
    """mcap's SeekingReader whose summary is parsed once per file in this process. A replay
    asks for it three to four times (the field and the scenario in the metadata, the start
    jump, the skip plan): 0.15 s each for a 10-minute match. The key is the open file's
    device, inode, size, modification time (ns) and its last 28 bytes (the footer: where the
    summary is, and its CRC), so a rewritten file is parsed afresh; a summary that fails to
    parse is not kept."""

    def __init__(self, f) -> None:
        super().__init__(f)
        self._key: Optional[tuple] = None
        try:
            st = os.fstat(f.fileno())
            at = f.tell()
            if st.st_size >= FOOTER_SIZE + MAGIC_SIZE:
                f.seek(st.st_size - FOOTER_SIZE - MAGIC_SIZE)
                tail = f.read(FOOTER_SIZE + MAGIC_SIZE)
                self._key = (st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns, tail)
            f.seek(at)
        except (OSError, AttributeError, ValueError):
            self._key = None

    def get_summary(self) -> Optional[Summary]:
        hit = _SUMMARIES.get(self._key) if self._key is not None else None
        if hit is not None:
            return hit
        summary = super().get_summary()
        if summary is not None and self._key is not None:
            while len(_SUMMARIES) >= _SUMMARIES_KEPT:
                _SUMMARIES.pop(next(iter(_SUMMARIES)))
            _SUMMARIES[self._key] = summary
        return summary


_OK, _SKIP, _UNKNOWN, _MISMATCH, _DEFER = range(5)  # what a channel's messages become (LogReader._plan)


def _fast_default() -> bool:
    return os.environ.get("OFFNAO_FAST_READ", "1").strip().lower() not in ("0", "false", "no", "off")


class LogReader:
    """Typed, log-time-ordered messages of one log, streamed.

    ``topics``: exact topic names to keep; ``robots``: player numbers to keep (robot-less
    topics such as /game are always kept); ``select``: a predicate on topic names, asked
    once per channel (False drops the channel's messages, as the other filters do);
    ``start_ns``/``end_ns``: a half-open time range. ``topics_seen`` collects the topics
    of the channels that messages were read on, kept or dropped.
    Out-of-order messages are put back in order within a window of ``reorder_window``
    messages; later stragglers are yielded anyway and counted in ``stats.non_monotonic``.
    ``fast``: the lean message path (module docstring); None takes ``$OFFNAO_FAST_READ``
    (on unless "0"). Both paths yield the same messages and statistics; ``chunks`` counts
    how the lean one took each chunk. ``deferred``: a predicate on topic names whose
    messages the lean path hands over undecoded (``record`` None, ``data`` their bytes;
    mcap's path decodes them as any other); ``decoded`` decodes one, and counts a failure
    then, so the statistics are complete once every deferred message has been decoded or
    matched (``replay.loop.replayer.Replayer._logged``).
    """

    def __init__(self, path: PathLike, *, topics: Optional[Iterable[str]] = None,
                 robots: Optional[Iterable[int]] = None, start_ns: Optional[int] = None,
                 end_ns: Optional[int] = None, reorder_window: int = 4096,
                 fast: Optional[bool] = None, select: Optional[Callable[[str], bool]] = None,
                 deferred: Optional[Callable[[str], bool]] = None) -> None:
        self.path = str(path)
        self.deferred = deferred
        self._late: dict[str, Callable[[bytes], r.Record]] = {}
        self.topics = set(topics) if topics is not None else None
        self.robots = set(robots) if robots is not None else None
        self.select = select
        self.topics_seen: set[str] = set()
        self.start_ns = start_ns
        self.end_ns = end_ns
        self.reorder_window = reorder_window
        self.fast = _fast_default() if fast is None else bool(fast)
        self.stats = ReadStats()
        # chunks read by the lean walk, handed to mcap's breakup_chunk, skipped unread
        self.chunks = {"fast": 0, "mcap": 0, "skipped": 0}
        try:
            with open(self.path, "rb") as f:
                _check_magic(f, self.path)
        except OSError as e:
            raise LogError(f"{self.path}: cannot open ({e.strerror or e})") from None

    # -- raw records --------------------------------------------------------------------
    def _records(self) -> Iterator:
        """(schema, channel, message) triples in file order; on the lean path also lists of
        LogMessages already typed (one per chunk)."""
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        with open(self.path, "rb") as raw:
            f = _Bounded(raw)
            start, jumped = self._seek_start(f, schemas, channels)
            if jumped and f.tell() >= f.size:  # every message is before start_ns
                return
            self._latest = -1
            if self.fast:
                self._start, self._schemas, self._channels = start, schemas, channels
                self._plans: dict[int, tuple] = {}
                self._defs = 0  # bumped by every Schema and Channel record: plans depend on them
                self._skippable = self._skip_plan(f)
                reader = fastmcap.LeanStreamReader(f, skip_magic=jumped, emit_chunks=True)
                records = self._expand_fast(reader)
            else:
                reader = StreamReader(f, skip_magic=jumped, emit_chunks=True)
                records = _expand_chunks(reader.records)
            try:
                for rec in records:
                    if rec.__class__ is list:
                        yield rec
                    elif isinstance(rec, Schema):
                        schemas[rec.id] = rec
                        self.stats.schemas[rec.name] = rec.encoding
                        self._new_definition()
                    elif isinstance(rec, Channel):
                        channels[rec.id] = rec
                        self._new_definition()
                    elif isinstance(rec, Message):
                        ch = channels.get(rec.channel_id)
                        if ch is None:
                            self._invalid(f"message on undeclared channel {rec.channel_id}")
                            continue
                        if start is not None and rec.log_time < start:
                            continue
                        if rec.log_time < self._latest:
                            self.stats.out_of_order += 1
                        else:
                            self._latest = rec.log_time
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

    def _new_definition(self) -> None:
        if self.fast:
            self._defs += 1
            self._plans.clear()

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
            summary = _Summaries(f).get_summary()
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
            for md in _Summaries(f).iter_metadata():
                self.stats.metadata[md.name] = dict(md.metadata)
        except Exception:  # noqa: BLE001 - no metadata index: the stream may still hold some
            pass
        f.seek(first.chunk_start_offset)
        return self.start_ns, True

    # -- the lean path ------------------------------------------------------------------
    def _expand_fast(self, reader: fastmcap.LeanStreamReader) -> Iterator:
        """The records of ``reader`` with each chunk replaced by a list of typed messages
        (or, where the lean walk does not go, by the records mcap's breakup_chunk finds). A
        chunk that may hold nothing this read keeps is held until its message index records
        have been read; they decide whether it is skipped."""
        it = iter(reader.records)
        held: Optional[tuple[Chunk, object, list]] = None
        while True:
            try:
                rec = next(it)
            except StopIteration:
                if held is not None:
                    yield from self._chunk(held[0])
                return
            except Exception:
                if held is not None:  # the chunk was whole: mcap's path reads it before failing
                    reader.keep_indexes = False
                    yield from self._chunk(held[0])
                raise
            if held is not None:
                if isinstance(rec, MessageIndex):
                    held[2].append(rec)
                    continue
                reader.keep_indexes = False
                chunk, ci, indexes = held
                held = None
                if not self._skip(ci, indexes):
                    yield from self._chunk(chunk)
            if isinstance(rec, Chunk):
                _check_size(rec)
                ci = self._may_skip(rec, reader.chunk_offset) if self._skippable else None
                if ci is not None:
                    held = (rec, ci, [])
                    reader.keep_indexes = True
                    continue
                yield from self._chunk(rec)
            else:
                yield rec

    def _chunk(self, chunk: Chunk) -> Iterator:
        data = fastmcap.chunk_bytes(chunk)
        items = fastmcap.frame(data) if data is not None else None
        if items is None:
            self.chunks["mcap"] += 1
            yield from breakup_chunk(chunk, validate_crc=False)
            return
        self.chunks["fast"] += 1
        batch = self._batch(data, items)
        if batch:
            yield batch

    def _channel(self, topic: str) -> tuple[Optional[tp.TopicInfo], Optional[int], bool]:
        """A channel's topic info, robot, and whether the ``topics``, ``robots`` and ``select``
        filters keep its messages; the topic is recorded in ``topics_seen``."""
        self.topics_seen.add(topic)
        info = tp.parse(topic)
        robot = info.robot if info else None
        kept = not ((self.topics is not None and topic not in self.topics)
                    or (self.robots is not None and robot is not None and robot not in self.robots)
                    or (self.select is not None and not self.select(topic)))
        return info, robot, kept

    def _plan(self, ch: Channel) -> tuple:
        """What ``_typed`` does with every message of a channel, decided once: (kind, topic,
        robot, schema name, then the decoder, or the problem, or the schema's data, encoding
        and the channel's message encoding)."""
        schema = self._schemas.get(ch.schema_id)
        topic = ch.topic
        info, robot, kept = self._channel(topic)
        if not kept:
            return (_SKIP, topic, robot, "", None, "", "")
        name = schema.name if schema else ""
        rtype = r.BY_SCHEMA_NAME.get(name)
        if info is None or rtype is None:
            return (_UNKNOWN, topic, robot, name, bytes(schema.data) if schema else b"",
                    schema.encoding if schema else "", ch.message_encoding)
        if rtype is not info.record_type:
            return (_MISMATCH, topic, robot, name,
                    f"{topic}: schema {name}, expected {r.schema_name(info.record_type)}", "", "")
        dec = _DECODERS.get(rtype)
        if dec is None:
            dec = _DECODERS[rtype] = msgspec.json.Decoder(rtype)
        if self.deferred is not None and self.deferred(topic):
            self._late[topic] = dec.decode
            return (_DEFER, topic, robot, name, dec.decode, "", "")
        return (_OK, topic, robot, name, dec.decode, "", "")

    def _batch(self, data: bytes, items: list) -> list[LogMessage]:
        """The typed messages of one chunk's records (``fastmcap.frame``): what ``_records``
        and ``_typed`` make of them, in the same order, with the same statistics."""
        out: list[LogMessage] = []
        append = out.append
        make = LogMessage
        stats = self.stats
        schemas, channels, plans = self._schemas, self._channels, self._plans
        lo = -1 if self._start is None else self._start      # log times are u64: -1 keeps all
        hi = 1 << 64 if self.end_ns is None else self.end_ns
        ok, skipped, unknown, defer = _OK, _SKIP, _UNKNOWN, _DEFER
        latest = self._latest
        late = 0
        unpack = fastmcap.MESSAGE_FIELDS.unpack_from
        at = fastmcap.MESSAGE_DATA
        view = memoryview(data)
        for pos in items:
            if pos.__class__ is not int:  # a Schema or Channel record inside the chunk
                if isinstance(pos, Schema):
                    schemas[pos.id] = pos
                    stats.schemas[pos.name] = pos.encoding
                else:
                    channels[pos.id] = pos
                self._new_definition()
                continue
            length, cid, _, t = unpack(data, pos + 1)
            plan = plans.get(cid)
            if plan is None:
                ch = channels.get(cid)
                if ch is None:
                    self._invalid(f"message on undeclared channel {cid}")
                    continue
                plan = plans[cid] = self._plan(ch)
            if t < lo:
                continue
            if t < latest:
                late += 1
            else:
                latest = t
            kind, topic, robot, name, arg, enc, menc = plan
            if kind == skipped or t >= hi:
                continue
            a = pos + at
            b = pos + 9 + length
            if kind == ok:
                if t > _MAX_TIME_NS:
                    append(self._too_late(topic, t, robot, name))
                    continue
                try:
                    append(make(topic, t, arg(view[a:b]), "ok", robot, name))
                except (msgspec.DecodeError, RecursionError) as e:  # ValidationError included
                    append(self._failed(e, topic, t, robot, name, data[a:b]))
            elif kind == defer:
                if t > _MAX_TIME_NS:
                    append(self._too_late(topic, t, robot, name))
                    continue
                append(make(topic, t, None, "ok", robot, name, data=data[a:b]))
            elif kind == unknown:
                stats.unknown_topics[topic] = stats.unknown_topics.get(topic, 0) + 1
                append(make(topic, t, None, "unknown", robot, name, data=data[a:b], schema_data=arg,
                            schema_encoding=enc, message_encoding=menc))
            else:
                self._invalid(arg)
                append(make(topic, t, None, "invalid", robot, name, problem=arg))
        stats.out_of_order += late
        self._latest = latest
        return out

    # chunk skipping: a chunk none of whose messages this read keeps is not decompressed. Its
    # message index records (parsed by mcap) stand in for its messages in the statistics
    # (out-of-order counts); the summary stands in for its Schema and Channel records, so
    # a chunk is skipped only once every schema and channel the summary lists has been
    # declared; and only in a file whose data-section CRC matches (damage in a skipped chunk
    # would go unnoticed). Skipping pays where reading the index costs less than
    # decompressing the chunk: few messages, or large ones (images).
    # (measured on the 2-core machine of docs/performance.md, in ns)
    _SKIP_NS = 20_000         # holding a chunk and checking its index: a fixed part
    _INDEX_NS = 2000          # and mcap's parse of each message index entry or record
    _CHUNK_NS = 5000          # reading a chunk: a fixed part, a part per uncompressed byte
    _BYTE_NS = 2.5
    _MESSAGE_NS = 300         # and the lean walk's cost per unkept message

    def _skip_plan(self, f) -> Optional[dict]:
        """The chunks worth holding for a skip, by file offset, from a complete summary;
        None when there is nothing to skip (no filter, no summary, nothing cheap enough)."""
        if self.topics is None and self.robots is None and self.select is None and self.end_ns is None:
            return None
        at = f.tell()
        try:
            summary = _Summaries(f).get_summary()
        except Exception:  # noqa: BLE001 - no usable summary: no skipping
            summary = None
        finally:
            f.seek(at)
        if summary is None or not summary.chunk_indexes:
            return None
        by_offset = {ci.chunk_start_offset: ci for ci in summary.chunk_indexes}
        if len(by_offset) != len(summary.chunk_indexes):
            return None
        used = {cid for ci in summary.chunk_indexes for cid in ci.message_index_offsets}
        if not used <= set(summary.channels) or any(
                ch.schema_id and ch.schema_id not in summary.schemas for ch in summary.channels.values()):
            return None
        out = {}
        for off, ci in by_offset.items():
            k = len(ci.message_index_offsets)
            n = max(0, (ci.message_index_length - 15 * k) // 16)
            if k and self._SKIP_NS + self._INDEX_NS * (n + k) < (
                    self._CHUNK_NS + self._BYTE_NS * ci.uncompressed_size + self._MESSAGE_NS * n):
                out[off] = ci
        if not out or not fastmcap.data_section_intact(f):
            return None
        self._summary = summary
        self._declared_at = -1  # self._defs when every summary record was last seen declared
        return out

    def _may_skip(self, chunk: Chunk, offset: int):
        """The chunk's index when it says nothing in this chunk is kept, else None."""
        ci = self._skippable.get(offset)
        if ci is None or ci.compression != chunk.compression or ci.uncompressed_size != chunk.uncompressed_size \
                or ci.message_start_time != chunk.message_start_time or ci.message_end_time != chunk.message_end_time:
            return None
        if self._declared_at != self._defs:
            s = self._summary
            if any(self._schemas.get(i) != x for i, x in s.schemas.items()) or any(
                    self._channels.get(i) != x for i, x in s.channels.items()):
                return None
            self._declared_at = self._defs
        if all(self._kept(cid, ci.message_start_time) is False for cid in ci.message_index_offsets):
            return ci
        return None

    def _kept(self, cid: int, t: int) -> Optional[bool]:
        """False when no message of channel ``cid`` at or after ``t`` is kept; None when
        the channel is not declared."""
        ch = self._channels.get(cid)
        if ch is None:
            return None
        plan = self._plans.get(cid)
        if plan is None:
            plan = self._plans[cid] = self._plan(ch)
        return not (plan[0] == _SKIP or (self.end_ns is not None and t >= self.end_ns))

    def _skip(self, ci, indexes: list[MessageIndex]) -> bool:
        """Skip a held chunk if its message index records agree with its chunk index and say
        that nothing in it is kept; count its messages as ``_records`` would have."""
        ids = [mi.channel_id for mi in indexes]
        if len(set(ids)) != len(ids) or set(ids) != set(ci.message_index_offsets) or \
                sum(15 + 16 * len(mi.records) for mi in indexes) != ci.message_index_length:
            return False
        entries = sorted((off, t, mi.channel_id) for mi in indexes for t, off in mi.records)
        if len({e[0] for e in entries}) != len(entries) or any(
                not ci.message_start_time <= t <= ci.message_end_time or self._kept(cid, t) is not False
                for _, t, cid in entries):
            return False
        start, latest, late = self._start, self._latest, 0
        for _, t, _ in entries:  # file order, as _records counts them
            if start is not None and t < start:
                continue
            if t < latest:
                late += 1
            else:
                latest = t
        self.stats.out_of_order += late
        self._latest = latest
        self.chunks["skipped"] += 1
        return True

    # -- typed messages -------------------------------------------------------------------
    def _invalid(self, problem: str) -> None:
        self.stats.invalid += 1
        if len(self.stats.invalid_examples) < 5:
            self.stats.invalid_examples.append(problem)

    def _typed(self, schema: Schema | None, ch: Channel, msg: Message) -> Optional[LogMessage]:
        topic = ch.topic
        info, robot, kept = self._channel(topic)
        if not kept:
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
        if msg.log_time > _MAX_TIME_NS:
            return self._too_late(topic, msg.log_time, robot, name)
        try:
            rec = decode(rtype, msg.data)
        except (msgspec.DecodeError, RecursionError) as e:  # ValidationError included
            return self._failed(e, topic, msg.log_time, robot, name, msg.data)
        return LogMessage(record=rec, status="ok", **common)

    def _too_late(self, topic: str, t: int, robot: Optional[int], name: str) -> LogMessage:
        """MCAP's log time is unsigned 64-bit; offnao's times (ticks, Rerun, video) are signed."""
        problem = f"{topic}@{t}: log time beyond 2^63 - 1 ns (the year 2262)"
        self._invalid(problem)
        return LogMessage(topic=topic, log_time_ns=t, record=None, status="invalid", robot=robot,
                          schema_name=name, problem=problem)

    def _failed(self, e: Exception, topic: str, t: int, robot: Optional[int], name: str,
                data: bytes) -> LogMessage:
        """The invalid message a decoding error makes, counted."""
        if isinstance(e, RecursionError):      # e.g. an unknown field nested thousands deep
            problem = f"{topic}@{t}: nested too deeply to decode"
        else:
            problem = f"{topic}@{t}: {e}"
        if isinstance(e, msgspec.ValidationError):
            # a null number is a field's (`... - at `$.x``); a null body is not a number
            if "got `null`" in str(e) and "at `$" in str(e):
                self.stats.null_numbers += 1
        elif _NON_JSON_NUMBER.search(data):  # a foreign writer's NaN / Infinity
            self.stats.null_numbers += 1
            problem += " (NaN or Infinity is not a JSON number)"
        self._invalid(problem)
        return LogMessage(topic=topic, log_time_ns=t, record=None, status="invalid", robot=robot,
                          schema_name=name, problem=problem)

    def decoded(self, msg: LogMessage) -> Optional[r.Record]:
        """The record of a message handed over undecoded (``deferred``), or None when it does
        not decode: then it is counted (``stats.invalid``, its problem) exactly as if it had
        failed while being read."""
        if msg.record is not None:
            return msg.record
        try:
            return self._late[msg.topic](msg.data)
        except (msgspec.DecodeError, RecursionError) as e:
            self._failed(e, msg.topic, msg.log_time_ns, msg.robot, msg.schema_name, msg.data)
            return None

    def __iter__(self) -> Iterator[LogMessage]:
        # Messages wait in ``buf`` while they come in log-time order (the common case; the
        # oldest is on the left, and it is the heap's minimum): the first one out of order
        # turns the buffer into the heap. ``stats.messages`` counts what entered either.
        window = self.reorder_window
        stats = self.stats
        typed = self._typed
        buf: deque[LogMessage] = deque()
        append, popleft = buf.append, buf.popleft
        heap: Optional[list[tuple[int, int, LogMessage]]] = None
        full = False
        tail = -1
        out = None
        last = None
        n = 0
        for item in self._records():
            if item.__class__ is list:
                batch = item
            else:
                lm = typed(*item)
                if lm is None:
                    continue
                batch = (lm,)
            for lm in batch:
                stats.messages += 1
                t = lm.log_time_ns
                if heap is None:
                    if t >= tail:
                        tail = t
                        append(lm)
                        if full:
                            out = popleft()
                            yield out
                        elif len(buf) > window:
                            full = True
                            out = popleft()
                            yield out
                        continue
                    last = None if out is None else out.log_time_ns  # the latest yielded
                    heap = [(m.log_time_ns, i, m) for i, m in enumerate(buf)]  # sorted: a heap
                    n = len(heap)
                    buf.clear()
                n += 1
                heapq.heappush(heap, (t, n, lm))
                if len(heap) > window:
                    t, _, out = heapq.heappop(heap)
                    if last is not None and t < last:
                        stats.non_monotonic += 1
                    last = t if last is None else max(last, t)
                    yield out
        while buf:
            yield popleft()
        while heap:
            t, _, out = heapq.heappop(heap)
            if last is not None and t < last:
                stats.non_monotonic += 1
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
                for md in _Summaries(f).iter_metadata():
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
            summary = _Summaries(f).get_summary()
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
