"""Sequential scan of an MCAP file that tolerates a missing summary, footer or tail.

Used by the reader when a file has no footer (a recording killed with -9) and by
``recover``.  It walks the top-level records; a record whose length runs past the end
of the file ends the scan (the truncated tail), a chunk that fails to decompress or
whose CRC does not match is skipped and counted.
"""

from __future__ import annotations

import mmap
import struct
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path
from typing import Iterator

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Header, Message, Metadata, Schema
from mcap.stream_reader import breakup_chunk

from .errors import BagFormatError

__all__ = ["ScanResult", "scan_mcap", "MAGIC"]

MAGIC = b"\x89MCAP0\r\n"
_REC = struct.Struct("<BQ")


@dataclass
class ScanResult:
    profile: str = ""
    library: str = ""
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    metadata: list[Metadata] = field(default_factory=list)
    complete_chunks: int = 0
    bad_chunks: int = 0
    messages: int = 0
    has_footer: bool = False
    data_end: int = 0       # offset just after the last complete record
    file_size: int = 0

    @property
    def truncated_bytes(self) -> int:
        return self.file_size - self.data_end


def _stream(body: bytes) -> ReadDataStream:
    return ReadDataStream(BytesIO(body))


def scan_mcap(path: Path, result: ScanResult) -> Iterator[Message]:
    """Yield every message of every complete chunk (and unchunked messages) in file order,
    filling ``result`` with schemas, channels, metadata and counts as it goes."""
    try:
        f = open(path, "rb")
    except OSError as exc:
        raise BagFormatError(f"cannot open {path}: {exc.strerror or exc}") from None
    with f:
        size = f.seek(0, 2)
        result.file_size = size
        if size < len(MAGIC):
            raise BagFormatError(f"{path} is not an MCAP file (too short: {size} bytes)")
        buf = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)
        try:
            if buf[:8] != MAGIC:
                raise BagFormatError(f"{path} is not an MCAP file (bad magic {bytes(buf[:8])!r})")
            pos = 8
            result.data_end = pos
            while pos + 9 <= size:
                opcode, length = _REC.unpack_from(buf, pos)
                end = pos + 9 + length
                if end > size:
                    break  # truncated record: the tail of a killed recording
                body = bytes(buf[pos + 9:end])
                pos = end
                if opcode == Opcode.HEADER:
                    header: Header = Header.read(_stream(body))
                    result.profile = header.profile
                    result.library = header.library
                elif opcode == Opcode.SCHEMA:
                    s: Schema = Schema.read(_stream(body))
                    result.schemas[s.id] = s
                elif opcode == Opcode.CHANNEL:
                    c: Channel = Channel.read(_stream(body))
                    result.channels[c.id] = c
                elif opcode == Opcode.MESSAGE:
                    result.messages += 1
                    yield Message.read(_stream(body), length)
                elif opcode == Opcode.METADATA:
                    result.metadata.append(Metadata.read(_stream(body)))
                elif opcode == Opcode.CHUNK:
                    try:
                        records = breakup_chunk(Chunk.read(_stream(body)), validate_crc=True)
                    except Exception:  # corrupt chunk: decompression or CRC failure
                        result.bad_chunks += 1
                        result.data_end = pos
                        continue
                    result.complete_chunks += 1
                    for rec in records:
                        if isinstance(rec, Schema):
                            result.schemas[rec.id] = rec
                        elif isinstance(rec, Channel):
                            result.channels[rec.id] = rec
                        elif isinstance(rec, Message):
                            result.messages += 1
                            yield rec
                elif opcode == Opcode.FOOTER:
                    result.has_footer = True
                    result.data_end = pos + len(MAGIC) if buf[pos:pos + len(MAGIC)] == MAGIC else pos
                    break
                result.data_end = pos
        finally:
            buf.close()
