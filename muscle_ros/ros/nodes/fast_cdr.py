"""Decoding of the three command messages straight from their CDR bytes.

``rclpy.serialization.deserialize_message`` builds a Python message object field by field:
8 us for a Float64, 31 us for a PointStamped on the test machine, and a list of floats for
a Float64MultiArray's data, against well under 1 us for reading the numbers where they lie.
A node at 1 kHz pays this for every input message inside its tick.

Layouts (XCDR1 little endian, the encapsulation header ``00 01 00 00`` then the body;
alignment counts from the body's start, i.e. from byte 4):

- ``std_msgs/msg/Float64``: ``data`` (float64) at body offset 0.
- ``geometry_msgs/msg/PointStamped``: ``header.stamp.sec`` (int32) at 0, ``nanosec``
  (uint32) at 4, ``frame_id`` (uint32 length incl. the NUL, then the bytes) at 8, then
  ``point.x, y, z`` (float64, aligned to 8).
- ``std_msgs/msg/Float64MultiArray``: ``layout.dim`` (uint32 count, then per dimension
  ``label`` string, ``size`` and ``stride`` uint32), ``layout.data_offset`` (uint32), ``data``
  (uint32 count, then float64s aligned to 8).

Each decoder returns None for bytes it does not recognise as this layout (big endian,
truncated, more than ``_SLACK`` bytes after the last field: rclpy's serializer and some DDS
paths pad the payload, a longer tail means another type): the caller then falls back to
rclpy, so an odd message is judged by the same rules as before.
"""

from __future__ import annotations

import struct
from typing import Any, Callable, NamedTuple

import numpy as np
from numpy.typing import NDArray

__all__ = ["FLOAT64", "FLOAT64_ARRAY", "POINT_STAMPED", "Decoder", "float64_value", "multiarray_data",
           "point_stamped"]

_LE = b"\x00\x01"
_D = struct.Struct("<d")
_U = struct.Struct("<I")
_STAMP = struct.Struct("<iII")          # sec, nanosec, frame_id length
_XYZ = struct.Struct("<ddd")
_SLACK = 16             # bytes allowed after the last field (padding)


def _align8(pos: int) -> int:
    """Absolute offset ``pos`` moved up to the next multiple of 8 counted from the body (byte 4)."""
    return pos + (-(pos - 4) % 8)


def float64_value(data: bytes) -> float | None:
    if not 12 <= len(data) < 12 + _SLACK or data[:2] != _LE:
        return None
    return float(_D.unpack_from(data, 4)[0])


def point_stamped(data: bytes) -> tuple[float, int] | None:
    """(point.x, header stamp in ns) of a PointStamped."""
    n = len(data)
    if n < 16 or data[:2] != _LE:
        return None
    sec, nanosec, length = _STAMP.unpack_from(data, 4)
    if length < 1 or 16 + length > n:
        return None
    at = _align8(16 + length)
    if not at + 24 <= n < at + 24 + _SLACK:         # the body ends with z
        return None
    x = _XYZ.unpack_from(data, at)[0]
    return float(x), sec * 1_000_000_000 + nanosec


def multiarray_data(data: bytes) -> NDArray[np.float64] | None:
    """``data`` of a Float64MultiArray as a float64 array (a copy: the bytes are rclpy's)."""
    n = len(data)
    if n < 16 or data[:2] != _LE:
        return None
    (dims,) = _U.unpack_from(data, 4)
    pos = 8
    for _ in range(dims):                          # label (string), size, stride
        if pos + 4 > n:
            return None
        (length,) = _U.unpack_from(data, pos)
        pos += 4 + length
        pos += -(pos - 4) % 4
        pos += 8
        if length < 1 or pos > n:
            return None
    if pos + 8 > n:                                # data_offset, data count
        return None
    (count,) = _U.unpack_from(data, pos + 4)
    at = _align8(pos + 8) if count else pos + 8
    if not at + 8 * count <= n < at + 8 * count + _SLACK:
        return None
    return np.frombuffer(data, dtype="<f8", count=count, offset=at).astype(np.float64)


class Decoder(NamedTuple):
    """The in-place decoder of a message type and the same result from rclpy's message object
    (the fallback for bytes the decoder does not recognise)."""

    fast: Callable[[bytes], Any]
    from_msg: Callable[[Any], Any]


FLOAT64 = Decoder(float64_value, lambda m: float(m.data))
POINT_STAMPED = Decoder(point_stamped, lambda m: (float(m.point.x),
                                                  m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec))
FLOAT64_ARRAY = Decoder(multiarray_data, lambda m: np.asarray(m.data, dtype=np.float64))
