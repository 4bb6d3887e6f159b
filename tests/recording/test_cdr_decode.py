"""decode_cdr against rosbags' deserializer; JointState's kept names give what a full decode gives."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings, strategies as st
from rosbags.typesys import Stores, get_typestore

from muscle_ros.recording import cdr_decode
from muscle_ros.recording.cdr_decode import decode_cdr

TS = get_typestore(Stores.ROS2_JAZZY)
JS = "sensor_msgs/msg/JointState"


def joint_state_cdr(names, pos, vel, eff, frame="", sec=0, nanosec=0) -> bytes:
    t = TS.types
    msg = t[JS](header=t["std_msgs/msg/Header"](stamp=t["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec),
                                                 frame_id=frame),
                name=list(names), position=np.array(pos, float), velocity=np.array(vel, float),
                effort=np.array(eff, float))
    return bytes(TS.serialize_cdr(msg, JS))


def full_decode(data: bytes) -> dict:
    """The interpreter's path, field by field from the .msg definition (no kept names)."""
    return cdr_decode._message(cdr_decode._Cursor(data), JS)


def same(a: dict, b: dict) -> None:
    assert a["header"] == b["header"] and a["name"] == b["name"]
    for f in ("position", "velocity", "effort"):
        assert np.array_equal(a[f], b[f])


names = st.lists(st.text(alphabet="abxy/_019", max_size=9), max_size=7)
floats = st.lists(st.floats(allow_nan=False), max_size=5)


@settings(max_examples=150, deadline=None)
@given(st.lists(st.tuples(names, floats, floats, floats, st.sampled_from(["", "m", "frame/x"]),
                          st.integers(0, 2**31 - 1), st.integers(0, 999_999_999)), min_size=1, max_size=6),
       st.booleans())
def test_joint_state_any_sequence(msgs, cold):
    """Messages whose names repeat, change, or share a frame_id, in any order, cold or warm."""
    if cold:
        cdr_decode._names_seen.clear()
    for n, p, v, e, frame, sec, ns in msgs + msgs[::-1]:
        data = joint_state_cdr(n, p, v, e, frame, sec, ns)
        got = decode_cdr(data, JS)
        same(got, full_decode(data))
        back = TS.deserialize_cdr(data, JS)
        assert got["name"] == list(back.name) and got["header"]["frame_id"] == back.header.frame_id
        assert (got["header"]["stamp"]["sec"], got["header"]["stamp"]["nanosec"]) == (sec, ns)
        assert np.array_equal(got["effort"], back.effort)


def test_kept_names_are_not_shared_with_the_caller():
    data = joint_state_cdr(["a", "b"], [1.0, 2.0], [], [3.0, 4.0], "f")
    first = decode_cdr(data, JS)
    first["name"].append("mutated")
    assert decode_cdr(data, JS)["name"] == ["a", "b"]


def test_other_types_take_the_interpreter():
    data = bytes(TS.serialize_cdr(TS.types["std_msgs/msg/Float64"](data=2.5), "std_msgs/msg/Float64"))
    assert decode_cdr(data, "std_msgs/msg/Float64") == {"data": 2.5}
