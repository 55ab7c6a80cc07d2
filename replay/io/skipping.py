"""Chunk skipping for ``replay.io.reader.LogReader``: the chunks a filtered read need not
decompress, decided from the summary's chunk indexes and each chunk's message index records."""

from __future__ import annotations

from typing import Optional

from mcap.records import Chunk, MessageIndex

from replay.io import fastmcap
from replay.io.mcapfile import CachedSummaries


class ChunkSkipping:
    """The skip decisions of LogReader (a mixin: they read the reader's filters, its declared
    schemas and channels, its plans through ``_kept``, and count into its statistics)."""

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
            summary = CachedSummaries(f).get_summary()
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
