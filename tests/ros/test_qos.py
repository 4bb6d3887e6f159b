"""QoS conversion between rclpy and the recording layer (muscle_ros.ros.qos, written
once): both directions exact for every policy value and duration, the msgs_spec profiles, the
adaptive reader/writer rules, and a real publisher's profile as the ROS graph reports it."""

from __future__ import annotations

import itertools
import time

import pytest

pytest.importorskip("rclpy")

import rclpy
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64

from muscle_ros.recording.qos import (
    INFINITE,
    UNSPECIFIED,
    Durability,
    History,
    Liveliness,
    QosDuration,
    QosProfile,
    Reliability,
    keep_last,
    parse_qos,
)
from muscle_ros.ros.contract import load_contract, load_group_contract
from muscle_ros.ros.qos import from_rclpy, offered_qos, publisher_qos, subscription_qos, to_rclpy


def _ours(**kw: object) -> QosProfile:
    return QosProfile(**kw)  # type: ignore[arg-type]


def test_every_policy_value_round_trips_both_ways():
    # history x reliability x durability x liveliness, every member (rmw codes = rclpy's enums)
    for h, r, d, lv in itertools.product(History, Reliability, Durability, Liveliness):
        ours = _ours(history=h, depth=7, reliability=r, durability=d, liveliness=lv)
        ros = to_rclpy(ours)
        assert (ros.history.name, ros.reliability.name, ros.durability.name, ros.liveliness.name) == \
            (h.name, r.name, d.name, lv.name)
        assert from_rclpy(ros) == ours
        assert to_rclpy(from_rclpy(ros)) == ros


@pytest.mark.parametrize("dur", [INFINITE, UNSPECIFIED, QosDuration(0, 1), QosDuration(1, 500_000_000),
                                 QosDuration(3600, 999_999_999)])
def test_durations_round_trip_both_ways(dur):
    ours = _ours(deadline=dur, lifespan=dur, liveliness_lease_duration=dur, avoid_ros_namespace_conventions=True)
    ros = to_rclpy(ours)
    assert ros.deadline.nanoseconds == ros.lifespan.nanoseconds == dur.sec * 10**9 + dur.nsec
    assert ros.avoid_ros_namespace_conventions is True
    assert from_rclpy(ros) == ours


def test_rclpy_profiles_round_trip():
    profiles = [
        QoSProfile(depth=10),
        QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.BEST_EFFORT,
                   durability=DurabilityPolicy.TRANSIENT_LOCAL),
        QoSProfile(depth=1, deadline=Duration(seconds=2, nanoseconds=5), lifespan=Duration(nanoseconds=7),
                   liveliness=LivelinessPolicy.MANUAL_BY_TOPIC, liveliness_lease_duration=Duration(seconds=3)),
        rclpy.qos.qos_profile_sensor_data, rclpy.qos.qos_profile_system_default, rclpy.qos.qos_profile_parameters,
    ]
    for q in profiles:
        assert to_rclpy(from_rclpy(q)) == q
    # and what bags store survives: rclpy -> ours -> YAML text -> ours
    q = profiles[2]
    assert parse_qos([from_rclpy(q).to_dict()]) == (from_rclpy(q),)


def test_contract_profiles_are_the_plain_rclpy_ones():
    """msgs_spec profiles: KEEP_LAST depth, the reliability, VOLATILE, everything else the rmw
    default, exactly as rclpy.qos.QoSProfile(depth=...) leaves it."""
    specs = {t.qos for c in (load_contract(), load_group_contract()) for t in c.topics}
    assert {s.reliability.value for s in specs} == {"reliable", "best_effort"}
    for s in specs:
        rel = ReliabilityPolicy.RELIABLE if s.reliability.value == "reliable" else ReliabilityPolicy.BEST_EFFORT
        assert s.to_rclpy() == QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=s.depth, reliability=rel,
                                          durability=DurabilityPolicy.VOLATILE)
        assert from_rclpy(s.to_rclpy()) == s.to_profile()


def test_adaptive_reader_and_replay_writer():
    rel, be = keep_last(Reliability.RELIABLE, 10), keep_last(Reliability.BEST_EFFORT, 5)
    tl = keep_last(Reliability.RELIABLE, 1, Durability.TRANSIENT_LOCAL)
    assert subscription_qos([rel, rel]).reliability is ReliabilityPolicy.RELIABLE
    assert subscription_qos([rel, be]).reliability is ReliabilityPolicy.BEST_EFFORT     # any best effort
    assert subscription_qos([tl, tl]).durability is DurabilityPolicy.TRANSIENT_LOCAL    # all transient local
    assert subscription_qos([tl, rel]).durability is DurabilityPolicy.VOLATILE
    assert subscription_qos([]).durability is DurabilityPolicy.VOLATILE
    assert subscription_qos([rel], depth=100).depth == 100
    assert publisher_qos([be]) == QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
    assert publisher_qos([keep_last(Reliability.RELIABLE, 50, Durability.TRANSIENT_LOCAL)]) == \
        QoSProfile(depth=50, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    assert publisher_qos([]) == QoSProfile(depth=10)
    # Fast DDS-style graph report: history unknown, depth 0 -> KEEP_LAST 10
    unknown = _ours(history=History.UNKNOWN, depth=0, reliability=Reliability.RELIABLE)
    assert publisher_qos([unknown]) == QoSProfile(depth=10)


@pytest.mark.ros
def test_a_real_publishers_profile_as_the_graph_reports_it(domain_id):
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    try:
        node = rclpy.create_node("qos_probe", namespace="/q", context=ctx)
        want = _ours(history=History.KEEP_LAST, depth=4, reliability=Reliability.BEST_EFFORT,
                     durability=Durability.TRANSIENT_LOCAL, deadline=QosDuration(2, 500_000_000),
                     lifespan=QosDuration(30, 0), liveliness=Liveliness.AUTOMATIC,
                     liveliness_lease_duration=QosDuration(5, 0))
        node.create_publisher(Float64, "/q/x", to_rclpy(want))
        end = time.monotonic() + 10.0
        got: tuple[QosProfile, ...] = ()
        while not got and time.monotonic() < end:
            got = offered_qos(node, "/q/x", own=True)
            time.sleep(0.01)
        assert len(got) == 1
        p = got[0]
        # history and depth are not part of DDS discovery (Fast DDS reports unknown/0); the rest is
        assert (p.reliability, p.durability, p.deadline, p.lifespan, p.liveliness, p.liveliness_lease_duration) == \
            (want.reliability, want.durability, want.deadline, want.lifespan, want.liveliness,
             want.liveliness_lease_duration)
        node.destroy_node()
    finally:
        ctx.try_shutdown()
