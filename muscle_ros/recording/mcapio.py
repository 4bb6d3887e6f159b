"""Low-level helpers of the bag writer around the ``mcap`` library's Writer."""

from __future__ import annotations

import os
from enum import Enum

from mcap.data_stream import RecordBuilder
from mcap.writer import CompressionType, Writer

from .errors import RecordingInputError

__all__ = ["Compression", "FdStream", "PackedChunkIndexes", "pack_chunk_indexes"]


class PackedChunkIndexes:
    """Stands in for the mcap Writer's list of ChunkIndex records: the same records, already
    serialised into one bytearray (~130 B per chunk instead of ~750 B of Python objects)."""

    __slots__ = ("data",)

    def __init__(self) -> None:
        self.data = bytearray()

    def write(self, builder: RecordBuilder) -> None:
        builder.write(bytes(self.data))


def pack_chunk_indexes(mcap: Writer) -> None:
    """Serialise the ChunkIndex records the Writer has collected so far into one
    PackedChunkIndexes (its ``finish`` then writes the identical bytes).  Reaches into the
    Writer's private list (mcap 1.x); with any other layout it does nothing, and memory
    stays bounded by file splitting alone."""
    indexes = getattr(mcap, "_Writer__chunk_indices", None)
    if not isinstance(indexes, list) or not indexes:
        return
    packed = indexes[0] if isinstance(indexes[0], PackedChunkIndexes) else None
    start = 1 if packed is not None else 0
    if start == len(indexes):
        return
    if packed is None:
        packed = PackedChunkIndexes()
    b = RecordBuilder()
    for idx in indexes[start:]:
        if not hasattr(idx, "message_index_offsets"):
            return  # not a ChunkIndex: an mcap version this was not written for
        idx.write(b)
    packed.data += b.end()
    indexes[:] = [packed]


class Compression(Enum):
    ZSTD = "zstd"
    LZ4 = "lz4"
    NONE = "none"

    @classmethod
    def parse(cls, value: "str | Compression") -> "Compression":
        if isinstance(value, cls):
            return value
        try:
            return cls(str(value).lower())
        except ValueError:
            raise RecordingInputError("compression", value, "one of zstd, lz4, none") from None

    def mcap_type(self) -> CompressionType:
        return {Compression.ZSTD: CompressionType.ZSTD, Compression.LZ4: CompressionType.LZ4,
                Compression.NONE: CompressionType.NONE}[self]


class FdStream:
    """Unbuffered file stream for the mcap Writer: every write goes to the kernel."""

    def __init__(self, fd: int) -> None:
        self.fd = fd
        self.pos = 0

    def write(self, data: bytes) -> int:
        view = memoryview(data)
        while view:
            n = os.write(self.fd, view)
            view = view[n:]
            self.pos += n
        return len(data)

    def tell(self) -> int:
        return self.pos

    def flush(self) -> None:
        pass
