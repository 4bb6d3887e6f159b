"""Clocks without DDS traffic: the stamp gate and its parameters, the sim clock watch, the health
message while the sim clock does not move, and the stamped callbacks of both node kinds (built
in-process, callbacks fed serialized messages directly)."""

from __future__ import annotations

import math

import pytest

from muscle_ros.ros.engine.clocks import ClockState, ClockWatch, StampGate, StampLimits, skew_cause
from muscle_ros.ros.errors import ParameterError
from muscle_ros.ros.engine.params import DEFAULTS, parse_params

S = 1_000_000_000
WALL = 1_766_000_000 * S            # a wall-clock time (December 2025)


def test_stamp_limits_auto_and_explicit():
    assert DEFAULTS.stamp_limits() == StampLimits(50_000_000, S)           # 1 kHz: 5 x 2 ms < 50 ms floor
    slow = parse_params({"rate_hz": 10.0})
    assert slow.stamp_limits() == StampLimits(S, S)                       # 5 x 0.2 s
    p = parse_params({"max_stamp_skew_s": 0.2, "max_stamp_age_s": 3.0})
    assert p.stamp_limits() == StampLimits(200_000_000, 3 * S)
    off = parse_params({"max_stamp_skew_s": math.inf, "max_stamp_age_s": "auto"})
    assert off.stamp_limits().ahead_ns >= 2**62
    for bad in (0.0, -1.0, "soon", math.nan, True):
        with pytest.raises(ParameterError, match="max_stamp_skew_s"):
            parse_params({"max_stamp_skew_s": bad})


def test_stamp_gate_refuses_other_clocks_and_keeps_zero_stamps():
    gate = StampGate(StampLimits(50_000_000, S), sim_time=False)
    now = WALL
    assert gate.offset(0, now) is None                                  # unset stamp: the receive time
    assert gate.offset(now, now) is None
    assert gate.offset(now + 50_000_000, now) is None                   # at the limit: accepted
    assert gate.offset(now + 50_000_001, now) == 50_000_001
    assert gate.offset(now - S, now) is None
    assert gate.offset(now - S - 1, now) == -S - 1
    assert gate.offset(now + 5 * S, now) == 5 * S
    assert gate.offset(now - 5 * S, now) == -5 * S
    msg = gate.message("insertion_displacement_stamped", 5 * S, now + 5 * S, now)
    assert "5.000 s ahead of" in msg and "not synchronised" in msg


def test_stamp_gate_sim_time_slack_is_the_recent_clock_step():
    watch = ClockWatch(sim_time=True)
    gate = StampGate(StampLimits(50_000_000, S), sim_time=True, watch=watch)
    watch.changed(0, 10 * S)                       # the first /clock: no step
    assert watch.step_ns == 0
    for k in range(1, 5):                          # a 40 Hz /clock at rate 2: 50 ms sim steps
        watch.changed(10 * S + (k - 1) * 50_000_000, 10 * S + k * 50_000_000)
    assert watch.step_ns == 50_000_000
    now = 10 * S + 200_000_000
    assert gate.offset(now + 90_000_000, now) is None           # within limit + one /clock step
    assert gate.offset(now + 101_000_000, now) == 101_000_000
    watch.changed(now, now + 5 * S)                # a jump beyond SIM_CATCH_UP_S is not a step
    assert watch.step_ns == 50_000_000


def test_skew_causes_name_the_clocks():
    assert "wall (system) time" in skew_cause(WALL - 20 * S, WALL, WALL + 1000, sim_time=True)
    assert "use_sim_time: true" in skew_cause(-WALL + 20 * S, 20 * S, WALL, sim_time=False)
    assert "another sim clock" in skew_cause(5 * S, 25 * S, WALL, sim_time=True)
    assert "NTP" in skew_cause(5 * S, WALL + 5 * S, WALL, sim_time=False)
    assert "no /clock has arrived" in skew_cause(25 * S, 25 * S, WALL, sim_time=True)


def test_clock_watch_states_and_backward_jumps():
    w = ClockWatch(sim_time=True)
    assert w.look(0, 1.0) is ClockState.WAITING
    assert w.changed(0, 100 * S) is None
    assert w.look(100 * S, 2.0) is ClockState.RUNNING
    assert w.look(100 * S + S // 2, 3.0) is ClockState.RUNNING
    assert w.sim_rate == pytest.approx(0.5)
    assert w.look(100 * S + S // 2, 4.0) is ClockState.PAUSED
    jump = w.changed(101 * S, 100 * S)
    assert jump is not None and jump.delta_ns == -S and w.jumps_back == 1
    assert ClockWatch(sim_time=False).look(WALL, 1.0) is ClockState.WALL


def test_health_names_the_clock_not_the_rate():
    from diagnostic_msgs.msg import DiagnosticStatus

    from muscle_ros.ros.nodes.diagnostics import HealthInputs, assess
    from muscle_ros.ros.runtime.timing import TickStats

    empty = TickStats(1_000_000).window()
    waiting = assess(HealthInputs(1000.0, empty, 0, 0, 0, (), 0, "", 0, "waiting for /clock (x)"))
    assert waiting.level == DiagnosticStatus.WARN and waiting.message == "waiting for /clock (x)"
    plain = assess(HealthInputs(1000.0, empty, 0, 0, 0, (), 0, "", 0))
    assert plain.level == DiagnosticStatus.ERROR and "no ticks" in plain.message


def test_cores_count_skewed_stamps_as_rejected():
    from muscle_ros.ros.engine.core import Channel, MuscleCore, Verdict
    from muscle_ros.ros.engine.group_core import GroupCore
    from muscle_ros.ros.engine.group_params import parse_group
    from muscle_ros.ros.engine.params import build_chain

    p = parse_params({"drive": "displacement"})
    core = MuscleCore(p, build_chain(p))
    assert core.stamp_skewed(Channel.INSERTION_DISPLACEMENT) is Verdict.REJECTED_SKEWED
    cnt = core.counters(Channel.INSERTION_DISPLACEMENT)
    assert (cnt.received, cnt.rejected_skewed, cnt.rejected) == (1, 1, 1)
    assert core.total_rejected() == 1
    g = parse_group({"muscles": ["a", "b", "c"], "b.joint": "elbow", "b.drive": "displacement",
                     "b.moment_arm": 0.03})
    from muscle_ros.ros.engine.group_params import build_chains

    gc = GroupCore(g, build_chains(g))
    assert gc.joint_state_skewed() is Verdict.REJECTED_SKEWED
    assert gc.rejected()[Channel.INSERTION_DISPLACEMENT.value].tolist() == [0, 1, 0]


# -- the nodes' stamped callbacks (in-process nodes, no loop started) ----------------------------

@pytest.fixture
def rclpy_ctx(domain_id):
    rclpy = pytest.importorskip("rclpy")
    from rclpy.context import Context

    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    yield ctx
    ctx.try_shutdown()


def _cb(node, name):
    for sub, (_take, _cls, cb) in zip(node.subs, node._takers, strict=True):
        if sub.topic_name.endswith(name):
            return cb
    raise AssertionError(f"no subscription {name}")


def _point(x: float, stamp_ns: int) -> bytes:
    from geometry_msgs.msg import PointStamped
    from rclpy.serialization import serialize_message

    m = PointStamped()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(stamp_ns, S)
    m.point.x = x
    return serialize_message(m)


def _joints(names, q, stamp_ns: int) -> bytes:
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    m = JointState()
    m.name = list(names)
    m.position = [float(v) for v in q]
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(stamp_ns, S)
    return serialize_message(m)


@pytest.mark.ros
def test_single_node_refuses_skewed_stamps(rclpy_ctx):
    from rclpy.parameter import Parameter

    from muscle_ros.ros.engine.core import Channel
    from muscle_ros.ros.nodes.single_node import MuscleNode

    node = MuscleNode(context=rclpy_ctx, parameter_overrides=[Parameter("drive", value="displacement")])
    try:
        cb = _cb(node, "insertion_displacement_stamped")
        core = node.core
        now = WALL
        cb(_point(-0.004, now + 5 * S), now, None)          # 5 s ahead: refused
        cb(_point(-0.003, now - 5 * S), now, None)          # 5 s behind: refused
        assert core.skewed[Channel.INSERTION_DISPLACEMENT.value] == 2
        cb(_point(-0.002, now + 10_000_000), now, None)     # 10 ms ahead: applied as before
        cb(_point(-0.001, 0), now, None)                    # zero stamp: the receive time
        cnt = core.counters(Channel.INSERTION_DISPLACEMENT)
        assert (cnt.received, cnt.rejected_skewed, cnt.rejected) == (4, 2, 2)
        assert core.held[Channel.INSERTION_DISPLACEMENT.value] == -0.001
        delay = round(node.params.input_delay_s() * S)
        core.step(now + delay)                               # (displacement drive: x_0 is applied)
        assert core.applied[2] == -0.001                     # the zero-stamped sample, at its receive time
        core.step(now + 10_000_000 + delay)
        assert -0.002 <= core.applied[2] <= -0.001
    finally:
        node.destroy_node()


@pytest.mark.ros
def test_joint_nodes_refuse_skewed_joint_states(rclpy_ctx):
    from rclpy.parameter import Parameter

    from muscle_ros.ros.engine.core import Channel
    from muscle_ros.ros.nodes.group_node import MuscleGroupNode
    from muscle_ros.ros.nodes.single_node import MuscleNode

    single = MuscleNode(context=rclpy_ctx, parameter_overrides=[
        Parameter("drive", value="displacement"), Parameter("joint", value="elbow"),
        Parameter("moment_arm", value=0.03)])
    group = MuscleGroupNode(context=rclpy_ctx, parameter_overrides=[
        Parameter("muscles", value=["biceps", "deltoid"]), Parameter("biceps.drive", value="displacement"),
        Parameter("biceps.joint", value="elbow"), Parameter("biceps.moment_arm", value=0.03)])
    try:
        now = WALL
        for node in (single, group):
            cb = _cb(node, "joint_states")
            cb(_joints(["elbow"], [0.5], now + 5 * S), now, None)
            cb(_joints(["elbow"], [0.6], now - 5 * S), now, None)
            cb(_joints(["elbow"], [0.7], now), now, None)
        c = Channel.INSERTION_DISPLACEMENT.value
        assert single.core.skewed[c] == 2 and single.core.received[c] == 3
        single.core.step(now + 10 * S)
        assert single.core.q == 0.7
        assert group.core.rejected_skewed[c].tolist() == [2, 0]
        assert group.core.received[c].tolist() == [3, 0]
        assert group.core.joints.timed[0].at(now + 10 * S) == 0.7
    finally:
        single.destroy_node()
        group.destroy_node()


def _sim_nodes(ctx):
    from rclpy.parameter import Parameter

    from muscle_ros.ros.nodes.group_node import MuscleGroupNode
    from muscle_ros.ros.nodes.single_node import MuscleNode

    sim = Parameter("use_sim_time", value=True)
    return (MuscleNode(context=ctx, parameter_overrides=[sim]),
            MuscleGroupNode(context=ctx, parameter_overrides=[sim, Parameter("muscles", value=["a", "b"])]))


@pytest.mark.ros
def test_sim_time_nodes_wait_for_clock_and_record_backward_jumps(rclpy_ctx):
    """Both node kinds on sim time: 'waiting for /clock' in diagnostics (no overload line) until the
    clock is set; a clock set backwards re-anchors the loop and is published/recorded as an event."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message
    from rclpy.time import Time

    nodes = _sim_nodes(rclpy_ctx)
    try:
        for node in nodes:
            sent: list[object] = []
            node._publish_diagnostics_array = lambda topic, pub, arr, sent=sent: sent.append(arr)
            # the group writes its report as CDR bytes (diag_cdr): decoded here to the same message
            node._publish_diagnostics_cdr = lambda topic, pub, data, sent=sent: sent.append(
                deserialize_message(data, DiagnosticArray))
            node._publish_diagnostics()
            node._publish_diagnostics()
            first = sent[-1].status[0]
            assert first.level == b"\x01" and first.message.startswith("waiting for /clock"), first
            assert {kv.key: kv.value for kv in first.values}["clock"] == "waiting for /clock"
            clock = node.get_clock()
            for t in (100 * S, 100 * S + 25_000_000, 100 * S + 50_000_000):
                clock.set_ros_time_override(Time(nanoseconds=t))
            assert node.loop.clock.step_ns == 25_000_000 and node.loop.scheduler.rebases == 0
            node._publish_diagnostics()
            running = {kv.key: kv.value for kv in sent[-1].status[0].values}
            assert running["clock"] == "sim" and "waiting" not in sent[-1].status[0].message
            n_sent = len(sent)
            clock.set_ros_time_override(Time(nanoseconds=40 * S))          # back by 60.05 s
            assert node.loop.scheduler.rebases == 1 and node.loop.clock.jumps_back == 1
            assert len(sent) == n_sent + 1
            ev = sent[-1]
            assert (ev.header.stamp.sec, ev.header.stamp.nanosec) == (40, 0)
            st = ev.status[0]
            assert st.name.endswith(": event") and st.hardware_id == "clock_jump_back" and st.level == b"\x01"
            kv = {k.key: k.value for k in st.values}
            assert kv["event"] == "clock_jump_back" and int(kv["to_ns"]) == 40 * S
            assert int(kv["from_ns"]) == 100 * S + 50_000_000
    finally:
        for node in nodes:
            node.destroy_node()
