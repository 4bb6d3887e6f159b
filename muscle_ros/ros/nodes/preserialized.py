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
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from ...recording import serialize_cdr

from ..engine.buffers import float_view

__all__ = ["RECORD", "SEND", "PreSerialized", "TickOutputs"]

_STAMP = (0x5A5A5A5A, 0x3C3C3C3C)
SEND, RECORD = 1, 2          # what TickOutputs.plan says of an output this tick (bits)


def _get(msg: Any, path: str) -> Any:
    for part in path.split("."):
        msg = getattr(msg, part)
    return msg


def _set(msg: Any, path: str, value: Any) -> None:
    *head, last = path.split(".")
    setattr(_get(msg, ".".join(head)) if head else msg, last, value)


class PreSerialized:
    """``msg`` serialized once; ``fields`` are its float64 sequences, or float64 scalars named
    by a dotted path (``"wrench.force.x"``: a view of one item).  A message without a
    ``header`` (std_msgs/Float64) has no stamp to set."""

    def __init__(self, msg: Any, fields: Sequence[str]) -> None:
        self.fields = tuple(fields)
        scalar = [isinstance(_get(msg, f), float) for f in self.fields]
        lengths = [1 if sc else len(_get(msg, f)) for f, sc in zip(self.fields, scalar, strict=True)]

        def sentinels(k: int, n: int) -> Any:
            return np.arange(n, dtype=np.float64) + 0.123456789 + 1.0e6 * (k + 1)

        for k, (f, n, sc) in enumerate(zip(self.fields, lengths, scalar, strict=True)):
            _set(msg, f, float(sentinels(k, 1)[0]) if sc else sentinels(k, n).tolist())
        header = getattr(msg, "header", None)
        if header is not None:
            header.stamp.sec, header.stamp.nanosec = _STAMP
        raw = serialize_cdr(msg)
        self.buffer = bytearray(raw)
        view = memoryview(self.buffer)
        self.views: dict[str, memoryview[float]] = {}
        for k, (f, n, sc) in enumerate(zip(self.fields, lengths, scalar, strict=True)):
            pattern = sentinels(k, n).tobytes()
            at = raw.find(pattern) if n else -1
            if n and (at < 0 or raw.find(pattern, at + 1) >= 0):
                raise ValueError(f"cannot locate field {f!r} in the serialized {type(msg).__name__}")
            self.views[f] = view[at:at + 8 * n].cast("d") if n else memoryview(b"").cast("d")
            self.views[f][:] = float_view(np.zeros(n))
            _set(msg, f, 0.0 if sc else [0.0] * n)
        self._stamp_at = raw.find(struct.pack("<iI", *_STAMP)) if header is not None else -1
        if (header is not None and self._stamp_at < 0) or raw[:2] != b"\x00\x01":   # CDR little endian
            raise ValueError(f"unexpected serialization of {type(msg).__name__}")
        if header is not None:
            view[self._stamp_at:self._stamp_at + 8] = b"\x00" * 8
            header.stamp.sec, header.stamp.nanosec = 0, 0
        self._pack = struct.Struct("<iI").pack_into

    def set_stamp(self, sec: int, nanosec: int) -> None:
        self._pack(self.buffer, self._stamp_at, sec, nanosec)

    def data(self) -> bytes:
        """The message as it stands now (a copy: rclpy publishes ``bytes``)."""
        return bytes(self.buffer)


class TickOutputs:
    """The per-tick output stage of both nodes: ``(publisher, PreSerialized, bag topic)`` per
    output and the ``(destination view, source view)`` copies that fill them.  ``write`` stamps
    every message, copies the new numbers in, publishes the bytes and records the same bytes
    (serialized once: neither rclpy's per-field conversion nor a second serialization for the bag).

    An output is written on a tick when it is due (``every``) and somebody takes it: a matched
    subscription (``get_subscription_count``) or the node's own recording ("lazy publishers",
    mikeferguson/ros2_cookbook rclcpp/workarounds.md).  Nobody subscribed to a 700-muscle
    group's surface points means no 126 kB copy and no DDS write for them; whoever subscribes
    gets them a few ticks after the match (outputs are volatile, msgs_spec ``qos: output``: a
    late joiner has no claim on earlier ticks).
    ``plan`` decides this before the tick's work, so the work only an output needs (the parts'
    lengths) can be skipped too (``wants``)."""

    def __init__(self, outputs: Sequence[tuple[Any, PreSerialized, str]],
                 copies: Sequence[tuple[memoryview[float], memoryview[float]]],
                 every: dict[str, int] | None = None) -> None:
        """``every``: bag topic -> publish (and record) that output every N-th write only (the first
        write, then every N-th: its stamps stay on the tick grid); the others every write."""
        self.outputs = tuple(outputs)
        self.every = tuple((every or {}).get(name, 1) for _pub, _ps, name in self.outputs)
        if any(n < 1 for n in self.every):
            raise ValueError(f"every: a whole number of ticks >= 1, not {every}")
        self._index = {name: i for i, (_pub, _ps, name) in enumerate(self.outputs)}
        # each copy filled only when its message goes out (its destination is a view of that buffer)
        owner = {id(ps.buffer): i for i, (_pub, ps, _name) in enumerate(self.outputs)}
        self._copies_of = tuple(tuple((d, s) for d, s in copies if owner.get(id(d.obj)) == i)
                                for i in range(len(self.outputs)))
        stray = [d for d, _s in copies if id(d.obj) not in owner]
        if stray:
            raise ValueError(f"{len(stray)} copies into no output's buffer")
        self._k = -1                       # writes so far - 1
        self._readers = [False] * len(self.outputs)  # per output: a subscription matched (as last read)
        self._due: tuple[int, ...] | None = None     # this tick's plan, until it is written

    def plan(self, recording: bool) -> tuple[int, ...]:
        """What the next ``write`` does with each output: 0 nothing, else ``SEND`` (a matched
        subscription) | ``RECORD`` (``recording``), for the outputs due this tick.  One output's
        subscription count is read per tick, in turn (a count costs ~2.5 µs of CPU with a reader in
        another process, measured), every output's on the first tick, so a reader that comes or
        goes is seen within as many ticks as there are outputs."""
        self._k = k = self._k + 1
        readers = self._readers
        if k == 0:
            turn: Sequence[int] = range(len(readers))
        else:
            turn = (k % len(readers),) if readers else ()
        for j in turn:
            readers[j] = self.outputs[j][0].get_subscription_count() > 0
        rec = RECORD if recording else 0
        self._due = due = tuple(((SEND if sub else 0) | rec) if every == 1 or k % every == 0 else 0
                                for sub, every in zip(readers, self.every, strict=True))
        return due

    def wants(self, name: str) -> bool:
        """Whether the planned tick sends or records output ``name`` (bag topic); False for one
        this stage lacks."""
        i = self._index.get(name)
        return i is not None and self._due is not None and self._due[i] != 0

    def _fill(self, i: int, sec: int, nanosec: int) -> PreSerialized:
        """Output i's message stamped and its numbers copied in."""
        ps = self.outputs[i][1]
        ps.set_stamp(sec, nanosec)
        for dst, src in self._copies_of[i]:
            dst[:] = src
        return ps

    def fill(self, stamp_ns: int) -> None:
        """Every output's message filled, whether or not it would be written."""
        sec, nanosec = stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000
        for i in range(len(self.outputs)):
            self._fill(i, sec, nanosec)

    def write(self, stamp_ns: int, recorder: Any) -> None:
        """Fill, publish, and record with ``recorder`` (a RecordSink, or None) the outputs planned
        (``plan`` first when this tick was not planned); an output not written is not filled."""
        due = self._due if self._due is not None else self.plan(recorder is not None)
        self._due = None
        sec, nanosec = stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000
        t = time.time_ns() if recorder is not None else 0
        for i, ((pub, _ps, name), what) in enumerate(zip(self.outputs, due, strict=True)):
            if not what:
                continue
            data = self._fill(i, sec, nanosec).data()
            if what & SEND:
                pub.publish(data)
            if what & RECORD and recorder is not None:
                recorder.write_raw(name, data, t, stamp_ns)

    def cost_ns(self, step: Any, reps: int = 15) -> float:
        """Median time of ``step()`` plus filling and copying out every message (no DDS)."""
        times = []
        for _ in range(reps + 3):
            t0 = time.perf_counter_ns()
            step()
            self.fill(0)
            for _pub, ps, _name in self.outputs:
                ps.data()
            times.append(time.perf_counter_ns() - t0)
        return float(sorted(times[3:])[reps // 2])
