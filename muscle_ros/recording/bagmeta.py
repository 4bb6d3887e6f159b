"""rosbag2 bag metadata (version 9, Jazzy) for an MCAP bag: ``metadata.yaml`` and the
``rosbag2`` metadata record inside the .mcap file.

``bag_metadata_dict`` is the bare BagMetadata mapping (rosbag2_storage/yaml.hpp,
``convert<BagMetadata>::encode``).  ``metadata.yaml`` wraps it in a root key
``rosbag2_bagfile_information`` (rosbag2_storage metadata_io.cpp); the MCAP record
``rosbag2`` / ``serialized_metadata`` holds it bare, as rosbag2_storage_mcap's
mcap_storage.cpp writes it (``update_metadata``: ``YAML::Dump`` of the encoded node) and
reads it back (``read_metadata``: ``YAML::Load`` then ``node["version"]``) — a wrapped text
there makes ``ros2 bag play``/``reindex`` fail.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import yaml

from .errors import RecordingError
from .qos import QosProfile, qos_to_dicts
from .schema import type_hash

__all__ = ["TopicSummary", "FileSummary", "bag_metadata_dict", "metadata_yaml", "serialized_metadata",
           "write_metadata_yaml", "BAG_VERSION", "ROS_DISTRO", "METADATA_ROOT"]

BAG_VERSION = 9
ROS_DISTRO = "jazzy"
METADATA_ROOT = "rosbag2_bagfile_information"   # metadata.yaml only, never in the .mcap record


@dataclass(frozen=True)
class TopicSummary:
    name: str
    msgtype: str
    qos: tuple[QosProfile, ...]
    message_count: int


@dataclass(frozen=True)
class FileSummary:
    """One file of a (split) bag, as metadata.yaml ``files`` lists it."""
    path: str               # relative to the bag directory
    start_ns: int
    duration_ns: int
    message_count: int


def bag_metadata_dict(mcap_name: str, topics: Sequence[TopicSummary], start_ns: int, end_ns: int,
                      custom_data: Mapping[str, str] | None = None, *,
                      files: Sequence[FileSummary] | None = None) -> dict[str, Any]:
    """``files``: every file of a split bag, in order (default: ``mcap_name`` holding it all)."""
    count = sum(t.message_count for t in topics)
    start = start_ns if count else 0
    duration = max(0, end_ns - start_ns) if count else 0
    if files is None:
        files = [FileSummary(mcap_name, start, duration, count)]
    return {
        "version": BAG_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": count,
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": t.name,
                    "type": t.msgtype,
                    "serialization_format": "cdr",
                    "offered_qos_profiles": qos_to_dicts(t.qos),
                    "type_description_hash": type_hash(t.msgtype),
                },
                "message_count": t.message_count,
            }
            for t in topics
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [f.path for f in files],
        "files": [
            {
                "path": f.path,
                "starting_time": {"nanoseconds_since_epoch": f.start_ns if f.message_count else 0},
                "duration": {"nanoseconds": f.duration_ns if f.message_count else 0},
                "message_count": f.message_count,
            }
            for f in files
        ],
        # {} rather than null: rosbag2 (yaml-cpp) decodes custom_data as a map and rejects null
        "custom_data": dict(custom_data) if custom_data else {},
        "ros_distro": ROS_DISTRO,
    }


def metadata_yaml(meta: Mapping[str, Any]) -> str:
    """The text of ``metadata.yaml``: the bare metadata under ``rosbag2_bagfile_information``."""
    return yaml.safe_dump({METADATA_ROOT: dict(meta)}, sort_keys=False, default_flow_style=False)


def serialized_metadata(meta: Mapping[str, Any]) -> str:
    """``serialized_metadata`` of the MCAP ``rosbag2`` record: the bare metadata (no wrapper)."""
    if METADATA_ROOT in meta:
        raise RecordingError(f"serialized_metadata must be the bare BagMetadata, not wrapped in {METADATA_ROOT}")
    return yaml.safe_dump(dict(meta), sort_keys=False, default_flow_style=False)


def write_metadata_yaml(bag_dir: Path, text: str) -> None:
    """Atomic write of ``metadata.yaml`` (tmp + rename)."""
    tmp = bag_dir / "metadata.yaml.tmp"
    try:
        tmp.write_text(text, encoding="utf-8")
        tmp.replace(bag_dir / "metadata.yaml")
    except OSError as exc:
        raise RecordingError(f"cannot write {bag_dir / 'metadata.yaml'}: {exc.strerror or exc}") from exc
