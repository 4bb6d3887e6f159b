"""A small interpretive CDR (little-endian, XCDR1) decoder driven by the .msg definitions.

For offline use (compare, tests) without rclpy or rosbags: ``decode_cdr`` returns nested
dicts, sequences of float64 as numpy arrays.  Not for real-time paths.

sensor_msgs/JointState has a fast path: a group's messages carry thousands of names, the same
in every message of a topic, and decoding them string by string cost ~10 ms a message (a
20 s recording of 700 muscles took over 10 minutes to compare).  The frame_id and names bytes
of the last few distinct messages are kept; a message that starts with the same bytes gets
those names without decoding them, and its arrays are read where they then must lie.
"""

from __future__ import annotations

import struct
from typing import Any

import numpy as np

from .errors import CdrError
from .schema import PRIMITIVE_SIZES, Field, normalize_type, parse_fields

__all__ = ["decode_cdr"]

_FMT = {"bool": "?", "byte": "B", "char": "B", "int8": "b", "uint8": "B", "int16": "h", "uint16": "H",
        "int32": "i", "uint32": "I", "float32": "f", "int64": "q", "uint64": "Q", "float64": "d"}
_NP = {"float64": "<f8", "float32": "<f4", "int32": "<i4", "uint32": "<u4", "int64": "<i8", "uint64": "<u8",
       "int16": "<i2", "uint16": "<u2", "int8": "i1", "uint8": "u1", "byte": "u1", "char": "u1", "bool": "?"}


class _Cursor:
    __slots__ = ("buf", "p")

    def __init__(self, buf: bytes) -> None:
        self.buf = buf
        self.p = 0  # payload offset

    def align(self, size: int) -> None:
        r = self.p % size
        if r:
            self.p += size - r

    def prim(self, t: str) -> Any:
        size = PRIMITIVE_SIZES[t]
        self.align(size)
        (v,) = struct.unpack_from("<" + _FMT[t], self.buf, self.p + 4)
        self.p += size
        return v

    def count(self) -> int:
        return int(self.prim("uint32"))

    def string(self) -> str:
        n = self.count()
        raw = self.buf[self.p + 4: self.p + 4 + n]
        if len(raw) != n:
            raise CdrError("string runs past the end of the buffer")
        self.p += n
        return raw[:-1].decode("utf-8") if n else ""

    def array(self, t: str, n: int) -> np.ndarray:
        if n == 0:
            return np.zeros(0, dtype=_NP[t])
        size = PRIMITIVE_SIZES[t]
        self.align(size)
        start = self.p + 4
        if start + n * size > len(self.buf):
            raise CdrError("array runs past the end of the buffer")
        out = np.frombuffer(self.buf, dtype=_NP[t], count=n, offset=start).copy()
        self.p += n * size
        return out


def _element(c: _Cursor, f: Field) -> Any:
    if f.is_primitive:
        return c.prim(f.type)
    if f.is_string:
        if f.type == "wstring":
            raise CdrError("wstring fields are not supported")
        return c.string()
    return _message(c, f.type)


def _message(c: _Cursor, msgtype: str) -> dict[str, Any]:
    fields = parse_fields(msgtype)
    if not fields:
        c.p += 1
        return {}
    out: dict[str, Any] = {}
    for f in fields:
        if not f.is_array:
            out[f.name] = _element(c, f)
            continue
        n = f.fixed_len if f.fixed_len is not None else c.count()
        if f.is_primitive:
            out[f.name] = c.array(f.type, n)
        else:
            out[f.name] = [_element(c, f) for _ in range(n)]
    return out


_JOINT_STATE = "sensor_msgs/msg/JointState"
_NAMES_KEPT = 8
_names_seen: list[tuple[bytes, int, list[str]]] = []   # (frame_id + names bytes, their end, names)


def _joint_state(c: _Cursor) -> dict[str, Any]:
    """JointState: header, name (decoded once per distinct names block), position, velocity, effort."""
    buf = c.buf
    sec = c.prim("int32")
    nanosec = c.prim("uint32")
    for prefix, end, names in _names_seen:          # frame_id starts at payload offset 8
        if buf.startswith(prefix, 12):
            frame_id = _string_at(buf, 8)
            c.p = end
            name = list(names)
            break
    else:
        frame_id = c.string()
        name = [c.string() for _ in range(c.count())]
        _names_seen.insert(0, (bytes(buf[12:c.p + 4]), c.p, name))
        del _names_seen[_NAMES_KEPT:]
        name = list(name)
    out: dict[str, Any] = {"header": {"stamp": {"sec": sec, "nanosec": nanosec}, "frame_id": frame_id},
                           "name": name}
    for f in ("position", "velocity", "effort"):
        out[f] = c.array("float64", c.count())
    return out


def _string_at(buf: bytes, p: int) -> str:
    (n,) = struct.unpack_from("<I", buf, p + 4)
    return buf[p + 8:p + 8 + n - 1].decode("utf-8") if n else ""


def decode_cdr(data: bytes, msgtype: str) -> dict[str, Any]:
    if data[:4] != b"\x00\x01\x00\x00":
        raise CdrError(f"{msgtype}: expected a little-endian CDR header 00 01 00 00")
    msgtype = normalize_type(msgtype)
    try:
        if msgtype == _JOINT_STATE:
            return _joint_state(_Cursor(bytes(data)))
        return _message(_Cursor(bytes(data)), msgtype)
    except struct.error:
        raise CdrError(f"{msgtype}: CDR buffer of {len(data)} bytes is truncated") from None
