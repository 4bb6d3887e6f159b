"""A message serialized once, whose stamp and float64 arrays are patched in place each tick.

Publishing a Python message makes rclpy convert every field to C on every call: for a
group's JointState with hundreds of names that is ~0.5 ms per publish on the test
machine, against ~25 us for publishing the same message as serialized bytes (rclpy's
``Publisher.publish`` accepts ``bytes``).  The names never change, so the group node
serializes each output once (rclpy's own serializer, so the bytes are exactly what
rclpy would send), finds where the stamp and each float64 array live by writing
sentinel values, and from then on only copies the new numbers into that buffer.
The template is the exact CDR (``serialize_cdr``): this build's ``serialize_message``
appends 8 bytes of uninitialised memory, which subscribers would receive and bag readers
(rosbags: "CDR message size mismatch") reject.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..recording import serialize_cdr

from .buffers import float_view

__all__ = ["PreSerialized"]

_STAMP = (0x5A5A5A5A, 0x3C3C3C3C)


class PreSerialized:
    """``msg`` (with a ``header``) serialized once; ``fields`` are its float64 sequences."""

    def __init__(self, msg: Any, fields: Sequence[str]) -> None:
        self.fields = tuple(fields)
        lengths = [len(getattr(msg, f)) for f in self.fields]
        for k, (f, n) in enumerate(zip(self.fields, lengths, strict=True)):
            setattr(msg, f, (np.arange(n, dtype=np.float64) + 0.123456789 + 1.0e6 * (k + 1)).tolist())
        msg.header.stamp.sec, msg.header.stamp.nanosec = _STAMP
        raw = serialize_cdr(msg)
        self.buffer = bytearray(raw)
        view = memoryview(self.buffer)
        self.views: dict[str, memoryview[float]] = {}
        for k, (f, n) in enumerate(zip(self.fields, lengths, strict=True)):
            pattern = (np.arange(n, dtype=np.float64) + 0.123456789 + 1.0e6 * (k + 1)).tobytes()
            at = raw.find(pattern) if n else -1
            if n and (at < 0 or raw.find(pattern, at + 1) >= 0):
                raise ValueError(f"cannot locate field {f!r} in the serialized {type(msg).__name__}")
            self.views[f] = view[at:at + 8 * n].cast("d") if n else memoryview(b"").cast("d")
            self.views[f][:] = float_view(np.zeros(n))
            setattr(msg, f, [0.0] * n)
        self._stamp_at = raw.find(struct.pack("<iI", *_STAMP))
        if self._stamp_at < 0 or raw[:2] != b"\x00\x01":          # CDR little endian encapsulation
            raise ValueError(f"unexpected serialization of {type(msg).__name__}")
        self._stamp = view[self._stamp_at:self._stamp_at + 8]
        self._stamp[:] = b"\x00" * 8
        msg.header.stamp.sec, msg.header.stamp.nanosec = 0, 0
        self._pack = struct.Struct("<iI").pack_into

    def set_stamp(self, sec: int, nanosec: int) -> None:
        self._pack(self.buffer, self._stamp_at, sec, nanosec)

    def data(self) -> bytes:
        """The message as it stands now (a copy: rclpy publishes ``bytes``)."""
        return bytes(self.buffer)
