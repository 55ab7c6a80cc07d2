"""The lean MCAP message path: what ``LogReader(fast=True)`` adds to mcap's own reader.

mcap (``mcap.stream_reader``) stays the parser of every record of the file. Two things are
done faster here, each only where its result is provably the one mcap's path gives, and
handed back to mcap otherwise:

- a chunk's records: the chunk is decompressed with the very call mcap's ``breakup_chunk``
  makes, then its Message records (MCAP spec: opcode 0x05, u64 length, u16 channel_id,
  u32 sequence, u64 log_time, u64 publish_time, data) are found with ``struct.unpack_from``
  on the bytes instead of one ``Message`` object per record. Schema and Channel records in
  the chunk are parsed by mcap's ``Schema.read`` / ``Channel.read``. ``frame`` returns None
  (the caller then uses ``breakup_chunk``) for anything but the plain case: a record that
  runs past the chunk's end, a message shorter than its fixed fields, a compression other
  than zstd / lz4 / none, a missing compression library, a Schema or Channel mcap cannot
  parse.
- Message Index records at the top level (one per channel per chunk) are passed over
  without building a ``MessageIndex`` when mcap's parse of one would consume exactly its
  length, which is all the reader would have done with it (it ignores them). When the
  reader asks for them (``keep_indexes``: deciding whether a chunk can be skipped), mcap
  parses them as usual.

Chunk CRCs are not verified, on either path (mcap's default, ``validate_crc=False``).
``data_section_intact`` checks the data section's CRC (the DataEnd record's), which the
reader requires before it skips any chunk unread: damage inside a skipped chunk would
otherwise go unnoticed where mcap's path reports it.
"""

from __future__ import annotations

import os
import struct
import zlib
from io import BytesIO
from typing import Optional, Union

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.reader import FOOTER_SIZE
from mcap.records import Channel, Chunk, DataEnd, Footer, Schema
from mcap.stream_reader import MAGIC_SIZE, StreamReader

try:  # the libraries mcap's own breakup_chunk uses, imported the same way
    import lz4.frame as _lz4
except ImportError:  # pragma: no cover - lz4 is a dependency of mcap's extras
    _lz4 = None
try:
    import zstandard as _zstd
except ImportError:  # pragma: no cover
    _zstd = None

_RECORD = struct.Struct("<BQ")            # opcode, length
MESSAGE_FIELDS = struct.Struct("<QHIQ")   # unpacked at a record's offset + 1: length, channel_id, sequence, log_time
MESSAGE_DATA = 1 + 8 + 2 + 4 + 8 + 8      # a message's data starts this far into its record
_MESSAGE_FIXED = 2 + 4 + 8 + 8            # the fields before the data
_MESSAGE, _CHANNEL, _SCHEMA = int(Opcode.MESSAGE), int(Opcode.CHANNEL), int(Opcode.SCHEMA)


def chunk_bytes(chunk: Chunk) -> Optional[bytes]:
    """The chunk's uncompressed records, by the call mcap's ``get_chunk_data_stream`` makes
    (so a damaged chunk raises what mcap raises); None where this path does not go."""
    if chunk.compression == "zstd":
        return None if _zstd is None else _zstd.decompress(chunk.data, chunk.uncompressed_size)
    if chunk.compression == "lz4":
        return None if _lz4 is None else _lz4.decompress(chunk.data)
    if chunk.compression == "":
        return chunk.data
    return None  # mcap reads an unknown compression as raw bytes: leave that to mcap


def frame(data: bytes) -> Optional[list[Union[int, Schema, Channel]]]:
    """The records of a decompressed chunk in order: the offset of each Message record, and
    the parsed Schema and Channel records; records of other opcodes are dropped, as mcap
    drops them. None where mcap's ``breakup_chunk`` would not read exactly these (then the
    caller uses it and gets its records or its exception)."""
    size = len(data)
    items: list[Union[int, Schema, Channel]] = []
    unpack = _RECORD.unpack_from
    stream = None
    pos = 0
    while pos < size:
        if pos + 9 > size:
            return None
        op, length = unpack(data, pos)
        end = pos + 9 + length
        if op == _MESSAGE:
            if length < _MESSAGE_FIXED or end > size:
                return None
            items.append(pos)
        elif op == _CHANNEL or op == _SCHEMA:
            if stream is None:
                buf = BytesIO(data)
                stream = ReadDataStream(buf)
            buf.seek(pos + 9)
            before = stream.count
            try:
                items.append(Channel.read(stream) if op == _CHANNEL else Schema.read(stream))
            except Exception:  # noqa: BLE001 - mcap raises it again on its own path
                return None
            # breakup_chunk continues where the parse stopped, not at the record's length
            end = pos + 9 + (stream.count - before)
        elif end > size:
            return None
        pos = end
    return items


class LeanStreamReader(StreamReader):
    """mcap's StreamReader that passes over Message Index records unparsed (see the module
    docstring) unless ``keep_indexes`` is set, and notes each chunk's file offset in
    ``chunk_offset``. ``f`` is the file it reads, with a ``size``."""

    def __init__(self, f, **kwargs) -> None:
        super().__init__(f, **kwargs)
        self._file = f
        self.keep_indexes = False
        self.chunk_offset = -1

    def _read_record(self, opcode: int, length: int):
        f = self._file
        if opcode == Opcode.MESSAGE_INDEX and not self.keep_indexes and length >= 6:
            at = f.tell()
            if at + length <= f.size:
                head = f.read(6)
                f.seek(at)
                (records_length,) = struct.unpack_from("<I", head, 2)
                # MessageIndex.read takes 6 bytes, then 16 at a time until records_length is covered
                if 6 + 16 * -(-records_length // 16) <= length:
                    self._stream.read(length)
                    return None
        elif opcode == Opcode.CHUNK:
            self.chunk_offset = f.tell() - 9
        return super()._read_record(opcode, length)


def data_section_intact(f) -> bool:
    """Whether the file's data section has a CRC (DataEnd's ``data_section_crc``, written
    with mcap's ``enable_data_crcs``) and its bytes match it. The DataEnd record is found
    just before the summary the footer points to; anything else is "not known intact".
    ``f``'s position is restored."""
    at = f.tell()
    try:
        f.seek(-(FOOTER_SIZE + MAGIC_SIZE), os.SEEK_END)
        footer = next(StreamReader(f, skip_magic=True).records)
        end = footer.summary_start - 13  # a DataEnd record: opcode, length 4, u32 crc
        if not isinstance(footer, Footer) or end < MAGIC_SIZE:
            return False
        f.seek(end)
        data_end = next(StreamReader(f, skip_magic=True).records)
        if not isinstance(data_end, DataEnd) or data_end.data_section_crc == 0:
            return False
        f.seek(0)
        crc, left = 0, end
        while left > 0:
            block = f.read(min(left, 1 << 20))
            if not block:
                return False
            crc = zlib.crc32(block, crc)
            left -= len(block)
        return crc == data_end.data_section_crc
    except Exception:  # noqa: BLE001 - unreadable: not known intact
        return False
    finally:
        f.seek(at)
