"""``McapFile``: one MCAP file written straight to a file descriptor, chunked, indexed.

Why not the ``mcap`` library's Writer: it builds every record through a ``BytesIO`` (a
Python call per field, the chunk buffer copied as it grows, then copied again into the
chunk record), ~15 µs of the GIL per message.  A 700-muscle group writes ~250 kB in eight
messages a tick; its bag writer thread then held the GIL for ~15 % of the time and, since
the loop thread's numpy calls release and retake the GIL, every such call waited for it
(a 700-muscle recording published 45 % of its ticks).  Here a message is packed into the
chunk buffer, a ``bytearray`` kept from chunk to chunk: its 31-byte record head by
``pack_into``, its data by one copy (~30 µs of the GIL for a 123 kB message).  A chunk is
then the compressor, the CRC and ``os.writev`` over that buffer, which all run without the
GIL.  (Joining the messages into a fresh 4 MiB ``bytes`` per chunk held the GIL for 0.2 ms
at best and 3-6 ms when the allocation faulted its pages in: a late tick each time.)

The hot records (Message, Chunk, MessageIndex, ChunkIndex) are packed here, field by
field as the MCAP spec (https://mcap.dev/spec) and ``mcap.records`` write them (a test
compares the bytes); the rest (header, schema, channel, metadata, statistics, summary
offsets, footer) are ``mcap.records`` themselves.  Schemas and channels are written in the
data section outside chunks, before any message that uses them (the spec allows both; a
file cut anywhere keeps them).  Chunk indexes are kept packed (~130 B a chunk).
"""

from __future__ import annotations

import os
import struct
import zlib
from array import array
from typing import Callable, Mapping

from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (Channel, DataEnd, Footer, Header, McapRecord, Metadata, MetadataIndex, Schema,
                          Statistics, SummaryOffset)

__all__ = ["MAGIC", "McapFile", "compressor"]

MAGIC = b"\x89MCAP0\r\n"
# Message record head: opcode, record length, channel id, sequence, log time, publish time
_MSG = struct.Struct("<BQHIQQ")
_MSG_FIXED = 2 + 4 + 8 + 8
# Chunk record up to its records: opcode, length, start, end, uncompressed size, crc, compression
_CHUNK = struct.Struct("<BQQQQI")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_MSG_INDEX = struct.Struct("<BQHI")     # opcode, length, channel id, byte length of the entries


def compressor(name: str) -> Callable[[memoryview], "bytes | memoryview"]:
    """The chunk compressor of MCAP compression ``name`` ("zstd", "lz4" or "" for none: the
    records themselves); both libraries release the GIL while they compress."""
    if name == "zstd":
        import zstandard

        return zstandard.ZstdCompressor(level=3).compress    # level 3: zstandard.compress, as mcap
    if name == "lz4":
        import lz4.frame

        compress: Callable[[memoryview], bytes] = lz4.frame.compress
        return compress
    if name == "":
        return _same
    raise ValueError(f"MCAP compression {name!r}: zstd, lz4 or '' (none)")


def _same(records: memoryview) -> memoryview:
    return records


def _record(rec: McapRecord) -> bytes:
    b = RecordBuilder()
    rec.write(b)
    return bytes(b.end())


def _string(s: str) -> bytes:
    raw = s.encode("utf-8")
    return _U32.pack(len(raw)) + raw


class McapFile:
    """An MCAP file on ``fd`` (opened for writing, at offset 0).  Not thread-safe: one thread
    writes.  ``pos``: bytes written so far (the file's size).  OSError from any call means the
    file is incomplete (``recover`` rebuilds it from its complete chunks)."""

    def __init__(self, fd: int, compression: str = "zstd", chunk_size: int = 4 * 1024 * 1024,
                 profile: str = "ros2", library: str = "") -> None:
        self.fd = fd
        self.pos = 0
        self._compress = compressor(compression)
        self._comp = _string(compression)
        self.chunk_size = chunk_size
        self._schemas: dict[int, bytes] = {}          # id -> record (repeated in the summary)
        self._channels: dict[int, bytes] = {}
        self._counts: dict[int, int] = {}             # channel id -> messages in the file
        self._metadata_index = bytearray()
        self._chunk_index = bytearray()
        self.message_count = 0
        self.chunk_count = 0
        self._metadata_count = 0
        self._start = 0
        self._end = 0
        self._buf = bytearray(chunk_size + 64 * 1024)   # the open chunk's records, kept
        self._view = memoryview(self._buf)
        self._reset_chunk()
        self._write(MAGIC + _record(Header(profile=profile, library=library)))

    # ------------------------------------------------------------------ data section
    def _write(self, *parts: "bytes | memoryview") -> None:
        """Every byte of ``parts`` to the file (os.writev: no join, no GIL while the kernel copies)."""
        views = [memoryview(p) for p in parts if len(p)]
        while views:
            n = os.writev(self.fd, views)
            self.pos += n
            while views and n >= len(views[0]):
                n -= len(views[0])
                views.pop(0)
            if n:
                views[0] = views[0][n:]

    def add_schema(self, schema_id: int, name: str, encoding: str, data: bytes) -> None:
        rec = _record(Schema(id=schema_id, name=name, encoding=encoding, data=data))
        self._schemas[schema_id] = rec
        self._write(rec)

    def add_channel(self, channel_id: int, schema_id: int, topic: str, message_encoding: str,
                    metadata: Mapping[str, str]) -> None:
        rec = _record(Channel(id=channel_id, schema_id=schema_id, topic=topic,
                              message_encoding=message_encoding, metadata=dict(metadata)))
        self._channels[channel_id] = rec
        self._counts.setdefault(channel_id, 0)
        self._write(rec)

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        rec = _record(Metadata(name=name, metadata=dict(data)))
        self._metadata_index += _record(MetadataIndex(offset=self.pos, length=len(rec), name=name))
        self._metadata_count += 1
        self._write(rec)

    # ------------------------------------------------------------------ messages and chunks
    def _reset_chunk(self) -> None:
        self._size = 0                                 # bytes of the open chunk in _buf
        self._index: dict[int, array[int]] = {}        # channel id -> (log time, offset) pairs
        self._chunk_start = 0
        self._chunk_end = 0

    def add_message(self, channel_id: int, sequence: int, log_time: int, publish_time: int, data: bytes) -> None:
        """One message into the open chunk (closed once it holds ``chunk_size`` bytes)."""
        if not self._size:
            self._chunk_start = self._chunk_end = log_time
        elif log_time < self._chunk_start:
            self._chunk_start = log_time
        if log_time > self._chunk_end:
            self._chunk_end = log_time
        index = self._index.get(channel_id)
        if index is None:
            index = self._index[channel_id] = array("Q")
        index.append(log_time)
        index.append(self._size)
        at = self._size
        end = at + 9 + _MSG_FIXED + len(data)
        if end > len(self._buf):                       # does not fit (a message larger than the slack)
            self._view.release()
            self._buf.extend(bytes(end - len(self._buf)))
            self._view = memoryview(self._buf)
        _MSG.pack_into(self._buf, at, Opcode.MESSAGE, _MSG_FIXED + len(data), channel_id, sequence,
                       log_time, publish_time)
        self._view[at + 9 + _MSG_FIXED:end] = data
        self._size = end
        self._counts[channel_id] += 1
        if self.message_count == 0:
            self._start = self._end = log_time
        else:
            self._start = min(self._start, log_time)
            self._end = max(self._end, log_time)
        self.message_count += 1
        if self._size >= self.chunk_size:
            self.flush()

    def flush(self) -> None:
        """Write the open chunk (if it holds a message) and its message indexes."""
        if not self._size:
            return
        size = self._size
        with self._view[:size] as records:     # released before the buffer may grow again
            data = self._compress(records)     # GIL released
            crc = zlib.crc32(records)          # GIL released
            compressed = len(data)
            length = 8 + 8 + 8 + 4 + len(self._comp) + 8 + compressed
            head = _CHUNK.pack(Opcode.CHUNK, length, self._chunk_start, self._chunk_end, size, crc)
            chunk_start = self.pos
            # message indexes after the chunk: one per channel in it, (log time, offset) pairs
            index_parts: list[bytes] = []
            offsets: list[bytes] = []
            at = chunk_start + 9 + length
            for cid, pairs in self._index.items():
                entries = pairs.tobytes()
                rec = _MSG_INDEX.pack(Opcode.MESSAGE_INDEX, 2 + 4 + len(entries), cid, len(entries)) + entries
                offsets.append(struct.pack("<HQ", cid, at))
                index_parts.append(rec)
                at += len(rec)
            index_length = at - (chunk_start + 9 + length)
            self._write(head, self._comp, _U64.pack(compressed), data, *index_parts)
            del data                           # (the records themselves when not compressed)
        body = (struct.pack("<QQQQ", self._chunk_start, self._chunk_end, chunk_start, 9 + length)
                + _U32.pack(10 * len(offsets)) + b"".join(offsets) + _U64.pack(index_length)
                + self._comp + struct.pack("<QQ", compressed, size))
        self._chunk_index += struct.pack("<BQ", Opcode.CHUNK_INDEX, len(body)) + body
        self.chunk_count += 1
        self._reset_chunk()

    # ------------------------------------------------------------------ end
    def finish(self) -> None:
        """The open chunk, DataEnd, the summary (schemas, channels, statistics, chunk and metadata
        indexes, summary offsets), the footer and the closing magic.  The fd stays open."""
        self.flush()
        self._write(_record(DataEnd(data_section_crc=0)))     # 0: no data section CRC (as mcap's default)
        summary_start = self.pos
        groups = [(Opcode.SCHEMA, b"".join(self._schemas.values())),
                  (Opcode.CHANNEL, b"".join(self._channels.values())),
                  (Opcode.STATISTICS, _record(Statistics(
                      message_count=self.message_count, schema_count=len(self._schemas),
                      channel_count=len(self._channels), attachment_count=0,
                      metadata_count=self._metadata_count, chunk_count=self.chunk_count,
                      message_start_time=self._start, message_end_time=self._end,
                      channel_message_counts=dict(self._counts)))),
                  (Opcode.CHUNK_INDEX, bytes(self._chunk_index)),
                  (Opcode.ATTACHMENT_INDEX, b""),
                  (Opcode.METADATA_INDEX, bytes(self._metadata_index))]
        summary = bytearray()
        offsets = bytearray()
        for opcode, data in groups:
            offsets += _record(SummaryOffset(group_opcode=opcode, group_start=summary_start + len(summary),
                                             group_length=len(data)))
            summary += data
        offset_start = summary_start + len(summary)
        summary += offsets
        footer_head = struct.pack("<BQQQ", Opcode.FOOTER, 8 + 8 + 4, summary_start, offset_start)
        crc = zlib.crc32(footer_head, zlib.crc32(summary))
        footer = _record(Footer(summary_start=summary_start, summary_offset_start=offset_start, summary_crc=crc))
        self._write(bytes(summary), footer, MAGIC)
