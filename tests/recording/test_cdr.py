"""serialize_cdr against rosbags' own serializer (rclpy's serialize_message pads and leaves bytes uninitialised)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

rclpy_serialization = pytest.importorskip("rclpy.serialization")
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue  # noqa: E402
from geometry_msgs.msg import WrenchStamped  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402

from muscle_ros.recording import CdrError, fix_cdr, serialize_cdr  # noqa: E402
from muscle_ros.recording.cdr import msgtype_of  # noqa: E402

TS = get_typestore(Stores.ROS2_JAZZY)


def to_rosbags(msg):
    """Field-by-field copy of an rclpy message into the rosbags message class."""
    cls = TS.types[msgtype_of(type(msg))]
    kwargs = {}
    for name, ftype in msg.get_fields_and_field_types().items():
        value = getattr(msg, name)
        if hasattr(value, "get_fields_and_field_types"):
            value = to_rosbags(value)
        elif ftype.startswith("sequence<") and "/" in ftype:
            value = [to_rosbags(v) for v in value]
        elif ftype in ("sequence<double>", "sequence<float>"):
            value = np.array(value, dtype=np.float64 if ftype == "sequence<double>" else np.float32)
        elif ftype == "octet":
            value = value[0] if isinstance(value, bytes) else int(value)
        kwargs[name] = value
    return cls(**kwargs)


def rosbags_cdr(msg) -> bytes:
    return bytes(TS.serialize_cdr(to_rosbags(msg), msgtype_of(type(msg))))


def joint_state(names, pos, vel, eff, frame="", sec=0):
    m = JointState()
    m.header.frame_id = frame
    m.header.stamp.sec = sec
    m.name, m.position, m.velocity, m.effort = names, pos, vel, eff
    return m


def test_rclpy_serialize_message_is_wrong_as_documented():
    """The bug we fix: too long when sequences are empty; padding bytes are not part of the data."""
    m = joint_state(["x0", "x1"], [1.0, 2.0], [], [], frame="base", sec=5)
    raw = rclpy_serialization.serialize_message(m)
    exact = rosbags_cdr(m)
    assert len(raw) == len(exact) + 8
    assert raw[: len(exact)][:4] == exact[:4]
    assert serialize_cdr(m) == exact


@pytest.mark.parametrize("msg", [
    Float64(data=3.5),
    Float64(data=-1e-300),
    WrenchStamped(),
    joint_state([], [], [], []),
    joint_state(["x0"], [0.1], [0.2], [0.3], frame="muscle"),
    joint_state(["external_force", "activation", "insertion_displacement"], [10.0, 1.0, -0.01], [], []),
    DiagnosticArray(),
    DiagnosticArray(status=[DiagnosticStatus(level=b"\x01", name="muscle: rate", message="ok", hardware_id="hw",
                                             values=[KeyValue(key="rate_hz", value="1000.0"),
                                                     KeyValue(key="overruns", value="0")])]),
], ids=lambda m: type(m).__name__)
def test_exact_bytes_equal_rosbags(msg):
    w = WrenchStamped()
    if isinstance(msg, WrenchStamped):
        w.header.frame_id = "insertion"
        w.wrench.force.x = 12.5
        msg = w
    exact = rosbags_cdr(msg)
    assert serialize_cdr(msg) == exact
    TS.deserialize_cdr(serialize_cdr(msg), msgtype_of(type(msg)))  # rosbags accepts it


names = st.lists(st.text(alphabet="abcxyz_0123456789", max_size=12), max_size=6)
floats = st.lists(st.floats(allow_nan=False), max_size=6)
# ROS strings are C strings: no NUL inside (rclpy cuts at the first one).
text = st.text(alphabet=st.characters(blacklist_characters="\x00", max_codepoint=0x2FFF), max_size=7)


@settings(max_examples=150, deadline=None)
@given(names, floats, floats, floats, st.text(alphabet="abc/_", max_size=9), st.integers(0, 2**31 - 1))
def test_joint_state_any_shape(n, p, v, e, frame, sec):
    m = joint_state(n, p, v, e, frame, sec)
    assert serialize_cdr(m) == rosbags_cdr(m)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 3), text,
                          st.lists(st.tuples(text, text), max_size=3)), max_size=4),
       st.text(alphabet="ab", max_size=5))
def test_diagnostic_array_any_shape(statuses, frame):
    m = DiagnosticArray()
    m.header.frame_id = frame
    m.status = [DiagnosticStatus(level=bytes([lvl]), name=name, values=[KeyValue(key=k, value=v) for k, v in kvs])
                for lvl, name, kvs in statuses]
    assert serialize_cdr(m) == rosbags_cdr(m)


@settings(max_examples=60, deadline=None)
@given(text, st.lists(st.floats(allow_nan=False), min_size=6, max_size=6))
def test_wrench_stamped_any_frame(frame, f):
    m = WrenchStamped()
    m.header.frame_id = frame
    (m.wrench.force.x, m.wrench.force.y, m.wrench.force.z,
     m.wrench.torque.x, m.wrench.torque.y, m.wrench.torque.z) = f
    assert serialize_cdr(m) == rosbags_cdr(m)


def test_raw_bytes_fix_and_errors():
    exact = rosbags_cdr(joint_state(["a"], [1.0], [], []))
    assert fix_cdr(exact + b"\xff" * 8, "sensor_msgs/msg/JointState") == exact
    assert fix_cdr(exact, "sensor_msgs/JointState") == exact
    with pytest.raises(CdrError, match="truncated"):
        fix_cdr(exact[:-3], "sensor_msgs/msg/JointState")
    with pytest.raises(CdrError, match="little-endian"):
        fix_cdr(b"\x00\x00\x00\x00" + exact[4:], "sensor_msgs/msg/JointState")
