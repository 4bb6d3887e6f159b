"""The command decoders that read CDR bytes in place (ros/nodes/fast_cdr.py) agree with rclpy's
deserialization on every message, and refuse what is not that message's layout."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("rclpy")

from rclpy.serialization import deserialize_message  # noqa: E402

from muscle_ros.recording import serialize_cdr  # noqa: E402
from muscle_ros.ros.nodes.fast_cdr import float64_value, multiarray_data, point_stamped  # noqa: E402

floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
labels = st.text(alphabet=st.characters(codec="ascii", exclude_characters="\x00"), max_size=9)


def _same(a: float, b: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or a == b


@settings(max_examples=200, deadline=None)
@given(floats)
def test_float64(v):
    from std_msgs.msg import Float64

    raw = serialize_cdr(Float64(data=v))
    assert _same(float64_value(raw), deserialize_message(raw, Float64).data)
    assert _same(float64_value(raw + b"\x00" * 4), v)            # DDS padding
    assert float64_value(raw[:-1]) is None and float64_value(b"\x01\x00" + raw[2:]) is None


@settings(max_examples=200, deadline=None)
@given(floats, floats, st.integers(-2**31, 2**31 - 1), st.integers(0, 999_999_999), labels)
def test_point_stamped(x, y, sec, nanosec, frame):
    from geometry_msgs.msg import PointStamped

    msg = PointStamped()
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
    msg.header.frame_id = frame
    msg.point.x, msg.point.y = x, y
    raw = serialize_cdr(msg)
    back = deserialize_message(raw, PointStamped)
    got = point_stamped(raw)
    assert got is not None
    assert _same(got[0], back.point.x)
    assert got[1] == back.header.stamp.sec * 1_000_000_000 + back.header.stamp.nanosec
    assert point_stamped(raw[:-1]) is None                       # truncated
    assert point_stamped(raw + b"\x00" * 24) is None             # another type's length


@settings(max_examples=200, deadline=None)
@given(st.lists(floats, max_size=40), st.lists(st.tuples(labels, st.integers(0, 2**32 - 1),
                                                          st.integers(0, 2**32 - 1)), max_size=3),
       st.integers(0, 2**32 - 1))
def test_float64_multiarray(values, dims, offset):
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=lb, size=s, stride=r) for lb, s, r in dims]
    msg.layout.data_offset = offset
    msg.data = values
    raw = serialize_cdr(msg)
    want = np.array(deserialize_message(raw, Float64MultiArray).data, dtype=np.float64)
    got = multiarray_data(raw)
    assert got is not None and got.dtype == np.float64 and got.shape == want.shape
    assert np.array_equal(got, want, equal_nan=True)
    if values:
        assert multiarray_data(raw[:-1]) is None
    assert multiarray_data(raw[:3]) is None
