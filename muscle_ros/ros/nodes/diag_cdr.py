"""A DiagnosticArray written straight to its CDR bytes, from plain tuples.

A group's diagnostics carry one status per muscle with ~45 key/value pairs each: 23 000
``KeyValue`` objects at 500 muscles.  Building them and handing the array to rclpy cost
~155 ms per report on the test machine, most of it in two C calls (``serialize_message`` for
the bag and ``publish``'s conversion) of ~60 ms each that hold the GIL, so the tick loop
waited a whole 60 ms twice a second.  Written here in Python, the same bytes take less CPU
and the interpreter hands the GIL to the loop every switch interval while it works; the
node publishes and records these bytes.

Layout (XCDR1 little endian, alignment from the body's start, i.e. after the 4-byte
encapsulation header): ``header.stamp`` (int32 sec, uint32 nanosec), ``header.frame_id``
(string = uint32 length incl. NUL, bytes, NUL; the length aligned to 4), ``status``
(uint32 count; each: ``level`` byte, ``name``, ``message``, ``hardware_id`` strings,
``values`` = uint32 count of (``key``, ``value``) strings).
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from typing import NamedTuple

__all__ = ["RawStatus", "diagnostic_array_cdr"]

_U32 = struct.Struct("<I")
_STAMP = struct.Struct("<iI")
_PAD = (b"", b"\x00", b"\x00\x00", b"\x00\x00\x00")


class RawStatus(NamedTuple):
    """A diagnostic_msgs/DiagnosticStatus as plain values (``values``: (key, value) strings)."""

    level: bytes             # one byte, as DiagnosticStatus.OK / WARN / ERROR / STALE
    name: str
    message: str
    hardware_id: str
    values: Sequence[tuple[str, str]]


def diagnostic_array_cdr(sec: int, nanosec: int, frame_id: str, statuses: Sequence[RawStatus]) -> bytes:
    """The exact CDR bytes rclpy's serializer gives for this DiagnosticArray (no trailing padding)."""
    out: list[bytes] = [b"\x00\x01\x00\x00", _STAMP.pack(sec, nanosec)]
    pos = 8                                   # body offset (after the encapsulation header)
    cache: dict[str, bytes] = {}
    pack = _U32.pack

    def string(s: str) -> None:
        nonlocal pos
        enc = cache.get(s)
        if enc is None:
            b = s.encode("utf-8")
            enc = cache[s] = pack(len(b) + 1) + b + b"\x00"
        pad = -pos % 4
        if pad:
            out.append(_PAD[pad])
        out.append(enc)
        pos += pad + len(enc)

    def count(n: int) -> None:
        nonlocal pos
        pad = -pos % 4
        out.append(_PAD[pad] + pack(n))
        pos += pad + 4

    string(frame_id)
    count(len(statuses))
    for st in statuses:
        if len(st.level) != 1:
            raise ValueError(f"{st.name}: level {st.level!r} is not one byte")
        out.append(st.level)
        pos += 1
        string(st.name)
        string(st.message)
        string(st.hardware_id)
        count(len(st.values))
        for k, v in st.values:
            string(k)
            string(v)
    return b"".join(out)
