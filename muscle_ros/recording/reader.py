"""``BagReader``: a rosbag2 MCAP bag (directory or .mcap file), complete or truncated.

A bag directory may hold several files (a split recording): those metadata.yaml lists
in ``relative_file_paths``, or without metadata.yaml (a killed recording) the files
``<dir>_0.mcap``, ``<dir>_1.mcap``, … in numeric order.  They are read one after the
other.  A complete file (footer + summary) is read through the mcap library's indexed
reader in log-time order; a file without footer is scanned sequentially and yields every
message of every complete chunk (``complete`` is then False).
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Iterable, Iterator

import yaml
from mcap.exceptions import McapError
from mcap.reader import make_reader

from .bagmeta import TopicSummary
from .errors import BagFormatError
from .qos import parse_qos
from .scan import ScanResult, scan_mcap

__all__ = ["BagReader", "BagMessage", "TopicInfo", "find_bag_files"]


@dataclass(frozen=True)
class BagMessage:
    topic: str
    log_time: int
    publish_time: int
    data: bytes


@dataclass(frozen=True)
class TopicInfo(TopicSummary):
    """A topic as metadata.yaml lists it, plus the schema the .mcap file holds for it."""

    schema_encoding: str
    schema_text: str


def _numbered(path: Path) -> list[Path]:
    """``<dir>_<n>.mcap`` files of bag directory ``path`` in numeric order (rosbag2's names)."""
    pat = re.compile(re.escape(path.name) + r"_(\d+)\.mcap")
    found = [(int(m.group(1)), p) for p in path.iterdir() if (m := pat.fullmatch(p.name)) and p.is_file()]
    return [p for _, p in sorted(found)]


def find_bag_files(path: Path) -> tuple[list[Path], Path | None]:
    """(the bag's .mcap files in order, the bag directory or None) for a directory or .mcap path."""
    if path.is_dir():
        meta = path / "metadata.yaml"
        if meta.is_file():
            try:
                info = yaml.safe_load(meta.read_text(encoding="utf-8"))["rosbag2_bagfile_information"]
                files = [path / Path(p).name for p in info["relative_file_paths"]]
            except (OSError, yaml.YAMLError, KeyError, TypeError) as exc:
                raise BagFormatError(f"{meta} is not a rosbag2 metadata file: {exc}") from None
            if not files or any(f.suffix != ".mcap" for f in files):
                raise BagFormatError(f"{meta}: expected one or more .mcap files, found {files}")
            missing = [f.name for f in files if not f.is_file()]
            if missing:
                raise BagFormatError(f"{meta} lists files that do not exist: {missing}")
            return files, path
        numbered = _numbered(path)
        if numbered:
            return numbered, path
        found = sorted(path.glob("*.mcap"))
        if len(found) == 1:
            return found, path
        raise BagFormatError(f"{path}: no metadata.yaml, no {path.name}_<n>.mcap files and "
                             f"{len(found)} other .mcap files (expected 1)")
    if path.is_file():
        if path.suffix != ".mcap":
            raise BagFormatError(f"{path}: expected a bag directory or a .mcap file")
        return [path], None
    raise BagFormatError(f"bag {path} does not exist")


@dataclass
class _Part:
    """What one file of the bag holds."""
    path: Path
    complete: bool
    profile: str
    library: str
    schemas: dict[int, Any]
    channels: dict[int, Any]
    counts: dict[int, int]
    message_count: int
    start_time: int
    end_time: int
    chunk_count: int
    metadata: list[Any]
    scan: ScanResult


def _load_part(path: Path) -> _Part:
    try:
        with open(path, "rb") as f:
            reader = make_reader(f)
            header = reader.get_header()
            summary = reader.get_summary()
            metadata = list(reader.iter_metadata()) if summary is not None else []
    except (McapError, OSError, ValueError, EOFError, KeyError):  # missing footer
        summary = None
        header = None
        metadata = []
    scan = ScanResult()
    if summary is not None and header is not None:
        stats = summary.statistics
        counts = dict(stats.channel_message_counts) if stats else {}
        return _Part(path, True, header.profile, header.library, dict(summary.schemas), dict(summary.channels),
                     counts, stats.message_count if stats else sum(counts.values()),
                     stats.message_start_time if stats else 0, stats.message_end_time if stats else 0,
                     len(summary.chunk_indexes), metadata, scan)
    counts = {}
    start = end = 0
    for msg in scan_mcap(path, scan):
        counts[msg.channel_id] = counts.get(msg.channel_id, 0) + 1
        start = msg.log_time if not start else min(start, msg.log_time)
        end = max(end, msg.log_time)
    if not scan.profile and not scan.channels:
        raise BagFormatError(f"{path}: no readable MCAP records")
    return _Part(path, False, scan.profile, scan.library, scan.schemas, scan.channels, counts,
                 sum(counts.values()), start, end, scan.complete_chunks, scan.metadata, scan)


class BagReader:
    def __init__(self, path: "str | os.PathLike[str]") -> None:
        self.path = Path(path)
        self.mcap_paths, self.bag_dir = find_bag_files(self.path)
        self.mcap_path = self.mcap_paths[0]
        self.bag_metadata: dict[str, Any] | None = None
        if self.bag_dir is not None and (self.bag_dir / "metadata.yaml").is_file():
            self.bag_metadata = yaml.safe_load((self.bag_dir / "metadata.yaml").read_text(encoding="utf-8"))
        self._parts = [_load_part(p) for p in self.mcap_paths]
        first = self._parts[0]
        self.scan = first.scan if len(self._parts) == 1 else ScanResult()
        self.complete = all(p.complete for p in self._parts)
        self.profile, self.library = first.profile, first.library
        self.message_count = sum(p.message_count for p in self._parts)
        starts = [p.start_time for p in self._parts if p.message_count]
        self.start_time = min(starts) if starts else 0
        self.end_time = max((p.end_time for p in self._parts), default=0)
        self.chunk_count = sum(p.chunk_count for p in self._parts)
        self.topics: dict[str, TopicInfo] = {}
        counts: dict[str, int] = {}
        for part in self._parts:
            for cid, ch in sorted(part.channels.items()):
                counts[ch.topic] = counts.get(ch.topic, 0) + part.counts.get(cid, 0)
                if ch.topic in self.topics:
                    continue
                schema = part.schemas.get(ch.schema_id)
                self.topics[ch.topic] = TopicInfo(
                    name=ch.topic,
                    msgtype=schema.name if schema else "",
                    qos=parse_qos(ch.metadata.get("offered_qos_profiles", "")),
                    message_count=0,
                    schema_encoding=schema.encoding if schema else "",
                    schema_text=schema.data.decode("utf-8") if schema else "",
                )
        self.topics = {n: replace(t, message_count=counts[n]) for n, t in self.topics.items()}
        # every file repeats the metadata records; the first file's win, except
        # the rosbag2 record: the last file's (it describes the whole bag as rosbag2 writes it)
        self.metadata: dict[str, dict[str, str]] = {}
        for part in self._parts:
            for m in part.metadata:
                if m.name == "rosbag2" or m.name not in self.metadata:
                    self.metadata[m.name] = dict(m.metadata)

    @property
    def types(self) -> dict[str, str]:
        return {t.name: t.msgtype for t in self.topics.values()}

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[BagMessage]:
        """Messages (of ``topics``, default all): file after file, each in log-time order."""
        wanted = set(topics) if topics is not None else None
        if wanted is not None and (unknown := wanted - set(self.topics)):
            raise BagFormatError(f"topics {sorted(unknown)} are not in {self.path}; it has {sorted(self.topics)}")
        for part in self._parts:
            yield from _part_messages(part, wanted)


def _part_messages(part: _Part, wanted: set[str] | None) -> Iterator[BagMessage]:
    if part.complete:
        present = [c.topic for c in part.channels.values()]
        names = None if wanted is None else [t for t in present if t in wanted]
        if names is not None and not names:
            return
        with open(part.path, "rb") as f:
            reader = make_reader(f)
            for _schema, channel, message in reader.iter_messages(topics=names, log_time_order=True):
                yield BagMessage(channel.topic, message.log_time, message.publish_time, message.data)
    else:
        names_by_id = {cid: ch.topic for cid, ch in part.channels.items()}
        for msg in scan_mcap(part.path, ScanResult()):
            topic = names_by_id.get(msg.channel_id)
            if topic is None:
                continue
            if wanted is None or topic in wanted:
                yield BagMessage(topic, msg.log_time, msg.publish_time, msg.data)
