"""McapFile -> mcap's own reader (CRCs checked) and mcap.records: the records it packs itself
(Message, Chunk, MessageIndex, ChunkIndex) are byte for byte what ``mcap.records`` writes, and
every index points at what it indexes."""

from __future__ import annotations

import os
import struct
from io import BytesIO

import pytest
import zstandard
from mcap.data_stream import ReadDataStream, RecordBuilder
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Chunk, ChunkIndex, Message, MessageIndex
from mcap.stream_reader import breakup_chunk

from muscle_ros.recording.mcapfile import MAGIC, McapFile, compressor

T0 = 1_700_000_000_000_000_000


def _mcap_bytes(rec) -> bytes:
    b = RecordBuilder()
    rec.write(b)
    return bytes(b.end())


def _record_at(raw: bytes, at: int) -> tuple[int, bytes]:
    opcode, length = struct.unpack_from("<BQ", raw, at)
    return opcode, raw[at:at + 9 + length]


def _write(path, compression: str, n: int = 900, chunk_size: int = 4096,
           big: int = 0) -> list[tuple[int, int, int, int, bytes]]:
    """n messages over 3 channels (one message out of time order per 50; with ``big``, every
    ``big``-th message 150 kB, more than the chunk buffer holds), file closed."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
    f = McapFile(fd, compression, chunk_size, profile="ros2", library="test")
    f.add_schema(1, "std_msgs/msg/Float64", "ros2msg", b"float64 data")
    for c in (1, 2, 3):
        f.add_channel(c, 1, f"/t{c}", "cdr", {"k": str(c)})
    f.add_metadata("muscle_ros", {"form": "M1_I_A1"})
    sent = []
    for i in range(n):
        c = 1 + i % 3
        log = T0 + i * 1000 - (700 if i % 50 == 49 else 0)
        data = struct.pack("<4sd", b"\x00\x01\x00\x00", float(i)) + bytes(i % 7)
        if big and i % big == 0:
            data += os.urandom(150_000)
        f.add_message(c, i // 3, log, log - 5, data)
        sent.append((c, i // 3, log, log - 5, data))
    f.add_metadata("late", {"a": "b"})
    f.finish()
    os.close(fd)
    return sent


@pytest.mark.parametrize("compression", ["zstd", "lz4", ""])
def test_read_back_by_mcap_with_crcs(tmp_path, compression):
    path = tmp_path / "f.mcap"
    sent = _write(path, compression)
    with open(path, "rb") as fh:
        reader = make_reader(fh, validate_crcs=True)
        summary = reader.get_summary()
        got = [(m.channel_id, m.sequence, m.log_time, m.publish_time, m.data)
               for _s, _c, m in reader.iter_messages(log_time_order=False)]
        assert reader.get_header().profile == "ros2"
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    assert got == sent
    st = summary.statistics
    assert st.message_count == 900 and st.chunk_count == len(summary.chunk_indexes) > 10
    assert dict(st.channel_message_counts) == {1: 300, 2: 300, 3: 300}
    assert st.message_start_time == min(s[2] for s in sent) and st.message_end_time == max(s[2] for s in sent)
    assert st.schema_count == 1 and st.channel_count == 3 and st.metadata_count == 2
    assert {c.topic: c.metadata for c in summary.channels.values()} == {f"/t{c}": {"k": str(c)} for c in (1, 2, 3)}
    assert meta == {"muscle_ros": {"form": "M1_I_A1"}, "late": {"a": "b"}}
    assert all(ci.compression == compression for ci in summary.chunk_indexes)
    raw = path.read_bytes()
    assert raw[:8] == MAGIC and raw[-8:] == MAGIC


@pytest.mark.parametrize("compression", ["zstd", "lz4", ""])
def test_messages_larger_than_the_chunk_buffer(tmp_path, compression):
    """The chunk buffer (chunk_size + 64 KiB, kept from chunk to chunk) grows for a larger
    message; the chunks before and after it, written from the same buffer, read back whole."""
    path = tmp_path / "f.mcap"
    sent = _write(path, compression, n=300, big=37)
    with open(path, "rb") as fh:
        reader = make_reader(fh, validate_crcs=True)
        got = [(m.channel_id, m.sequence, m.log_time, m.publish_time, m.data)
               for _s, _c, m in reader.iter_messages(log_time_order=False)]
        chunks = reader.get_summary().chunk_indexes
    assert got == sent
    assert max(c.uncompressed_size for c in chunks) > 150_000 > 4096 + 64 * 1024


def test_packed_records_are_mcaps_own(tmp_path):
    """Every chunk, message index and chunk index re-serialised by mcap.records gives the same
    bytes; the chunk index offsets and lengths land on those records; each message index entry
    lands on its message inside the chunk."""
    path = tmp_path / "f.mcap"
    sent = _write(path, "zstd")
    raw = path.read_bytes()
    with open(path, "rb") as fh:
        summary = make_reader(fh).get_summary()
    seen = 0
    for ci in summary.chunk_indexes:
        opcode, rec = _record_at(raw, ci.chunk_start_offset)
        assert opcode == Opcode.CHUNK and len(rec) == ci.chunk_length
        chunk = Chunk.read(ReadDataStream(BytesIO(rec[9:])))
        assert _mcap_bytes(chunk) == rec
        assert ci.compressed_size == len(chunk.data) and ci.uncompressed_size == chunk.uncompressed_size
        records = breakup_chunk(chunk, validate_crc=True)
        msgs = [r for r in records if isinstance(r, Message)]
        assert ci.message_start_time == min(m.log_time for m in msgs)
        assert ci.message_end_time == max(m.log_time for m in msgs)
        plain = zstandard.ZstdDecompressor().decompress(chunk.data)
        assert len(plain) == chunk.uncompressed_size
        for m in msgs:      # the records of the chunk, in order, as mcap.records writes them
            rec_m = _mcap_bytes(m)
            assert plain.startswith(rec_m) if m is msgs[0] else rec_m in plain
        total = 0
        for cid, at in ci.message_index_offsets.items():
            opcode, irec = _record_at(raw, at)
            assert opcode == Opcode.MESSAGE_INDEX
            index = MessageIndex.read(ReadDataStream(BytesIO(irec[9:])))
            assert _mcap_bytes(index) == irec and index.channel_id == cid
            for log, off in index.records:
                op, mrec = _record_at(plain, off)
                m = Message.read(ReadDataStream(BytesIO(mrec[9:])), len(mrec) - 9)
                assert op == Opcode.MESSAGE and m.channel_id == cid and m.log_time == log
            total += len(irec)
        assert ci.message_index_length == total
        assert _mcap_bytes(ChunkIndex(**{k: getattr(ci, k) for k in ci.__dataclass_fields__})) in raw
        seen += len(msgs)
    assert seen == len(sent)


def test_compressor_names():
    data = b"abc" * 1000
    assert compressor("")(data) == data
    assert len(compressor("zstd")(data)) < 100 and len(compressor("lz4")(data)) < 200
    with pytest.raises(ValueError, match="zstd, lz4"):
        compressor("gzip")
