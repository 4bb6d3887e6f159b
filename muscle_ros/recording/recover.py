"""``recover``: rebuild a complete, indexed bag after a crash (kill -9, power cut, full disk).

Everything in every complete chunk is copied into a new MCAP file with summary, chunk
and message indexes, statistics and the ``rosbag2`` metadata record, and metadata.yaml
is written beside it.  The damaged original is kept as ``<name>.mcap.orig`` (it is not
listed in metadata.yaml, so readers ignore it) unless ``keep_original=False``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.writer import CompressionType, IndexType, Writer

from .bagmeta import TopicSummary, bag_metadata_dict, metadata_yaml, serialized_metadata, write_metadata_yaml
from .errors import BagFormatError, RecordingError
from .qos import parse_qos
from .reader import find_mcap
from .scan import ScanResult, scan_mcap
from .writer import LIBRARY

__all__ = ["recover", "RecoverSummary"]


@dataclass(frozen=True)
class RecoverSummary:
    bag_dir: Path | None
    mcap_path: Path
    was_complete: bool
    messages: int
    complete_chunks: int
    bad_chunks: int
    truncated_bytes: int
    topics: dict[str, int]
    original_kept: Path | None

    def to_dict(self) -> dict[str, object]:
        return {
            "bag_dir": str(self.bag_dir) if self.bag_dir else None,
            "mcap_path": str(self.mcap_path),
            "was_complete": self.was_complete,
            "messages": self.messages,
            "complete_chunks": self.complete_chunks,
            "bad_chunks": self.bad_chunks,
            "truncated_bytes": self.truncated_bytes,
            "topics": dict(self.topics),
            "original_kept": str(self.original_kept) if self.original_kept else None,
        }


def _is_complete(path: Path) -> bool:
    try:
        with open(path, "rb") as f:
            return make_reader(f).get_summary() is not None
    except (McapError, OSError, ValueError, EOFError, KeyError):
        return False


def _bag_dir_for(mcap_path: Path, bag_dir: Path | None) -> Path | None:
    if bag_dir is not None:
        return bag_dir
    parent = mcap_path.parent
    return parent if mcap_path.name == f"{parent.name}_0.mcap" else None


def recover(path: "str | os.PathLike[str]", *, keep_original: bool = True,
            compression: CompressionType = CompressionType.ZSTD) -> RecoverSummary:
    mcap_path, bag_dir = find_mcap(Path(path))
    bag_dir = _bag_dir_for(mcap_path, bag_dir)
    scan = ScanResult()
    if _is_complete(mcap_path):
        counts: dict[int, int] = {}
        start = end = 0
        for msg in scan_mcap(mcap_path, scan):
            counts[msg.channel_id] = counts.get(msg.channel_id, 0) + 1
            start = msg.log_time if not start else min(start, msg.log_time)
            end = max(end, msg.log_time)
        topics = _topic_summaries(scan, counts)
        if bag_dir is not None and not (bag_dir / "metadata.yaml").is_file():
            write_metadata_yaml(bag_dir, metadata_yaml(bag_metadata_dict(mcap_path.name, topics, start, end)))
        return RecoverSummary(bag_dir, mcap_path, True, sum(counts.values()), scan.complete_chunks,
                              scan.bad_chunks, scan.truncated_bytes, {t.name: t.message_count for t in topics}, None)

    tmp = mcap_path.with_name(mcap_path.name + ".recovering")
    counts = {}
    start = end = 0
    try:
        with open(tmp, "wb") as out:
            writer = Writer(out, chunk_size=1024 * 1024, compression=compression, index_types=IndexType.ALL)
            writer.start(profile="ros2", library=LIBRARY + " recover")
            schema_ids: dict[int, int] = {}
            channel_ids: dict[int, int] = {}

            def ensure_channel(old: int) -> int | None:
                if old in channel_ids:
                    return channel_ids[old]
                ch = scan.channels.get(old)
                if ch is None:
                    return None
                sid = 0
                if ch.schema_id:
                    if ch.schema_id not in schema_ids:
                        s = scan.schemas.get(ch.schema_id)
                        if s is None:
                            return None
                        schema_ids[ch.schema_id] = writer.register_schema(s.name, s.encoding, s.data)
                    sid = schema_ids[ch.schema_id]
                channel_ids[old] = writer.register_channel(ch.topic, ch.message_encoding, sid, dict(ch.metadata))
                return channel_ids[old]

            last = 0
            for msg in scan_mcap(mcap_path, scan):
                cid = ensure_channel(msg.channel_id)
                if cid is None:
                    continue
                log = max(msg.log_time, last)
                last = log
                writer.add_message(cid, log, msg.data, msg.publish_time, msg.sequence)
                counts[msg.channel_id] = counts.get(msg.channel_id, 0) + 1
                start = log if not start else start
                end = log
            if not scan.profile:
                raise BagFormatError(f"{mcap_path}: no MCAP header; nothing to recover")
            for old in sorted(scan.channels):  # channels without messages too
                ensure_channel(old)
            for md in scan.metadata:
                if md.name != "rosbag2":
                    writer.add_metadata(md.name, dict(md.metadata))
            topics = _topic_summaries(scan, counts)
            meta = bag_metadata_dict(mcap_path.name, topics, start, end, {"recovered_by": "muscle_ros recover"})
            text = metadata_yaml(meta)
            writer.add_metadata("rosbag2", {"serialized_metadata": serialized_metadata(meta)})
            writer.finish()
            out.flush()
            os.fsync(out.fileno())
        kept: Path | None = None
        if keep_original:
            kept = mcap_path.with_name(mcap_path.name + ".orig")
            os.replace(mcap_path, kept)
        os.replace(tmp, mcap_path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise RecordingError(f"cannot recover {mcap_path}: {exc.strerror or exc}") from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    if bag_dir is not None:
        write_metadata_yaml(bag_dir, text)
    return RecoverSummary(bag_dir, mcap_path, False, sum(counts.values()), scan.complete_chunks,
                          scan.bad_chunks, scan.truncated_bytes, {t.name: t.message_count for t in topics}, kept)


def _topic_summaries(scan: ScanResult, counts: dict[int, int]) -> list[TopicSummary]:
    out = []
    for cid, ch in sorted(scan.channels.items()):
        schema = scan.schemas.get(ch.schema_id)
        out.append(TopicSummary(ch.topic, schema.name if schema else "",
                                parse_qos(ch.metadata.get("offered_qos_profiles", "")), counts.get(cid, 0)))
    return out
