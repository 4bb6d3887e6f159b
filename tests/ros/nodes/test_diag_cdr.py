"""The group's diagnostics are written to CDR directly (ros/nodes/diag_cdr.py): the bytes equal rclpy's
serialization of the same DiagnosticArray, for any strings, levels and value counts."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("rclpy")

from muscle_ros.recording import serialize_cdr  # noqa: E402
from muscle_ros.ros.nodes.diag_cdr import RawStatus, diagnostic_array_cdr  # noqa: E402

text = st.text(alphabet=st.characters(exclude_characters="\x00", exclude_categories=("Cs",)), max_size=12)
status = st.builds(RawStatus, st.sampled_from([b"\x00", b"\x01", b"\x02", b"\x03"]), text, text, text,
                   st.lists(st.tuples(text, text), max_size=6))


def _reference(sec, nanosec, frame_id, statuses):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    arr = DiagnosticArray()
    arr.header.stamp.sec, arr.header.stamp.nanosec = sec, nanosec
    arr.header.frame_id = frame_id
    for s in statuses:
        m = DiagnosticStatus(level=s.level, name=s.name, message=s.message, hardware_id=s.hardware_id)
        m.values = [KeyValue(key=k, value=v) for k, v in s.values]
        arr.status.append(m)
    return arr


@settings(max_examples=150, deadline=None)
@given(st.integers(-2**31, 2**31 - 1), st.integers(0, 999_999_999), text, st.lists(status, max_size=5))
def test_bytes_equal_rclpy_serialization(sec, nanosec, frame_id, statuses):
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message

    ref = _reference(sec, nanosec, frame_id, statuses)
    data = diagnostic_array_cdr(sec, nanosec, frame_id, statuses)
    assert data == serialize_cdr(ref)
    assert deserialize_message(data, DiagnosticArray) == ref


def test_rosbags_reads_a_group_sized_report():
    from rosbags.typesys import Stores, get_typestore

    statuses = [RawStatus(b"\x01" if i % 7 == 0 else b"\x00", f"/arm/m{i}: muscle", "running", f"M{i % 3}_I_A1",
                          [(f"key{j}", f"{i * j:.6g}") for j in range(45)]) for i in range(300)]
    data = diagnostic_array_cdr(1_700_000_000, 5, "", statuses)
    msg = get_typestore(Stores.ROS2_JAZZY).deserialize_cdr(data, "diagnostic_msgs/msg/DiagnosticArray")
    assert len(msg.status) == 300 and msg.status[7].level == 1 and msg.status[299].values[44].value == f"{299 * 44:.6g}"


def test_a_level_must_be_one_byte():
    with pytest.raises(ValueError, match="one byte"):
        diagnostic_array_cdr(0, 0, "", [RawStatus(b"", "x", "", "", [])])


col_rows = st.integers(0, 6).flatmap(lambda n: st.tuples(
    st.lists(st.sampled_from([b"\x00", b"\x01", b"\x02"]), min_size=n, max_size=n),
    st.lists(text, min_size=n, max_size=n), st.lists(text, min_size=n, max_size=n),
    st.lists(text, min_size=n, max_size=n), st.lists(text, max_size=5).flatmap(lambda keys: st.tuples(
        st.just(keys), st.lists(st.lists(st.one_of(st.none(), text), min_size=n, max_size=n),
                                min_size=len(keys), max_size=len(keys))))))


@settings(max_examples=200, deadline=None)
@given(st.lists(status, max_size=3), col_rows)
def test_statuses_by_columns_are_the_bytes_of_the_same_rows(statuses, cols):
    """A group's per-muscle statuses written by columns (no object per key/value pair) are the exact
    bytes of the same statuses written row by row, after any statuses before them (any alignment)."""
    from muscle_ros.ros.nodes.diag_cdr import ColumnStatuses

    levels, names, messages, hw, (keys, columns) = cols
    c = ColumnStatuses(levels, names, messages, hw, keys, columns)
    data = diagnostic_array_cdr(7, 8, "f", statuses, c)
    assert data == diagnostic_array_cdr(7, 8, "f", [*statuses, *c.rows()])
    assert data == serialize_cdr(_reference(7, 8, "f", [*statuses, *c.rows()]))


@settings(max_examples=100, deadline=None)
@given(st.lists(status, max_size=3), col_rows, col_rows)
def test_reports_in_steps_with_a_kept_cache_are_the_bytes_of_fresh_ones(statuses, cols1, cols2):
    """The group node keeps the columns' encoded strings from one report to the next and writes each
    report in steps: every report is still the bytes of the one-piece writer with no cache (the
    statuses' own, unpadded strings never share that cache)."""
    from muscle_ros.ros.nodes.diag_cdr import ColumnStatuses, diagnostic_array_cdr_steps
    from muscle_ros.ros.runtime.background import drain

    kept: dict[str, bytes] = {}
    for levels, names, messages, hw, (keys, columns) in (cols1, cols2):
        c = ColumnStatuses(levels, names, messages, hw, keys, columns)
        stepped = drain(diagnostic_array_cdr_steps(3, 4, "g", statuses, c, kept))
        assert stepped == diagnostic_array_cdr(3, 4, "g", statuses, c)
        assert stepped == serialize_cdr(_reference(3, 4, "g", [*statuses, *c.rows()]))
