"""The node's recording sink: a BagWriter (muscle_ros.recording) behind a guard.

Offered QoS, as ``ros2 bag record`` stores it (rosbag2_transport recorder.cpp): the
profiles the ROS graph reports for the topic's publishers.  The node's outputs are
registered at start with its own publishers' profiles.  An input is registered as soon as
the graph shows a publisher for it (a steady-clock timer checks every 0.1 s, the moment
``ros2 bag record`` would subscribe) or, at the latest, with its first message; data can
arrive a moment before the graph lists its publisher, so the first message waits up to
10 ms (once per topic) for the graph to catch up (if it still has none, the list stays
empty and a warning says so).  An input that never had a publisher is registered at close
with an empty list.

A start-up error (unwritable path) raises
RecordingUnavailable so the node exits non-zero with a clear message.  An
error mid-run (disk full) is remembered, logged once by the node, reported in
diagnostics; further writes are dropped and publishing goes on.
"""

from __future__ import annotations

import threading
import time
from typing import Any, Mapping

from ...recording.node_record import METADATA_NAME, GroupRecord, NodeRecord
from ..contract import Contract, Direction, message_class
from ..errors import RecordingUnavailable
from ..qos import offered_qos

__all__ = ["RecordSink"]

_DISCOVERY_PERIOD_S = 0.1
_GRAPH_WAIT_S = 0.01


class RecordSink:
    def __init__(self, path: str, contract: Contract, resolved: Mapping[str, str],
                 metadata: NodeRecord | GroupRecord, compression: str = "zstd", *, node: Any,
                 max_duration_s: float = 0.0, max_size_mb: float = 0.0) -> None:
        from ...recording import BagWriter, RecordingError, prepare_cdr, serialize_cdr   # only when recording

        self._error_type: type[BaseException] = RecordingError
        self._serialize = serialize_cdr
        self._node = node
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
        self._types: dict[str, str] = {}
        self._pending: set[str] = set()          # inputs not yet registered in the bag
        self._extra: set[str] = set()            # topics outside the contract, registered
        self._lock = threading.Lock()
        for t in contract.topics:
            name = resolved.get(t.name, t.name)
            self.topics[t.name] = name
            self._types[t.name] = t.type
            if t.direction is Direction.OUT:
                self._w.add_topic(name, t.type, qos=list(offered_qos(node, name, own=True)))
            else:
                self._pending.add(t.name)
        prepare_cdr(*(message_class(t.type) for t in contract.outputs()))   # not in the first tick
        self._timer = None
        if self._pending:
            from rclpy.clock import Clock, ClockType

            self._timer = node.create_timer(_DISCOVERY_PERIOD_S, self._discover,
                                            clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._w.add_metadata(METADATA_NAME, metadata.to_record())

    def add_topic(self, key: str, name: str, msgtype: str) -> None:
        """A topic the node writes itself that is not in its contract's topics (msgs_spec ``recorded``),
        written as ``key``; no offered QoS (no publisher)."""
        with self._lock:
            self.topics[key] = name
            self._types[key] = msgtype
            self._w.add_topic(name, msgtype, qos=[])

    def _offered(self, topic: str) -> list[Any]:
        try:
            return list(offered_qos(self._node, self.topics[topic]))
        except Exception:  # a graph query can fail during shutdown
            return []

    def _register(self, topic: str, qos: list[Any]) -> None:
        with self._lock:
            if topic in self._pending:
                self._w.add_topic(self.topics[topic], self._types[topic], qos=qos)
                self._pending.discard(topic)

    def _discover(self) -> None:
        """Timer: register every pending input whose publishers the graph now shows."""
        if self.error:
            return
        for topic in sorted(self._pending):
            qos = self._offered(topic)
            if qos:
                try:
                    self._register(topic, qos)
                except self._error_type as exc:
                    self.error = str(exc) or type(exc).__name__
        if not self._pending and self._timer is not None:
            self._timer.cancel()

    def _register_on_first_message(self, topic: str) -> None:
        qos = self._offered(topic)
        end = time.monotonic() + _GRAPH_WAIT_S
        while not qos and time.monotonic() < end:
            time.sleep(0.0005)
            qos = self._offered(topic)
        if not qos:
            self._node.get_logger().warning(
                f"recording {self.topics[topic]}: its publisher is not in the ROS graph yet; "
                "offered_qos_profiles left empty in the bag")
        self._register(topic, qos)

    def write_raw(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int) -> None:
        if self.error:
            self.dropped += 1
            return
        try:
            if topic in self._pending:
                self._register_on_first_message(topic)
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

    def write_extra(self, name: str, msgtype: str, msg: Any, log_time_ns: int, publish_time_ns: int) -> None:
        """A topic outside the contract (rclpy's /parameter_events): registered at its first
        message with the profiles of this node's own publishers on it."""
        if self.error:
            self.dropped += 1
            return
        try:
            with self._lock:
                if name not in self._extra:
                    self._w.add_topic(name, msgtype, qos=list(offered_qos(self._node, name, own=True)))
                    self._extra.add(name)
            self._w.write(name, self._serialize(msg), log_time_ns, publish_time_ns)
            self.written += 1
        except self._error_type as exc:
            self.error = str(exc) or type(exc).__name__
            self.dropped += 1

    def close(self) -> None:
        try:
            if not self.error:
                if self._timer is not None:
                    self._timer.cancel()
                for topic in sorted(self._pending):
                    self._register(topic, self._offered(topic))
            self._w.close()
        except self._error_type as exc:
            if not self.error:
                self.error = str(exc)
