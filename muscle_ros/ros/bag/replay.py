"""``muscle-ros replay``: publish a bag's messages with their original relative timing.

Messages go out raw (the recorded CDR bytes) in log-time order at
``start + (log_time - first_log_time) / rate``.  With ``clock_hz`` the bag time is
published on /clock (rosgraph_msgs/Clock, best effort, keep last 1 — rclcpp's ClockQoS,
as ``ros2 bag play --clock`` does) so ``use_sim_time`` nodes follow the recording; it
never runs past the next message still to be published (a replay held up holds /clock at
that message's time until it is out), so it ends at the bag's last message.
Default topics: a muscle node's recording replays only its input topics (so the bag
drives a live node again): a single node's Float64 ``external_force``, ``activation``,
``insertion_displacement``; a muscle group's (metadata kind 'group') Float64MultiArray
``muscles/external_force``, ``muscles/activation``, ``muscles/insertion_displacement``
(entries in the recorded ``muscles`` order: the live group must list the same muscles).
Stamped inputs (``<input>_stamped``, /joint_states) are restamped onto the replay's clock
(start + (stamp - first log time) / rate).  The recorded events of the node -- ``~/reset``
calls and parameter changes (``events``: its ``<fqn>: event`` statuses, its ParameterEvents) --
are re-issued to the target node at their log times, in order with the messages.
Any other bag replays every topic.  ``namespace`` moves the topics of the recorded node's
namespace (from the metadata's node name) to another one, e.g. the recording of /arm/muscles
drives /arm2/muscles; ``--ros-args -r FROM:=TO`` remaps single topics.
"""

from __future__ import annotations

import struct
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

from ...recording import BagReader, RecordingError
from ...recording.node_record import GROUP_KIND, METADATA_NAME, MetaKey, json_value
from ...recording.qos import Reliability, keep_last
from ...recording.cdr_decode import decode_cdr
from ..contract import DIAGNOSTICS, EMG, GROUP_INPUT_TOPICS, INPUT_TOPICS, STAMPED_SUFFIX, message_class
from .events import EVENT_SUFFIX, PARAMETER_EVENTS
from ..qos import publisher_qos, to_rclpy

__all__ = ["ReplayEvent", "ReplayOptions", "ReplayStats", "replay_bag", "default_topics", "recorded_events",
           "target_names", "INPUT_TOPICS"]



@dataclass(frozen=True)
class ReplayOptions:
    rate: float = 1.0
    loop: bool = False
    topics: tuple[str, ...] | None = None
    clock_hz: float | None = None
    wait_s: float = 2.0   # wait up to this long for every publisher to be matched before starting
    namespace: str | None = None   # publish the recorded node's namespace's topics under this one
    events: bool = True            # re-issue the recorded resets and parameter changes (default topics only)
    require_subscribers: bool = False   # refuse (RecordingError) when a topic has no subscriber after wait_s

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
    events: dict[str, int] = field(default_factory=dict)    # re-issued resets / parameter changes
    max_lateness_s: float = 0.0
    wall_duration_s: float = 0.0
    unmatched: tuple[str, ...] = ()     # topics (as published) that had no subscriber when replay started


def default_topics(reader: BagReader) -> list[str]:
    meta = reader.metadata.get(METADATA_NAME)
    if meta is not None:
        if meta.get(MetaKey.KIND) == GROUP_KIND:
            group = (*GROUP_INPUT_TOPICS, f"muscles/{EMG}")          # the commands and the EMG blocks
            inputs = [t for t in reader.topics if any(t == g or t.endswith("/" + g) for g in group)]
        else:
            inputs = [t for t in reader.topics
                      if t.rsplit("/", 1)[-1].removesuffix(STAMPED_SUFFIX) in (*INPUT_TOPICS, EMG)]
        sent = [t for t in inputs if reader.topics[t].message_count > 0]     # inputs never sent: nothing to replay
        if sent or inputs:
            return sent or inputs
    return list(reader.topics)


@dataclass(frozen=True)
class ReplayEvent:
    """A recorded event of the node (``events``): re-issued at its log time."""

    log_time: int
    kind: str                        # "reset" or "parameters"
    parameters: tuple[Any, ...] = ()  # rcl_interfaces/msg/Parameter for "parameters"


def recorded_events(reader: BagReader) -> list[ReplayEvent]:
    """The node's resets (its ``<fqn>: event`` statuses of kind reset on /diagnostics) and
    parameter changes (its ParameterEvents on /parameter_events), in log-time order."""
    from rcl_interfaces.msg import ParameterEvent
    from rclpy.serialization import deserialize_message

    fqn = (reader.metadata.get(METADATA_NAME) or {}).get(MetaKey.NODE, "")
    if not fqn:
        return []
    out: list[ReplayEvent] = []
    if DIAGNOSTICS in reader.topics:
        for m in reader.messages([DIAGNOSTICS]):
            for st in decode_cdr(m.data, reader.topics[DIAGNOSTICS].msgtype)["status"]:
                if st["name"] == fqn + EVENT_SUFFIX and st["hardware_id"] == "reset":
                    out.append(ReplayEvent(m.log_time, "reset"))
    if PARAMETER_EVENTS in reader.topics:
        for m in reader.messages([PARAMETER_EVENTS]):
            ev = deserialize_message(bytes(m.data), ParameterEvent)
            if ev.node == fqn and ev.changed_parameters:
                out.append(ReplayEvent(m.log_time, "parameters", tuple(ev.changed_parameters)))
    return sorted(out, key=lambda e: e.log_time)


def _restamp(data: bytes, rate: float, t_first: int, start_ns: int) -> bytes:
    """A recorded message whose CDR starts with a std_msgs/Header (PointStamped, JointState):
    its stamp moved onto the replay's clock, start_ns + (stamp - t_first) / rate; a zero stamp
    (the receive time) stays zero."""
    order = "<" if data[1] == 1 else ">"
    sec, nsec = struct.unpack_from(order + "iI", data, 4)
    stamp = sec * 1_000_000_000 + nsec
    if stamp == 0:
        return data
    new = start_ns + int((stamp - t_first) / rate)
    out = bytearray(data)
    struct.pack_into(order + "iI", out, 4, *divmod(new, 1_000_000_000))
    return bytes(out)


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
               log: Callable[[str], None] | None = None,
               warn: Callable[[str], None] | None = None) -> ReplayStats:
    """Publish the bag; ``log`` / ``warn`` receive the progress and warning lines (default: the node's
    logger).  Raises RecordingError (also: no subscriber with ``require_subscribers``)."""
    from rosgraph_msgs.msg import Clock

    say = log or (lambda s: node.get_logger().info(s))
    warning = warn or (lambda s: node.get_logger().warning(s))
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
    unmatched = tuple(names[t] for t, p in pubs.items() if p.get_subscription_count() == 0)
    if unmatched and not should_stop():
        import os

        problem = (f"no subscriber on {', '.join(unmatched)} after waiting {options.wait_s:g} s "
                   f"(ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID', '0') or '0'}): is the node running, "
                   "in this namespace (--namespace) and domain?")
        if options.require_subscribers:
            raise RecordingError(problem + " Nothing replayed (--require-subscribers).")
        warning("WARNING: " + problem + " Replaying anyway; nothing may receive it.")

    messages: list[Any] = list(reader.messages(topics))
    stamped = {t for t in topics if reader.topics[t].msgtype in _HEADER_FIRST}
    events = recorded_events(reader) if options.events and options.topics is None else []
    if events:
        messages = sorted(messages + events, key=lambda m: m.log_time)
    stats = ReplayStats(published={t: 0 for t in topics}, events={"reset": 0, "parameters": 0},
                        unmatched=unmatched)
    if not messages:
        say(f"{bag}: no messages on {topics}")
        return stats
    moved = f" as {[names[t] for t in topics]}" if options.namespace is not None else ""
    say(f"replaying {len(messages)} messages on {topics}{moved} at rate {options.rate}")
    t_first = messages[0].log_time
    issue, lead = _event_issuer(node, reader, options, names) if events else (None, 0.0)
    grid = _grid_phase(node, reader, names, options) if stamped else None
    clock_msg = Clock()
    clock_period = 1.0 / options.clock_hz if options.clock_hz else 0.0
    wall0 = time.monotonic()
    while True:
        start = time.monotonic()
        start_ros = node.get_clock().now().nanoseconds      # the same instant on the stamps' clock
        if grid is not None:                                # start on the target's tick phase
            wait_ns = (grid[0] - (grid[1] + start_ros - t_first)) % grid[2]
            time.sleep(wait_ns / 1e9)
            start += wait_ns / 1e9
            start_ros += wait_ns
        next_clock = start
        for m in messages:
            due = start + (m.log_time - t_first) / 1e9 / options.rate
            if isinstance(m, ReplayEvent):
                due -= lead
            while True:
                if should_stop():
                    stats.wall_duration_s = time.monotonic() - wall0
                    _flush(pubs.values())
                    return stats
                now = time.monotonic()
                if clock_pub is not None and now >= next_clock:
                    # the bag's time at this wall time, but never past the message not yet out: a
                    # replay held up (a loaded machine) must not let /clock pass an input (or, at
                    # the end, the bag) before that input is published
                    bag_ns = min(t_first + int((now - start) * options.rate * 1e9), m.log_time)
                    clock_msg.clock.sec, clock_msg.clock.nanosec = divmod(bag_ns, 1_000_000_000)
                    clock_pub.publish(clock_msg)
                    stats.clock_messages += 1
                    next_clock += clock_period
                wake = due if clock_pub is None else min(due, next_clock)
                if now >= due:
                    break
                time.sleep(max(0.0, min(wake - now, 0.05)))
            if isinstance(m, ReplayEvent):
                assert issue is not None
                issue(m)
                stats.events[m.kind] += 1
                continue
            data = bytes(m.data)
            if m.topic in stamped:            # the stamps follow the replay's clock
                data = _restamp(data, options.rate, t_first, start_ros)
            pubs[m.topic].publish(data)
            stats.published[m.topic] += 1
            stats.max_lateness_s = max(stats.max_lateness_s, time.monotonic() - due)
        stats.loops += 1
        if not options.loop:
            break
    stats.wall_duration_s = time.monotonic() - wall0
    _flush(pubs.values())
    return stats


_HEADER_FIRST = frozenset({"geometry_msgs/msg/PointStamped", "sensor_msgs/msg/JointState"})


def _grid_phase(node: Any, reader: BagReader, names: dict[str, str],
                options: ReplayOptions) -> tuple[int, int, int] | None:
    """(a tick stamp of the live target, the recording's first tick stamp, the period) so the
    replay can start on the target's tick phase: restamped commands then sit where they sat
    between the recorded ticks, and an interpolated x_0 is the recorded one (rate 1 only; None
    when the bag or the target shows no tick)."""
    from rclpy.wait_for_message import wait_for_message
    from sensor_msgs.msg import JointState

    meta = reader.metadata.get(METADATA_NAME) or {}
    recorded = [t for t in reader.topics if t.rsplit("/", 1)[-1] == "applied_input"]
    if options.rate != 1.0 or len(recorded) != 1 or not meta.get(MetaKey.NODE):
        return None
    try:
        rate_hz = float(json_value(meta, MetaKey.PARAMETERS).get("rate_hz", 1000.0))
    except (RecordingError, ValueError, AttributeError):
        return None
    first = next(iter(reader.messages(recorded)), None)
    if first is None or first.data[1] != 1:
        return None
    sec, nsec = struct.unpack_from("<iI", first.data, 4)
    prefix = recorded[0].rsplit("/", 1)[0]
    target = next((names[t] for t in names if t.startswith(prefix + "/")), None)
    if target is None:
        return None
    ok, msg = wait_for_message(JointState, node, target.rsplit("/", 1)[0] + "/applied_input",
                               time_to_wait=max(options.wait_s, 1.0))
    if not ok:
        return None
    live = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
    return live, sec * 1_000_000_000 + nsec, int(round(1e9 / rate_hz))


def _event_issuer(node: Any, reader: BagReader, options: ReplayOptions,
                  names: dict[str, str]) -> tuple[Callable[[ReplayEvent], None], float]:
    """Re-issue recorded events to the target node (the recorded one, or moved by --namespace):
    ~/reset calls and set_parameters requests, asynchronously (the timeline orders them); and
    the one-way latency of a request [s] (half the fastest of five get_parameters round trips),
    by which each is sent early, so the target receives it when the recorded node did."""
    from rcl_interfaces.srv import GetParameters, SetParameters
    from std_srvs.srv import Trigger

    fqn = (reader.metadata.get(METADATA_NAME) or {}).get(MetaKey.NODE, "")
    if options.namespace is not None:
        fqn = options.namespace.rstrip("/") + "/" + fqn.rsplit("/", 1)[-1]
    reset = node.create_client(Trigger, f"{fqn}/reset")
    setp = node.create_client(SetParameters, f"{fqn}/set_parameters")
    for cli in (reset, setp):
        cli.wait_for_service(timeout_sec=max(options.wait_s, 0.1))

    pending: list[Any] = []

    def issue(ev: ReplayEvent) -> None:
        # in order: calls to two services may be served in either order, so an event waits for
        # the one before it (a replay running late would otherwise send them together)
        if pending and node.executor is not None and not pending[-1].done():
            node.executor.spin_until_future_complete(pending[-1], timeout_sec=1.0)
        if ev.kind == "reset":
            fut = reset.call_async(Trigger.Request())
        else:
            fut = setp.call_async(SetParameters.Request(parameters=list(ev.parameters)))
        pending[:] = [fut]

    lead = 0.0
    getp = node.create_client(GetParameters, f"{fqn}/get_parameters")
    if node.executor is not None and getp.wait_for_service(timeout_sec=max(options.wait_s, 0.1)):
        trips = []
        for _ in range(5):
            t0 = time.monotonic()
            fut = getp.call_async(GetParameters.Request(names=["rate_hz"]))
            node.executor.spin_until_future_complete(fut, timeout_sec=1.0)
            if fut.done():
                trips.append(time.monotonic() - t0)
        lead = min(trips) / 2 if trips else 0.0
    node.destroy_client(getp)
    return issue, lead


def _flush(pubs: Any) -> None:
    """Let reliable readers acknowledge the last messages before the publishers go away."""
    from rclpy.duration import Duration

    for p in pubs:
        try:
            p.wait_for_all_acked(Duration(seconds=1))
        except Exception:  # best-effort publishers or an rmw without the call: nothing to wait for
            pass
