"""QoS profiles between rclpy and ``muscle_ros.recording.qos`` (the form rosbag2 stores), written once.

``from_rclpy`` / ``to_rclpy`` convert every policy and duration exactly (the rmw integer codes
and nanoseconds both ways).  On top of them: ``offered_qos``
(what the graph reports a topic's publishers offer, as ``ros2 bag record`` stores it),
``subscription_qos`` (a reader matching all of them) and ``publisher_qos`` (a writer replaying a
recorded topic).  The recording layer stays free of rclpy; everything rclpy-shaped is here.
"""

from __future__ import annotations

from typing import Any, Sequence

from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy

from ..recording.qos import Durability, History, Liveliness, QosDuration, QosProfile, Reliability, keep_last

__all__ = ["from_rclpy", "to_rclpy", "offered_qos", "subscription_qos", "publisher_qos"]

_MAX_NS = 2**63 - 1


def _duration(d: Any) -> QosDuration:
    return QosDuration.from_ns(min(int(getattr(d, "nanoseconds", 0)), _MAX_NS))


def from_rclpy(q: Any) -> QosProfile:
    """Our QosProfile from an rclpy QoSProfile (e.g. as the graph reports a publisher's)."""
    return QosProfile(
        history=History.parse(int(q.history), "history"),
        depth=int(q.depth),
        reliability=Reliability.parse(int(q.reliability), "reliability"),
        durability=Durability.parse(int(q.durability), "durability"),
        deadline=_duration(q.deadline),
        lifespan=_duration(q.lifespan),
        liveliness=Liveliness.parse(int(q.liveliness), "liveliness"),
        liveliness_lease_duration=_duration(q.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(q.avoid_ros_namespace_conventions),
    )


def to_rclpy(p: QosProfile) -> QoSProfile:
    """The rclpy QoSProfile of ours (every policy; durations in ns, infinite = 2^63 - 1 ns)."""
    return QoSProfile(
        history=HistoryPolicy(p.history.code),
        depth=p.depth,
        reliability=ReliabilityPolicy(p.reliability.code),
        durability=DurabilityPolicy(p.durability.code),
        deadline=Duration(nanoseconds=min(p.deadline.ns, _MAX_NS)),
        lifespan=Duration(nanoseconds=min(p.lifespan.ns, _MAX_NS)),
        liveliness=LivelinessPolicy(p.liveliness.code),
        liveliness_lease_duration=Duration(nanoseconds=min(p.liveliness_lease_duration.ns, _MAX_NS)),
        avoid_ros_namespace_conventions=p.avoid_ros_namespace_conventions,
    )


def offered_qos(node: Any, topic: str, *, own: bool = False) -> tuple[QosProfile, ...]:
    """The QoS profiles the publishers of ``topic`` offer, as the ROS graph reports them
    (``get_publishers_info_by_topic``, what rosbag2's recorder stores: rosbag2_transport
    recorder.cpp ``offered_qos_profiles_for_topic``).  ``own``: only ``node``'s own publishers.
    Fast DDS reports history UNKNOWN and depth 0 for every endpoint (history and depth are
    not part of DDS discovery); rosbag2 stores them so, and so do we."""
    infos = node.get_publishers_info_by_topic(topic)
    if own:
        me = (node.get_name(), node.get_namespace())
        infos = [i for i in infos if (i.node_name, i.node_namespace) == me]
    return tuple(from_rclpy(i.qos_profile) for i in infos)


def subscription_qos(offered: Sequence[QosProfile], depth: int = 100) -> QoSProfile:
    """A reader QoS that matches all offered writer profiles (rosbag2's adaptive rule: best
    effort if any publisher is, transient local only if all are)."""
    best_effort = any(p.reliability is Reliability.BEST_EFFORT for p in offered)
    transient = bool(offered) and all(p.durability is Durability.TRANSIENT_LOCAL for p in offered)
    return to_rclpy(keep_last(Reliability.BEST_EFFORT if best_effort else Reliability.RELIABLE, depth,
                             Durability.TRANSIENT_LOCAL if transient else Durability.VOLATILE))


def publisher_qos(recorded: Sequence[QosProfile], min_depth: int = 10) -> QoSProfile:
    """A writer QoS replaying a recorded topic: the first recorded publisher's reliability and
    durability (best effort / transient local kept, anything else reliable / volatile), KEEP_LAST
    at least ``min_depth``."""
    p = recorded[0] if recorded else QosProfile()
    return to_rclpy(keep_last(
        Reliability.BEST_EFFORT if p.reliability is Reliability.BEST_EFFORT else Reliability.RELIABLE,
        max(p.depth, min_depth),
        Durability.TRANSIENT_LOCAL if p.durability is Durability.TRANSIENT_LOCAL else Durability.VOLATILE))
