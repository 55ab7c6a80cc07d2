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

import os
import re
import struct
from typing import Callable, Iterable, Iterator, Optional

import msgspec
from mcap.exceptions import McapError
from mcap.records import Channel, Chunk, Message, MessageIndex, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk

from replay.core import records as r
from replay.core import topics as tp
from replay.core.errors import LogError
from replay.io import fastmcap
from replay.io.formats import MCAP_MAGIC, PathLike
from replay.io.mcapfile import (
    BoundedFile,
    CachedSummaries,
    check_magic,
    check_size,
    describe,
    expand_chunks,
    is_decompression_error,
    is_truncation,
    read_metadata,
    summary_counts,
)
from replay.io.message import DECODERS, LogMessage, ReadStats, decode
from replay.io.reorder import in_log_time_order
from replay.io.skipping import ChunkSkipping

__all__ = ["LogMessage", "LogReader", "MCAP_MAGIC", "PathLike", "ReadStats", "decode", "read_metadata",
           "summary_counts"]

_MAX_TIME_NS = 2 ** 63 - 1
_NON_JSON_NUMBER = re.compile(rb'[:\[,]\s*-?(?:NaN|Infinity)\s*[,\]}]')

_OK, _SKIP, _UNKNOWN, _MISMATCH, _DEFER = range(5)  # what a channel's messages become (LogReader._plan)


def _fast_default() -> bool:
    return os.environ.get("OFFNAO_FAST_READ", "1").strip().lower() not in ("0", "false", "no", "off")



class LogReader(ChunkSkipping):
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
                check_magic(f, self.path)
        except OSError as e:
            raise LogError(f"{self.path}: cannot open ({e.strerror or e})") from None

    # -- raw records --------------------------------------------------------------------
    def _records(self) -> Iterator:
        """(schema, channel, message) triples in file order; on the lean path also lists of
        LogMessages already typed (one per chunk)."""
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        with open(self.path, "rb") as raw:
            f = BoundedFile(raw)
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
                records = expand_chunks(reader.records)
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
                if is_truncation(e) and self._ends_mid_record(f):
                    self.stats.truncated = True
                    self.stats.truncation = describe(e)
                    return
                raise LogError(f"{self.path}: corrupt MCAP record ({describe(e)})") from None
            except (UnicodeDecodeError, ValueError, KeyError, IndexError, OverflowError) as e:
                # mcap leaks these on cut strings and lengths; a cut file ends mid-record
                if self._ends_mid_record(f):
                    self.stats.truncated = True
                    self.stats.truncation = describe(e)
                    return
                raise LogError(f"{self.path}: corrupt MCAP record ({describe(e)})") from None
            except Exception as e:  # zstd/lz4 errors on a cut or damaged chunk
                if is_decompression_error(e):
                    if self._ends_mid_record(f):
                        self.stats.truncated = True
                        self.stats.truncation = describe(e)
                        return
                    raise LogError(f"{self.path}: corrupt chunk ({describe(e)})") from None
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
            summary = CachedSummaries(f).get_summary()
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
            for md in CachedSummaries(f).iter_metadata():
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
                check_size(rec)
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
        dec = DECODERS.get(rtype)
        if dec is None:
            dec = DECODERS[rtype] = msgspec.json.Decoder(rtype)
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
        return in_log_time_order(self._batches(), self.reorder_window, self.stats)

    def _batches(self) -> Iterator:
        """The typed messages in file order: the lean path's lists (one per chunk), else one
        at a time."""
        typed = self._typed
        for item in self._records():
            if item.__class__ is list:
                yield item
            else:
                lm = typed(*item)
                if lm is not None:
                    yield (lm,)
