"""The node's recording sink: a BagWriter (muscle_ros.recording) behind a guard.

Start-up errors (unwritable path, recording layer missing) raise
RecordingUnavailable so the node exits non-zero with a clear message.  An
error mid-run (disk full) is remembered, logged once by the node, reported in
diagnostics; further writes are dropped and publishing goes on.
"""

from __future__ import annotations

import json
from typing import Any, Mapping

from .contract import Contract, Direction, message_class
from .errors import RecordingUnavailable

__all__ = ["RecordSink", "qos_description"]


def qos_description(reliability: str, depth: int) -> dict[str, Any]:
    """The offered QoS of a writer, as the bag metadata describes it."""
    return {"history": "keep_last", "depth": depth, "reliability": reliability, "durability": "volatile"}


class RecordSink:
    def __init__(self, path: str, contract: Contract, resolved: Mapping[str, str],
                 metadata: Mapping[str, Any], compression: str = "zstd", *,
                 max_duration_s: float = 0.0, max_size_mb: float = 0.0) -> None:
        try:
            from ..recording import BagWriter, RecordingError, prepare_cdr, serialize_cdr
        except ImportError as exc:
            raise RecordingUnavailable(
                f"parameter 'record': recording not available in this build ({exc}); "
                "leave record empty") from None
        self._error_type: type[BaseException] = RecordingError
        self._serialize = serialize_cdr
        self.path = path
        self.error = ""
        self.dropped = 0
        self.written = 0
        try:
            self._w = BagWriter(path, compression=compression, max_file_duration_s=max_duration_s,
                                max_file_size=int(max_size_mb * 1e6))
        except RecordingError as exc:
            raise RecordingUnavailable(f"parameter 'record': cannot record to {path!r}: {exc}") from None
        self.topics: dict[str, str] = {}
        for t in contract.topics:
            name = resolved.get(t.name, t.name)
            qos = qos_description(t.qos.reliability.value, t.qos.depth)
            self._w.add_topic(name, t.type, qos=qos if t.direction is Direction.OUT else None)
            self.topics[t.name] = name
        prepare_cdr(*(message_class(t.type) for t in contract.outputs()))   # not in the first tick
        self._w.add_metadata("muscle_ros", {k: v if isinstance(v, str) else json.dumps(v, default=str)
                                            for k, v in metadata.items()})

    def write_raw(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int) -> None:
        if self.error:
            self.dropped += 1
            return
        try:
            self._w.write(self.topics[topic], data, log_time_ns, publish_time_ns)
            self.written += 1
        except self._error_type as exc:
            self.error = str(exc) or type(exc).__name__
            self.dropped += 1

    def write_msg(self, topic: str, msg: Any, log_time_ns: int, publish_time_ns: int) -> None:
        if self.error:
            self.dropped += 1
            return
        self.write_raw(topic, self._serialize(msg), log_time_ns, publish_time_ns)

    def close(self) -> None:
        try:
            self._w.close()
        except self._error_type as exc:
            if not self.error:
                self.error = str(exc)
