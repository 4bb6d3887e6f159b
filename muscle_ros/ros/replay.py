"""``muscle-ros replay``: publish a bag's messages with their original relative timing.

Messages go out raw (the recorded CDR bytes) in log-time order at
``start + (log_time - first_log_time) / rate``.  With ``clock_hz`` the bag time is
published on /clock (rosgraph_msgs/Clock, best effort, keep last 1 — rclcpp's ClockQoS,
as ``ros2 bag play --clock`` does) so ``use_sim_time`` nodes follow the recording.
Default topics: a muscle node's recording replays only its input topics (so the bag
drives a live node again): a single node's Float64 ``external_force``, ``activation``,
``insertion_displacement``; a muscle group's (metadata kind 'group') Float64MultiArray
``muscles/external_force``, ``muscles/activation``, ``muscles/insertion_displacement``
(entries in the recorded ``muscles`` order: the live group must list the same muscles).
Any other bag replays every topic.  ``namespace`` moves the topics of the recorded node's
namespace (from the metadata's node name) to another one, e.g. the recording of /arm/muscles
drives /arm2/muscles; ``--ros-args -r FROM:=TO`` remaps single topics.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

from ..recording import BagReader, RecordingError
from ..recording.node_record import GROUP_KIND, METADATA_NAME, MetaKey
from ..recording.qos import Reliability, keep_last
from .contract import EMG, GROUP_INPUT_TOPICS, INPUT_TOPICS, message_class
from .qos import publisher_qos, to_rclpy

__all__ = ["ReplayOptions", "ReplayStats", "replay_bag", "default_topics", "target_names", "INPUT_TOPICS"]



@dataclass(frozen=True)
class ReplayOptions:
    rate: float = 1.0
    loop: bool = False
    topics: tuple[str, ...] | None = None
    clock_hz: float | None = None
    wait_s: float = 2.0   # wait up to this long for every publisher to be matched before starting
    namespace: str | None = None   # publish the recorded node's namespace's topics under this one

    def __post_init__(self) -> None:
        ns = self.namespace
        if ns is not None and not (ns.startswith("/") and "//" not in ns and
                                   all(c.isalnum() or c in "_/" for c in ns)):
            raise RecordingError(f"namespace={ns!r} is invalid: expected an absolute ROS namespace such as /arm")
        if not (self.rate > 0):
            raise RecordingError(f"rate={self.rate!r} is invalid: expected a number > 0")
        if self.clock_hz is not None and not (self.clock_hz > 0):
            raise RecordingError(f"clock={self.clock_hz!r} is invalid: expected a frequency > 0 Hz")
        if self.wait_s < 0:
            raise RecordingError(f"wait={self.wait_s!r} is invalid: expected seconds >= 0")


@dataclass
class ReplayStats:
    published: dict[str, int] = field(default_factory=dict)
    loops: int = 0
    clock_messages: int = 0
    max_lateness_s: float = 0.0
    wall_duration_s: float = 0.0


def default_topics(reader: BagReader) -> list[str]:
    meta = reader.metadata.get(METADATA_NAME)
    if meta is not None:
        if meta.get(MetaKey.KIND) == GROUP_KIND:
            group = (*GROUP_INPUT_TOPICS, f"muscles/{EMG}")          # the commands and the EMG blocks
            inputs = [t for t in reader.topics if any(t == g or t.endswith("/" + g) for g in group)]
        else:
            inputs = [t for t in reader.topics if t.rsplit("/", 1)[-1] in (*INPUT_TOPICS, EMG)]
        sent = [t for t in inputs if reader.topics[t].message_count > 0]     # inputs never sent: nothing to replay
        if sent or inputs:
            return sent or inputs
    return list(reader.topics)


def target_names(reader: BagReader, topics: Sequence[str], namespace: str | None) -> dict[str, str]:
    """Bag topic -> the name to publish it on: itself, or moved from the recorded node's namespace."""
    if namespace is None:
        return {t: t for t in topics}
    fqn = (reader.metadata.get(METADATA_NAME) or {}).get(MetaKey.NODE, "")
    if not fqn.startswith("/"):
        raise RecordingError(f"{reader.path}: --namespace needs a muscle_ros recording (its metadata names the "
                             "recorded node); remap single topics with --ros-args -r FROM:=TO")
    old = fqn.rsplit("/", 1)[0]                       # "" for a node in the root namespace
    new = namespace.rstrip("/")
    out = {}
    for t in topics:
        if old and not t.startswith(old + "/"):
            raise RecordingError(f"topic {t} is not in the recorded node's namespace {old}; "
                                 "remap it with --ros-args -r FROM:=TO")
        out[t] = new + t[len(old):]
    return out


def replay_bag(node: Any, bag: "str | Path", options: ReplayOptions,
               should_stop: Callable[[], bool] = lambda: False,
               log: Callable[[str], None] | None = None) -> ReplayStats:
    from rosgraph_msgs.msg import Clock

    say = log or (lambda s: node.get_logger().info(s))
    reader = BagReader(bag)
    topics = list(options.topics) if options.topics else default_topics(reader)
    unknown = [t for t in topics if t not in reader.topics]
    if unknown:
        raise RecordingError(f"topics {unknown} are not in {bag}; it has {sorted(reader.topics)}")
    names = target_names(reader, topics, options.namespace)
    pubs: dict[str, Any] = {}
    for t in topics:
        info = reader.topics[t]
        try:
            cls = message_class(info.msgtype)
        except (ImportError, AttributeError, ValueError) as exc:
            raise RecordingError(f"cannot publish {t}: type {info.msgtype!r} is not installed ({exc})") from None
        pubs[t] = node.create_publisher(cls, names[t], publisher_qos(info.qos))
    clock_pub = None
    if options.clock_hz:
        clock_pub = node.create_publisher(Clock, "/clock", to_rclpy(keep_last(Reliability.BEST_EFFORT, 1)))

    # Discovery: start when every publisher has a subscriber, or after wait_s.
    deadline = time.monotonic() + options.wait_s
    while time.monotonic() < deadline and not should_stop():
        if all(p.get_subscription_count() > 0 for p in pubs.values()):
            # The writer sees the match before every reader has finished matching; a best-effort
            # reader (the muscle node's inputs) would miss the first messages without this settle.
            time.sleep(0.25)
            break
        time.sleep(0.02)

    messages = list(reader.messages(topics))
    stats = ReplayStats(published={t: 0 for t in topics})
    if not messages:
        say(f"{bag}: no messages on {topics}")
        return stats
    moved = f" as {[names[t] for t in topics]}" if options.namespace is not None else ""
    say(f"replaying {len(messages)} messages on {topics}{moved} at rate {options.rate}")
    t_first = messages[0].log_time
    clock_msg = Clock()
    clock_period = 1.0 / options.clock_hz if options.clock_hz else 0.0
    wall0 = time.monotonic()
    while True:
        start = time.monotonic()
        next_clock = start
        for m in messages:
            due = start + (m.log_time - t_first) / 1e9 / options.rate
            while True:
                if should_stop():
                    stats.wall_duration_s = time.monotonic() - wall0
                    _flush(pubs.values())
                    return stats
                now = time.monotonic()
                if clock_pub is not None and now >= next_clock:
                    bag_ns = t_first + int((now - start) * options.rate * 1e9)
                    clock_msg.clock.sec, clock_msg.clock.nanosec = divmod(bag_ns, 1_000_000_000)
                    clock_pub.publish(clock_msg)
                    stats.clock_messages += 1
                    next_clock += clock_period
                wake = due if clock_pub is None else min(due, next_clock)
                if now >= due:
                    break
                time.sleep(max(0.0, min(wake - now, 0.05)))
            pubs[m.topic].publish(bytes(m.data))
            stats.published[m.topic] += 1
            stats.max_lateness_s = max(stats.max_lateness_s, time.monotonic() - due)
        stats.loops += 1
        if not options.loop:
            break
    stats.wall_duration_s = time.monotonic() - wall0
    _flush(pubs.values())
    return stats


def _flush(pubs: Any) -> None:
    """Let reliable readers acknowledge the last messages before the publishers go away."""
    from rclpy.duration import Duration

    for p in pubs:
        try:
            p.wait_for_all_acked(Duration(seconds=1))
        except Exception:  # best-effort publishers or an rmw without the call: nothing to wait for
            pass
