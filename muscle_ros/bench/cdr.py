"""A few fields of a serialized ``sensor_msgs/msg/JointState`` read straight from its CDR bytes.

A measuring client at 700 muscles receives ~100 kB per message at 1 kHz; converting each
one to a Python message (thousands of strings and floats) costs more than the node's whole
tick.  What the benchmarks measure is the header stamp and a few entries of ``position``,
so they read those from the bytes (pure Python, no rclpy):

CDR (XCDR1, as rmw_fastrtps serializes ROS 2 messages): a 4-byte encapsulation header
(byte 1: 0 big-endian, 1 little-endian), then the fields in order, each primitive aligned
to its size relative to the end of that header.  JointState = header (stamp: int32 sec,
uint32 nanosec; frame_id: uint32 length with the NUL, bytes), name (uint32 count, then
strings), position, velocity, effort (uint32 count, then float64s aligned to 8).

The offset of ``position`` depends on the names, which a node keeps fixed, so it is found
once by walking the names and re-found only when a message's size or count differs.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

__all__ = ["CdrError", "JointStateLayout", "stamp_ns"]

_ORIGIN = 4                     # alignment is relative to the end of the encapsulation header


class CdrError(ValueError):
    """The bytes are not a CDR-serialized JointState (too short, unknown encapsulation)."""


def _endian(data: bytes) -> str:
    if len(data) < 12 or data[0] != 0 or data[1] not in (0, 1):
        raise CdrError(f"not a plain CDR message (encapsulation {data[:4].hex()}, {len(data)} bytes)")
    return "<" if data[1] == 1 else ">"


def _align(off: int, n: int) -> int:
    return _ORIGIN + (off - _ORIGIN + n - 1) // n * n


def stamp_ns(data: bytes) -> int:
    """``header.stamp`` in ns of a serialized message whose first field is a std_msgs/Header."""
    sec, nsec = struct.unpack_from(_endian(data) + "iI", data, _ORIGIN)
    return sec * 1_000_000_000 + nsec


@dataclass(frozen=True)
class JointStateLayout:
    """Where ``position`` lies in serialized JointStates of one size."""

    endian: str
    size: int                   # bytes of the message the layout was found in
    count_offset: int           # the uint32 count of position
    count: int
    data_offset: int            # the first float64 of position

    @classmethod
    def of(cls, data: bytes) -> "JointStateLayout":
        """Walk frame_id and the names of ``data`` to the position array."""
        e = _endian(data)
        try:
            off = _ORIGIN + 8                                           # after stamp
            (flen,) = struct.unpack_from(e + "I", data, off)
            off += 4 + flen
            off = _align(off, 4)
            (names,) = struct.unpack_from(e + "I", data, off)
            off += 4
            for _ in range(names):
                off = _align(off, 4)
                (slen,) = struct.unpack_from(e + "I", data, off)
                off += 4 + slen
            off = _align(off, 4)
            (count,) = struct.unpack_from(e + "I", data, off)
        except struct.error as exc:
            raise CdrError(f"truncated JointState ({len(data)} bytes): {exc}") from None
        start = _align(off + 4, 8)
        if start + 8 * count > len(data):
            raise CdrError(f"position of {count} doubles runs past the end of {len(data)} bytes")
        return cls(e, len(data), off, count, start)

    def fits(self, data: bytes) -> bool:
        return (len(data) == self.size and data[1] == (1 if self.endian == "<" else 0)
                and struct.unpack_from(self.endian + "I", data, self.count_offset)[0] == self.count)

    def position(self, data: bytes, index: int) -> float:
        """``position[index]`` of ``data`` (a message this layout ``fits``)."""
        if not 0 <= index < self.count:
            raise IndexError(f"position[{index}] of {self.count}")
        return float(struct.unpack_from(self.endian + "d", data, self.data_offset + 8 * index)[0])
