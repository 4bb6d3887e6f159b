"""``BagReader``: a rosbag2 MCAP bag (directory or .mcap file), complete or truncated.

A complete file (footer + summary) is read through the mcap library's indexed reader in
log-time order; a file without footer (a killed recording) is scanned sequentially and
yields every message of every complete chunk (``complete`` is then False).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Iterator

import yaml
from mcap.exceptions import McapError
from mcap.reader import make_reader

from .bagmeta import TopicSummary
from .errors import BagFormatError
from .qos import parse_qos
from .scan import ScanResult, scan_mcap

__all__ = ["BagReader", "BagMessage", "TopicInfo", "find_mcap"]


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


def find_mcap(path: Path) -> tuple[Path, Path | None]:
    """(the .mcap file, the bag directory or None) for a directory or .mcap path."""
    if path.is_dir():
        meta = path / "metadata.yaml"
        if meta.is_file():
            try:
                info = yaml.safe_load(meta.read_text(encoding="utf-8"))["rosbag2_bagfile_information"]
                files = [path / Path(p).name for p in info["relative_file_paths"]]
            except (OSError, yaml.YAMLError, KeyError, TypeError) as exc:
                raise BagFormatError(f"{meta} is not a rosbag2 metadata file: {exc}") from None
            if len(files) != 1 or files[0].suffix != ".mcap":
                raise BagFormatError(f"{meta}: expected exactly one .mcap file, found {files}")
            return files[0], path
        default = path / f"{path.name}_0.mcap"
        if default.is_file():
            return default, path
        found = sorted(path.glob("*.mcap"))
        if len(found) == 1:
            return found[0], path
        raise BagFormatError(f"{path}: no metadata.yaml and {len(found)} .mcap files (expected 1)")
    if path.is_file():
        if path.suffix != ".mcap":
            raise BagFormatError(f"{path}: expected a bag directory or a .mcap file")
        return path, None
    raise BagFormatError(f"bag {path} does not exist")


class BagReader:
    def __init__(self, path: "str | os.PathLike[str]") -> None:
        self.path = Path(path)
        self.mcap_path, self.bag_dir = find_mcap(self.path)
        self.bag_metadata: dict[str, Any] | None = None
        if self.bag_dir is not None and (self.bag_dir / "metadata.yaml").is_file():
            self.bag_metadata = yaml.safe_load((self.bag_dir / "metadata.yaml").read_text(encoding="utf-8"))
        self.scan = ScanResult()
        self._summary = None
        self._load()

    def _load(self) -> None:
        try:
            with open(self.mcap_path, "rb") as f:
                reader = make_reader(f)
                header = reader.get_header()
                summary = reader.get_summary()
                metadata = list(reader.iter_metadata()) if summary is not None else []
        except (McapError, OSError, ValueError, EOFError, KeyError) as exc:  # missing footer
            summary = None
            header = None
            metadata = []
            del exc
        if summary is not None and header is not None:
            self.complete = True
            self.profile = header.profile
            self.library = header.library
            self._summary = summary
            schemas, channels = summary.schemas, summary.channels
            counts = dict(summary.statistics.channel_message_counts) if summary.statistics else {}
            self.message_count = summary.statistics.message_count if summary.statistics else sum(counts.values())
            self.start_time = summary.statistics.message_start_time if summary.statistics else 0
            self.end_time = summary.statistics.message_end_time if summary.statistics else 0
            self.chunk_count = len(summary.chunk_indexes)
            self._metadata_records = metadata
        else:
            self.complete = False
            counts: dict[int, int] = {}
            start = end = 0
            for msg in scan_mcap(self.mcap_path, self.scan):
                counts[msg.channel_id] = counts.get(msg.channel_id, 0) + 1
                start = msg.log_time if not start else min(start, msg.log_time)
                end = max(end, msg.log_time)
            if not self.scan.profile and not self.scan.channels:
                raise BagFormatError(f"{self.mcap_path}: no readable MCAP records")
            self.profile, self.library = self.scan.profile, self.scan.library
            schemas, channels = self.scan.schemas, self.scan.channels
            self.message_count = sum(counts.values())
            self.start_time, self.end_time = start, end
            self.chunk_count = self.scan.complete_chunks
            self._metadata_records = self.scan.metadata
        self._channels = channels
        self.topics: dict[str, TopicInfo] = {}
        for cid, ch in sorted(channels.items()):
            schema = schemas.get(ch.schema_id)
            self.topics[ch.topic] = TopicInfo(
                name=ch.topic,
                msgtype=schema.name if schema else "",
                qos=parse_qos(ch.metadata.get("offered_qos_profiles", "")),
                message_count=counts.get(cid, 0),
                schema_encoding=schema.encoding if schema else "",
                schema_text=schema.data.decode("utf-8") if schema else "",
            )
        self.metadata: dict[str, dict[str, str]] = {m.name: dict(m.metadata) for m in self._metadata_records}

    @property
    def types(self) -> dict[str, str]:
        return {t.name: t.msgtype for t in self.topics.values()}

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[BagMessage]:
        """Messages (of ``topics``, default all) in log-time order."""
        wanted = set(topics) if topics is not None else None
        if wanted is not None and (unknown := wanted - set(self.topics)):
            raise BagFormatError(f"topics {sorted(unknown)} are not in {self.path}; it has {sorted(self.topics)}")
        if self.complete:
            with open(self.mcap_path, "rb") as f:
                reader = make_reader(f)
                for _schema, channel, message in reader.iter_messages(
                        topics=list(wanted) if wanted is not None else None, log_time_order=True):
                    yield BagMessage(channel.topic, message.log_time, message.publish_time, message.data)
        else:
            names = {cid: ch.topic for cid, ch in self._channels.items()}
            for msg in scan_mcap(self.mcap_path, ScanResult()):
                topic = names.get(msg.channel_id)
                if topic is None:
                    continue
                if wanted is None or topic in wanted:
                    yield BagMessage(topic, msg.log_time, msg.publish_time, msg.data)
