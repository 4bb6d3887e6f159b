"""``recover``: rebuild a complete, indexed bag after a crash (kill -9, power cut, full disk).

Every file of the bag (a split recording has ``<dir>_0.mcap``, ``<dir>_1.mcap``, …; the
ones before the last are complete) is checked; for a damaged one, everything in every
complete chunk is copied into a new MCAP file with summary, chunk and message indexes,
statistics and the ``rosbag2`` metadata record.  metadata.yaml is (re)written listing
every file.  The damaged original is kept as ``<name>.mcap.orig`` (it is not listed in
metadata.yaml, so readers ignore it) unless ``keep_original=False``.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.writer import CompressionType, IndexType, Writer

from .bagmeta import (FileSummary, TopicSummary, bag_metadata_dict, metadata_yaml, serialized_metadata,
                      write_metadata_yaml)
from .errors import BagFormatError, RecordingError
from .qos import parse_qos
from .reader import find_bag_files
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
    files: tuple[Path, ...] = ()        # every file of the bag, in order
    rebuilt: tuple[Path, ...] = ()      # the files that were damaged and are rebuilt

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
            "files": [str(p) for p in self.files],
            "rebuilt": [str(p) for p in self.rebuilt],
        }


def _is_complete(path: Path) -> bool:
    try:
        with open(path, "rb") as f:
            return make_reader(f).get_summary() is not None
    except (McapError, OSError, ValueError, EOFError, KeyError):
        return False


def _bag_dir_for(mcap_path: Path) -> Path | None:
    parent = mcap_path.parent
    return parent if re.fullmatch(re.escape(parent.name) + r"_\d+\.mcap", mcap_path.name) else None


@dataclass
class _FileResult:
    path: Path
    scan: ScanResult
    counts: dict[int, int]      # by channel id of the (original) file
    start: int
    end: int
    kept: Path | None = None
    rebuilt: bool = False


def recover(path: "str | os.PathLike[str]", *, keep_original: bool = True,
            compression: CompressionType = CompressionType.ZSTD) -> RecoverSummary:
    files, bag_dir = find_bag_files(Path(path))
    if bag_dir is None and (bag_dir := _bag_dir_for(files[0])) is not None:
        files, _ = find_bag_files(bag_dir)   # a file of a bag directory: the whole bag
    done: list[_FileResult] = []
    for mcap_path in files:
        if _is_complete(mcap_path):
            done.append(_count(mcap_path))
        else:
            done.append(_rebuild(mcap_path, done, keep_original, compression))
    topics = _bag_topics(done)
    if bag_dir is not None and (any(r.rebuilt for r in done) or not (bag_dir / "metadata.yaml").is_file()):
        custom = {"recovered_by": "muscle_ros recover"} if any(r.rebuilt for r in done) else None
        write_metadata_yaml(bag_dir, metadata_yaml(_metadata(done, topics, custom)))
    rebuilt = [r for r in done if r.rebuilt]
    main = rebuilt[0] if rebuilt else done[-1]
    return RecoverSummary(bag_dir, main.path, not rebuilt, sum(t.message_count for t in topics),
                          sum(r.scan.complete_chunks for r in done), sum(r.scan.bad_chunks for r in done),
                          sum(r.scan.truncated_bytes for r in done), {t.name: t.message_count for t in topics},
                          main.kept, tuple(r.path for r in done), tuple(r.path for r in rebuilt))


def _count(mcap_path: Path) -> _FileResult:
    scan = ScanResult()
    counts: dict[int, int] = {}
    start = end = 0
    for msg in scan_mcap(mcap_path, scan):
        counts[msg.channel_id] = counts.get(msg.channel_id, 0) + 1
        start = msg.log_time if not start else min(start, msg.log_time)
        end = max(end, msg.log_time)
    return _FileResult(mcap_path, scan, counts, start, end)


def _bag_topics(done: list[_FileResult]) -> list[TopicSummary]:
    """Topics of all files (by name, in order of first appearance), message counts summed."""
    out: dict[str, TopicSummary] = {}
    for r in done:
        for t in _topic_summaries(r.scan, r.counts):
            prev = out.get(t.name)
            out[t.name] = t if prev is None else TopicSummary(prev.name, prev.msgtype, prev.qos,
                                                              prev.message_count + t.message_count)
    return list(out.values())


def _metadata(done: list[_FileResult], topics: list[TopicSummary],
              custom: dict[str, str] | None) -> dict[str, object]:
    files = [FileSummary(r.path.name, r.start, max(0, r.end - r.start), sum(r.counts.values())) for r in done]
    starts = [r.start for r in done if r.counts]
    return bag_metadata_dict(done[-1].path.name, topics, min(starts, default=0),
                             max((r.end for r in done), default=0), custom, files=files)


def _rebuild(mcap_path: Path, before: list[_FileResult], keep_original: bool,
             compression: CompressionType) -> _FileResult:
    """Copy every complete chunk of ``mcap_path`` into a new, complete file in its place."""
    scan = ScanResult()
    tmp = mcap_path.with_name(mcap_path.name + ".recovering")
    counts: dict[int, int] = {}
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
            result = _FileResult(mcap_path, scan, counts, start, end, rebuilt=True)
            upto = [*before, result]
            meta = _metadata(upto, _bag_topics(upto), {"recovered_by": "muscle_ros recover"})
            writer.add_metadata("rosbag2", {"serialized_metadata": serialized_metadata(meta)})
            writer.finish()
            out.flush()
            os.fsync(out.fileno())
        if keep_original:
            result.kept = mcap_path.with_name(mcap_path.name + ".orig")
            os.replace(mcap_path, result.kept)
        os.replace(tmp, mcap_path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise RecordingError(f"cannot recover {mcap_path}: {exc.strerror or exc}") from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return result


def _topic_summaries(scan: ScanResult, counts: dict[int, int]) -> list[TopicSummary]:
    out = []
    for cid, ch in sorted(scan.channels.items()):
        schema = scan.schemas.get(ch.schema_id)
        out.append(TopicSummary(ch.topic, schema.name if schema else "",
                                parse_qos(ch.metadata.get("offered_qos_profiles", "")), counts.get(cid, 0)))
    return out
