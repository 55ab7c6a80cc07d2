"""MCAP files below the reader's messages: the magic check, chunks checked before they are
expanded, a file that never reads past its end and counts its own position, each file's
summary parsed once per process, how a read error is told apart (a cut, a damaged chunk),
and the metadata and message counts a summary holds (replay.io.reader reads the messages)."""

from __future__ import annotations

import os
import struct
from typing import IO, Iterable, Iterator, Optional

from mcap.exceptions import McapError
from mcap.reader import FOOTER_SIZE, SeekingReader
from mcap.records import Chunk, Message, Metadata
from mcap.stream_reader import MAGIC_SIZE, StreamReader, breakup_chunk
from mcap.summary import Summary

from replay.core.errors import LogError
from replay.io.formats import MCAP_MAGIC, PathLike


def check_magic(stream: IO[bytes], path: str) -> None:
    head = stream.read(len(MCAP_MAGIC))
    stream.seek(0)
    if head != MCAP_MAGIC:
        if not head:
            raise LogError(f"{path}: empty file, not an MCAP log")
        raise LogError(f"{path}: not an MCAP file (bad magic bytes)")


class CorruptChunk(McapError):
    """A chunk whose sizes disagree: decompressing it would trust a corrupt length."""


def expand_chunks(records: Iterable) -> Iterator:
    """The records of a stream with each chunk replaced by the records inside it.

    mcap's own expansion trusts the size in the compressed frame's header, which lz4 and
    zstd allocate up front: one flipped byte there is a MemoryError. Check that it agrees
    with the chunk record's ``uncompressed_size`` first.
    """
    for rec in records:
        if not isinstance(rec, Chunk):
            yield rec
            continue
        check_size(rec)
        yield from breakup_chunk(rec, validate_crc=False)


def check_size(rec: Chunk) -> None:
    declared = None
    if rec.compression == "lz4":
        import lz4.frame
        declared = lz4.frame.get_frame_info(rec.data).get("content_size") or None
    elif rec.compression == "zstd":
        import zstandard
        declared = zstandard.frame_content_size(rec.data)
        declared = None if declared < 0 else declared
    if declared is not None and declared != rec.uncompressed_size:
        raise CorruptChunk(f"chunk at log time {rec.message_start_time} says "
                            f"{rec.uncompressed_size} bytes uncompressed, its data {declared}")


class BoundedFile:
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


SUMMARIES: dict[tuple, Summary] = {}   # this process's parsed summaries, by file identity (CachedSummaries)
SUMMARIES_KEPT = 4


class CachedSummaries(SeekingReader):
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
        hit = SUMMARIES.get(self._key) if self._key is not None else None
        if hit is not None:
            return hit
        summary = super().get_summary()
        if summary is not None and self._key is not None:
            while len(SUMMARIES) >= SUMMARIES_KEPT:
                SUMMARIES.pop(next(iter(SUMMARIES)))
            SUMMARIES[self._key] = summary
        return summary


def describe(e: BaseException) -> str:
    text = str(e).strip().splitlines()[0] if str(e).strip() else ""
    return f"{type(e).__name__}: {text}" if text else type(e).__name__


def is_truncation(e: BaseException) -> bool:
    return isinstance(e, (EOFError, struct.error)) or type(e).__name__ == "EndOfFile"


def is_decompression_error(e: BaseException) -> bool:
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
            f = BoundedFile(raw)
            try:
                for md in CachedSummaries(f).iter_metadata():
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
            summary = CachedSummaries(f).get_summary()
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
