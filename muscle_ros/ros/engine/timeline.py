"""Events on the commands' timeline: a reset, a drive change or new limits take effect at their
time plus ``input_delay``, as a command sent at the same moment does.  Pure, no rclpy.

A command received at t is applied at the first tick at or after t + input_delay; an event
(a ``~/reset`` call, a parameter change) received at t is applied at that same tick, so a
command sent before an event is never applied after it, whatever the DDS timing.  With
``input_delay: 0`` (or an event without a time) it takes effect at the next tick.

Events may be put from any thread (the executor's service and parameter callbacks); the tick
thread takes the due ones (``collections.deque`` append/popleft are atomic).  Receive times
are increasing, so the queue is in apply-time order.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from enum import Enum
from typing import Generic, TypeVar

__all__ = ["EventKind", "Timeline", "TimedEvent"]


class EventKind(str, Enum):
    RESET = "reset"                # to rest (the group: the muscles in the payload)
    DRIVE = "drive"                # a new drive
    LIMITS = "limits"              # new force_limit / displacement_limit


P = TypeVar("P")


@dataclass(frozen=True)
class TimedEvent(Generic[P]):
    apply_ns: int                  # the first tick at or after this applies it (tick clock)
    kind: EventKind
    payload: P


class Timeline(Generic[P]):
    """A FIFO of events in apply-time order; ``due(tick)`` pops those whose time has come."""

    __slots__ = ("_q", "delay_ns")

    def __init__(self, delay_ns: int) -> None:
        if delay_ns < 0:
            raise ValueError("delay_ns must be >= 0")
        self.delay_ns = int(delay_ns)
        self._q: deque[TimedEvent[P]] = deque()

    def put(self, kind: EventKind, payload: P, time_ns: int | None) -> TimedEvent[P]:
        """Queue an event received at ``time_ns`` (None, or no input delay: the next tick)."""
        at = -(1 << 62) if time_ns is None or self.delay_ns == 0 else int(time_ns) + self.delay_ns
        q = self._q
        if q and at < q[-1].apply_ns:        # a clock that went back: never before an earlier event
            at = q[-1].apply_ns
        ev = TimedEvent(at, kind, payload)
        q.append(ev)
        return ev

    def due(self, tick_ns: int | None) -> list[TimedEvent[P]]:
        """The events to apply before the tick at ``tick_ns`` (None: all), in order."""
        q = self._q
        out: list[TimedEvent[P]] = []
        while q and (tick_ns is None or q[0].apply_ns <= tick_ns):
            out.append(q.popleft())
        return out

    def __len__(self) -> int:
        return len(self._q)
