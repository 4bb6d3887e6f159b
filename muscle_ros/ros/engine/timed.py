"""Timed inputs: samples applied at ``time + input_delay`` (a jitter buffer).  Pure, no rclpy.

Every input sample has a time in ns of the tick clock (the ROS clock the tick stamps use):
its header stamp where the message has one, else its receive time, optionally placed on the
sender's estimated grid by ``Dejitter``.  A ``TimedChannel`` buffers the samples and, once
per tick, gives the value of the commanded path at the tick's time minus the delay:

- ``Hold.FOH``: linear interpolation between the two samples around it (first-order hold;
  for the insertion displacement the stepper then follows the chord between ticks exactly);
  past the newest sample (the buffer ran dry: an *underrun*) the last segment is continued only
  for a *steady* stream -- its last two segments agree in slope (a lost sample aside), so a ramp
  stays exact -- for at most that segment's length plus 4 delays (and 10 segments), then held.  A step, a pause, a
  restart or a phase jump is held at the newest sample, never extrapolated: nothing is
  invented (an applied value lies between the samples around it, or on a steady stream's line);
- ``Hold.ZOH``: the latest sample whose apply time has come (zero-order hold).

A sample whose apply time is not after the last evaluated tick is *late*: it is applied at
once (in force from the next tick) and counted.  ``delay_ns == 0`` is the immediate mode:
every accepted sample replaces the held value, the next tick uses the latest one, times are
ignored.  The input limits are the core's business:
it checks every applied value against them like a command.

``Dejitter`` estimates period and phase of an unstamped periodic stream from its arrival
times (an alpha-beta tracker whose gains follow the recursive least-squares line fit of
arrival time against sample index up to ``window`` samples, then stay fixed; residuals
are clipped to a few noise widths so one DDS stall does not bend the grid), and returns
each sample's place on that grid.  Publication sequence numbers, when given, advance the
grid over lost samples.  A phase jump (the sender paused or restarted) is accepted after
``confirm`` consecutive samples agree on it; a lone outlier that arrives late is placed on the
grid, one that arrives early at its arrival (never later than it arrived).
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass
from enum import Enum
from typing import Generic, TypeVar

import numpy as np
from numpy.typing import NDArray

__all__ = ["EXTRAPOLATION_DELAYS", "EXTRAPOLATION_SEGMENTS", "MAX_EXTRAPOLATED_SEGMENT_NS", "STEADY_SLOPE",
           "ChannelTiming", "Dejitter", "DejitterState", "Hold", "TimedChannel"]


# FOH past the newest sample: a steady stream (samples at most this far apart, the last two
# segments agreeing in slope to STEADY_SLOPE, relative: three knots on one line) is extrapolated
# along its last segment for that segment's length plus EXTRAPOLATION_DELAYS delays (one missing
# sample and a sender stall of a few delays keep a ramp exact), then held; anything else is held
# at once
MAX_EXTRAPOLATED_SEGMENT_NS = 100_000_000
EXTRAPOLATION_DELAYS = 4
# ... and by at most this many of its segments (a ramp's last increment times this: knots
# placed close together must not turn a small increment into a large continuation)
EXTRAPOLATION_SEGMENTS = 10
STEADY_SLOPE = 0.05


class Hold(str, Enum):
    """How a channel's value between samples is formed."""

    ZOH = "zoh"     # the latest due sample
    FOH = "foh"     # linear interpolation between the due sample and the next one


@dataclass(frozen=True)
class ChannelTiming:
    """Counters of one timed channel."""

    samples: int        # accepted samples pushed
    late: int           # applied at once because their apply time had passed
    underruns: int      # FOH ticks held past the newest sample before the next one came (buffer dry)
    overflows: int      # samples dropped because the buffer was full (oldest first)


#: a channel's value: one input's float, or a group's array of one input for every muscle
#: (the samples of an array command share its time)
V = TypeVar("V", float, NDArray[np.float64])


class TimedChannel(Generic[V]):
    """The jitter buffer of one input.  Times are integer ns of one clock; ticks increase.

    Samples are knots at their apply times (time + delay).  Under FOH the value at a tick is
    the straight line through the knot in force and the next one (never outside the two);
    when the next one has not arrived (the buffer ran dry) the last segment of a steady stream
    (three knots on one line, at most 100 ms apart) is extrapolated for its length
    plus 4 delays, then held; anything else (a step, a pause, sparse commands) is held at once.
    An array channel decides per entry.  A late sample keeps its (past) time: it becomes the knot
    in force, so the path from the next tick on runs through it (a ramp stays exact).
    """

    __slots__ = (
        "_array",
        "_dry",
        "_has_left",
        "_has_prev",
        "_has_prev2",
        "_lt",
        "_lv",
        "_prev_tick",
        "_pt",
        "_pv",
        "_qt",
        "_qv",
        "_t",
        "_v",
        "capacity",
        "delay_ns",
        "hold",
        "late",
        "overflows",
        "samples",
        "underruns",
        "value",
    )

    def __init__(self, hold: Hold, delay_ns: int, initial: V, capacity: int = 4096) -> None:
        """``initial``: the value before any sample (0.0; for an array channel, an array that
        the channel keeps; pushed arrays must not be modified afterwards)."""
        if delay_ns < 0:
            raise ValueError("delay_ns must be >= 0")
        self.hold = hold
        self.delay_ns = int(delay_ns)
        self.capacity = capacity
        self._t: list[int] = []          # apply times of the pending samples (> the last tick), sorted
        self._v: list[V] = []
        self._lt, self._pt, self._qt = 0, 0, 0
        self._lv: V = initial            # the knot in force (apply time _lt, value)
        self._pv: V = initial            # the knot before it (the slope under FOH)
        self._qv: V = initial            # the one before that (is the stream steady?)
        self._has_left = self._has_prev = self._has_prev2 = False
        self._array = isinstance(initial, np.ndarray)
        self._prev_tick: int | None = None
        self._dry = 0                    # FOH ticks past the newest sample since the last push
        self.samples = self.late = self.underruns = self.overflows = 0
        self.value: V = initial          # the value at the last tick (immediate mode: the latest sample)

    def _advance(self, t: int, v: V) -> None:
        if self._has_prev:
            self._qt, self._qv, self._has_prev2 = self._pt, self._pv, True
        if self._has_left:
            self._pt, self._pv, self._has_prev = self._lt, self._lv, True
        self._lt, self._lv, self._has_left = t, v, True

    # -- samples (the tick thread, before the tick) ------------------------------------
    def push(self, time_ns: int, value: V) -> bool:
        """Buffer a sample of time ``time_ns``; returns False when it was late."""
        self.samples += 1
        self.underruns += self._dry      # the stream went on: those ticks ran the buffer dry
        self._dry = 0
        if self.delay_ns == 0:
            self.value = value
            return True
        t = time_ns + self.delay_ns
        prev = self._prev_tick
        if prev is not None and t <= prev:
            # its moment has passed: in force from the next tick on; older than the knot in
            # force: obsolete (a newer value is already applied)
            self.late += 1
            if not self._has_left or t > self._lt:
                self._advance(t, value)
            return False
        ts = self._t
        if not ts or t > ts[-1]:
            ts.append(t)
            self._v.append(value)
        else:                            # out of order (or a repeated time: the newer value wins)
            i = bisect.bisect_left(ts, t)
            if ts[i] == t:
                self._v[i] = value
            else:
                ts.insert(i, t)
                self._v.insert(i, value)
        if len(ts) > self.capacity:
            self.overflows += 1
            self._advance(ts.pop(0), self._v.pop(0))
        return True

    def push_now(self, value: V) -> None:
        """A sample without a time: in force from the last tick on (used by the next tick)."""
        self.samples += 1
        self.underruns += self._dry
        self._dry = 0
        self.value = value
        if self.delay_ns:
            self._advance(self._prev_tick if self._prev_tick is not None else -(1 << 62), value)
            self._has_prev = self._has_prev2 = False   # no slope through a sample without a time

    # -- the tick ------------------------------------------------------------------------
    def at(self, tick_ns: int) -> V:
        """The channel's value at ``tick_ns`` (called once per tick, ticks increasing)."""
        if self.delay_ns == 0:
            return self.value
        prev = self._prev_tick
        ts, vs = self._t, self._v
        if prev is not None and tick_ns < prev:
            # the clock went back (simulation restarted): keep the newest value, forget times
            if ts:
                self._lv = vs[-1]
                ts.clear()
                vs.clear()
            self._lt, self._has_prev, self._has_prev2 = tick_ns, False, False
        self._prev_tick = tick_ns
        n_due = 0
        while n_due < len(ts) and ts[n_due] <= tick_ns:
            n_due += 1
        if n_due:
            if n_due > 1:
                self._advance(ts[n_due - 2], vs[n_due - 2])
            self._advance(ts[n_due - 1], vs[n_due - 1])
            del ts[:n_due]
            del vs[:n_due]
        if not self._has_left:
            return self.value            # nothing due yet: the initial value
        v0 = self._lv
        if self.hold is Hold.FOH:
            t0 = self._lt
            if ts:
                # between the knot in force and the next: a convex combination of the two
                # (w < 0 only for a knot in force after the tick: an overflow dropped it early)
                w = (tick_ns - t0) / (ts[0] - t0)
                self.value = v0 + (vs[0] - v0) * (w if w > 0.0 else 0.0)
                return self.value
            self._dry += 1
            if self._has_prev2:
                x = self._continued(tick_ns, t0, v0)
                if x is not None:
                    self.value = x
                    return x
        self.value = v0
        return v0

    def _continued(self, tick_ns: int, t0: int, v0: V) -> V | None:
        """FOH past the newest knot: the last segment continued where the stream is steady
        (x(t) = v0 + slope * min(t - t0, seg + 4 delays, 10 seg)), or None (held)."""
        seg, seg0 = t0 - self._pt, self._pt - self._qt
        if not (0 < seg <= MAX_EXTRAPOLATED_SEGMENT_NS and 0 < seg0):
            return None
        d1, d0 = v0 - self._pv, self._pv - self._qv
        # slopes d1/seg and d0/seg0 agree: |d1*seg0 - d0*seg| <= tol * max(|d1*seg0|, |d0*seg|)
        # (both zero: a constant stream, continued as itself)
        a, b = d1 * seg0, d0 * seg
        ok = abs(a - b) <= STEADY_SLOPE * np.maximum(abs(a), abs(b))
        f = min(min(tick_ns - t0, seg + EXTRAPOLATION_DELAYS * self.delay_ns) / seg, EXTRAPOLATION_SEGMENTS)
        if not self._array:
            return v0 + d1 * f if ok else None
        if not ok.any():
            return None
        return np.where(ok, v0 + d1 * f, v0)   # type: ignore[return-value]

    def counters(self) -> ChannelTiming:
        return ChannelTiming(self.samples, self.late, self.underruns, self.overflows)

    def pending(self) -> int:
        """Samples buffered and not yet due."""
        return len(self._t)


@dataclass(frozen=True)
class DejitterState:
    locked_samples: int      # samples since the last (re)lock
    period_ns: float         # estimated sender period (nan before two samples)
    noise_ns: float          # running mean |arrival - grid|
    relocks: int             # phase jumps accepted (sender paused or restarted)
    outliers: int            # samples placed on the grid although they arrived far from it


class Dejitter:
    """Place the samples of an unstamped periodic stream on the sender's estimated grid.

    Times are kept as float offsets from an integer origin (the first arrival after a start):
    absolute ROS-time nanoseconds (~1.8e18) as floats would be quantised to 256 ns.
    """

    def __init__(self, window: int = 500, clip_widths: float = 3.0, jump_fraction: float = 0.5,
                 confirm: int = 3, min_noise_ns: float = 2_000.0, min_period_ns: float = 50_000.0) -> None:
        if window < 2 or confirm < 1:
            raise ValueError("window >= 2 and confirm >= 1 required")
        self.window = window
        self.clip_widths = clip_widths
        self.jump_fraction = jump_fraction      # |residual| above this fraction of the period: outlier
        self.confirm = confirm
        self.min_noise_ns = min_noise_ns
        self.min_period_ns = min_period_ns      # no sender is faster (20 kHz): a shorter first period is a burst
        self.relocks = 0
        self.outliers = 0
        self._last_out: int | None = None
        self._period = float("nan")
        self._alpha_w = 2.0 * (2 * window - 1) / (window * (window + 1))   # the fixed gains
        self._beta_w = 6.0 / (window * (window + 1))
        self._start(None, None)

    def _start(self, arrival_ns: int | None, seq: int | None) -> None:
        """Start again at ``arrival_ns`` (None: before any sample); the period estimate is kept."""
        self._n = 0 if arrival_ns is None else 1
        self._o = arrival_ns if arrival_ns is not None else 0      # integer origin [ns]
        self._t = 0.0                                              # estimated time of the last sample - origin
        self._seq = seq
        self._noise = float("nan")
        self._cand: list[tuple[float, int]] = []   # (arrival - j*P, j) of a possible phase jump
        self._run = 0                                # consecutive outliers

    def state(self) -> DejitterState:
        return DejitterState(self._n, self._period, self._noise, self.relocks, self.outliers)

    def place(self, arrival_ns: int, seq: int | None = None) -> int:
        """The estimated (grid) time of a sample that arrived at ``arrival_ns``; strictly later
        than the previous sample's (a restart on an arrival behind the grid cannot reorder)."""
        t = self._place(arrival_ns, seq)
        last = self._last_out
        if last is not None and t <= last:
            t = last + 1
        self._last_out = t
        return t

    def _place(self, arrival_ns: int, seq: int | None) -> int:
        n = self._n
        if n == 0:
            self._start(arrival_ns, seq)
            return arrival_ns
        k = 1
        if seq is not None and self._seq is not None:
            k = seq - self._seq
            if k <= 0 or k > 1000:       # another writer or a restarted one: start again
                self._start(arrival_ns, seq)
                return arrival_ns
        self._seq = seq
        a = float(arrival_ns - self._o)
        if n == 1:                       # the second sample gives the first period estimate
            period = (a - self._t) / k
            if not period >= self.min_period_ns:    # a burst (or a repeated time): start again here
                self._start(arrival_ns, seq)
                return arrival_ns
            self._period = period
            self._t = a
            self._n = 2
            return arrival_ns
        period = self._period
        pred = self._t + k * period
        e = a - pred
        if abs(e) > self.jump_fraction * period:
            return self._outlier(arrival_ns, a, pred, k)
        if self._run:
            self._cand.clear()
            self._run = 0
        if n >= self.window:
            alpha, beta = self._alpha_w, self._beta_w
        else:
            n += 1
            alpha = 2.0 * (2 * n - 1) / (n * (n + 1))
            beta = 6.0 / (n * (n + 1))
            self._n = n
        noise = self._noise
        ae = e if e >= 0 else -e
        if noise != noise:               # nan: the first residual
            noise = max(self.min_noise_ns, ae)
        c = self.clip_widths * (max(self.min_noise_ns, noise))
        ec = e if -c <= e <= c else (c if e > 0 else -c)
        t = pred + alpha * ec
        self._t = t
        self._period = period + beta * ec / k
        self._noise = noise + (ae - noise) * (0.04 if n >= 50 else 2.0 / n)
        return self._o + int(round(t))

    def _outlier(self, arrival_ns: int, a: float, pred: float, k: int) -> int:
        """Far from the grid: a delayed sample (placed on the grid) or the start of a phase jump."""
        self.outliers += 1
        self._run += 1
        if self._run > 4 * self.confirm:
            # nothing fits the grid any more (e.g. a first period taken from a burst): start again
            self.relocks += 1
            self._start(arrival_ns, self._seq)
            return arrival_ns
        period = self._period
        cand = self._cand
        j = 0
        if cand:
            j = cand[-1][1] + k
            if abs((a - j * period) - min(c[0] for c in cand)) > self.jump_fraction * period:
                cand.clear()
                j = 0
        cand.append((a - j * period, j))
        self._t = pred                   # keep the grid: a delayed sample is placed on it
        if len(cand) >= self.confirm:    # consistent with a new phase: lock to it
            self.relocks += 1
            anchor = min(c[0] for c in cand) + cand[-1][1] * period
            origin, seq = self._o, self._seq
            self._start(None, None)
            self._n, self._o, self._t, self._seq = 2, origin, anchor, seq
            return origin + int(round(anchor))
        # an early one (the sender sped up, or a sparse stream) is never placed after its
        # arrival: it was sent before it arrived, and a place on the grid ahead would delay
        # it by up to a whole estimated period
        return arrival_ns if a < pred else self._o + int(round(pred))
