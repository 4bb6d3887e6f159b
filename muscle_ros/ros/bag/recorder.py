"""Stand-alone recorder of any topics (``muscle-ros record``), for installs without rosbag2.

Types are discovered from the ROS graph; each topic gets a raw subscription (the CDR
bytes exactly as received, no deserialisation) whose QoS matches every publisher seen
(best effort if any publisher is best effort, transient local only if all are), and the
publishers' offered QoS profiles are stored in the bag as ``ros2 bag record`` does.
log_time = the DDS reception timestamp, publish_time = the source timestamp.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Callable, Sequence

from ...recording import BagWriter, RecordingError
from ...recording.qos import Reliability
from ..contract import message_class
from ..qos import offered_qos, subscription_qos

__all__ = ["TopicRecorder", "RecorderStats"]


@dataclass(frozen=True)
class RecorderStats:
    topics: dict[str, str]
    received: dict[str, int]
    waiting_for: tuple[str, ...]


class TopicRecorder:
    """Subscribes to ``topics`` as they appear in the graph and writes them to ``writer``."""

    def __init__(self, node: Any, writer: BagWriter, topics: Sequence[str],
                 discovery_period_s: float = 0.2, log: Callable[[str], None] | None = None,
                 on_topic: Callable[[str], None] | None = None) -> None:
        """``on_topic(topic)`` is called when a topic starts being recorded (and on every discovery
        round for the topics recorded, so publishers that join later are seen)."""
        self.node = node
        self.writer = writer
        self._wanted = [self._resolve(t) for t in topics]
        self._subs: dict[str, Any] = {}
        self._classes: dict[str, type] = {}
        self._best_effort: dict[str, bool] = {}
        self.received: dict[str, int] = {}
        self.error: RecordingError | None = None
        self._log = log or (lambda s: node.get_logger().info(s))
        self._on_topic = on_topic
        self._timer = node.create_timer(discovery_period_s, self.discover)
        self.discover()

    def _resolve(self, topic: str) -> str:
        if not topic:
            raise RecordingError("topic '' is invalid: expected a topic name")
        return self.node.resolve_topic_name(topic)

    def discover(self) -> None:
        self._downgrade_if_needed()
        if self._on_topic is not None:
            for topic in self._subs:
                self._on_topic(topic)
        missing = [t for t in self._wanted if t not in self._subs]
        if not missing:
            return
        graph = dict(self.node.get_topic_names_and_types())
        for topic in missing:
            types = graph.get(topic)
            if not types:
                continue
            msgtype = types[0]
            if len(types) > 1:
                self._log(f"topic {topic} has several types {types}; recording {msgtype}")
            offered = offered_qos(self.node, topic)
            if not offered:
                continue  # only subscribers so far: wait for a publisher to know its QoS
            try:
                cls = message_class(msgtype)
                self.writer.add_topic(topic, msgtype, qos=list(offered))
            except (ImportError, AttributeError, RecordingError) as exc:
                self._log(f"cannot record {topic} ({msgtype}): {exc}")
                self._wanted.remove(topic)
                continue
            self.received[topic] = 0
            self._classes[topic] = cls
            self._best_effort[topic] = any(p.reliability is Reliability.BEST_EFFORT for p in offered)
            self._subs[topic] = self.node.create_subscription(
                cls, topic, self._callback(topic), subscription_qos(offered), raw=True)
            self._log(f"recording {topic} [{msgtype}]")

    def _downgrade_if_needed(self) -> None:
        """A best-effort publisher that joins later cannot feed a reliable reader: resubscribe."""
        for topic, sub in list(self._subs.items()):
            if self._best_effort[topic]:
                continue
            offered = offered_qos(self.node, topic)
            if any(p.reliability is Reliability.BEST_EFFORT for p in offered):
                self.node.destroy_subscription(sub)
                self._best_effort[topic] = True
                self._subs[topic] = self.node.create_subscription(
                    self._classes[topic], topic, self._callback(topic), subscription_qos(offered), raw=True)
                self._log(f"{topic}: a best-effort publisher joined; now subscribed best effort")

    def _callback(self, topic: str) -> Callable[[bytes, dict[str, Any]], None]:
        write = self.writer.write
        received = self.received

        def on_message(data: bytes, info: dict[str, Any]) -> None:
            if self.error is not None:
                return
            log = int(info.get("received_timestamp") or 0) or time.time_ns()
            pub = int(info.get("source_timestamp") or 0)
            try:
                write(topic, data, log, pub)
            except RecordingError as exc:
                self.error = exc
                self.node.get_logger().error(f"recording stopped: {exc}")
                return
            received[topic] += 1

        return on_message

    def stats(self) -> RecorderStats:
        return RecorderStats({t: self.writer.topics[t] for t in self._subs}, dict(self.received),
                             tuple(t for t in self._wanted if t not in self._subs))
