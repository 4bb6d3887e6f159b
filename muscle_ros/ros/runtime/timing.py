"""Tick scheduling and timing statistics.  Pure (no rclpy); clocks are passed in.

Deadline grid: tick k is due at D_k = t0 + k·P.  ``Scheduler.due(now)`` says
how many ticks to run now: normally 1 (the loop woke at D_k); after a late
wake-up it runs every missed tick back-to-back (catch-up) so that model time
keeps matching clock time, unless more than ``max_catch_up`` are missed: then
the oldest are skipped (counted) and the grid jumps to the present.  Nothing is
silently absorbed: every late tick is an overrun and every dropped one is a
skipped tick.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import numpy as np

__all__ = ["PHASES", "Scheduler", "Due", "TickStats", "WindowStats"]


@dataclass(frozen=True)
class Due:
    run: int        # ticks to run now, back-to-back (grid indices first_index .. first_index+run-1)
    skipped: int    # ticks dropped before them
    first_index: int


class Scheduler:
    """The deadline grid of one loop.  All times in integer nanoseconds of one clock.

    The period is kept as an exact fraction of nanoseconds, so the grid never
    drifts from model time (k steps of 1/rate_hz) whatever the rate.
    """

    def __init__(self, rate_hz: float, t0_ns: int, max_catch_up: int) -> None:
        if not rate_hz > 0:
            raise ValueError("rate_hz must be > 0")
        period = Fraction(10**9) / Fraction(rate_hz)
        self._num, self._den = period.numerator, period.denominator
        self.period_ns = int(round(float(period)))
        self.t0_ns = t0_ns
        self.max_catch_up = max_catch_up
        self.next_index = 0          # grid index of the next tick to run
        self.skipped = 0
        self.rebases = 0             # the clock went backwards (e.g. simulation restarted)

    def deadline(self, index: int) -> int:
        return self.t0_ns + (index * self._num) // self._den

    def next_deadline(self) -> int:
        return self.deadline(self.next_index)

    def resume_at(self, t_ns: int) -> None:
        """Re-anchor the grid so that the next tick is due at ``t_ns`` (a start or a resume
        after a pause: the ticks of the pause are neither caught up nor counted as skipped)."""
        self.t0_ns = t_ns - (self.next_index * self._num) // self._den

    def due(self, now_ns: int) -> Due:
        """Ticks due at ``now_ns`` (run = 0 if the next deadline has not come)."""
        if self.next_index > 0 and now_ns < self.deadline(self.next_index - 2):
            self.rebases += 1           # re-anchor the grid at the present
            self.t0_ns = now_ns - (self.next_index * self._num) // self._den
        latest = ((now_ns - self.t0_ns) * self._den) // self._num   # last index whose deadline has come
        if latest < self.next_index:
            return Due(0, 0, self.next_index)
        behind = latest - self.next_index + 1
        skipped = max(0, behind - 1 - self.max_catch_up)
        self.skipped += skipped
        first = self.next_index + skipped
        run = behind - skipped
        self.next_index = first + run
        return Due(run, skipped, first)


@dataclass(frozen=True)
class WindowStats:
    ticks: int
    seconds: float
    rate_hz: float
    period_error_p99_ms: float     # p99 of |start_k - start_{k-1} - P|
    period_error_max_ms: float
    step_time_p99_us: float        # model step + publishing of one tick
    step_time_max_us: float
    lateness_p99_ms: float         # start_k - D_k
    # the tick's phases (``TickStats.phase``), p50 / p99 in us: taking and offering the inputs,
    # the step (with the lengths), filling, publishing and recording the outputs; () if not marked
    phase_us: tuple[tuple[float, float], ...] = ()


#: the phases of a tick, in order (diagnostics keys ``tick_<phase>_us_p50`` / ``_p99``)
PHASES = ("inputs", "step", "outputs")


class TickStats:
    """Ring buffers of per-tick times, written by the loop, read by diagnostics."""

    def __init__(self, period_ns: int, capacity: int = 8192) -> None:
        self.period_ns = period_ns
        self.capacity = capacity
        self.start = np.zeros(capacity, dtype=np.int64)      # actual start time of tick
        self.late = np.zeros(capacity, dtype=np.int64)       # start - deadline
        self.work = np.zeros(capacity, dtype=np.int64)       # end - start
        self.phases = np.full((capacity, len(PHASES)), -1, dtype=np.int64)   # ns per phase, -1 = not marked
        self.count = 0                                       # ticks recorded so far
        self.overruns = 0                                    # ticks that ended after the next deadline
        self._read = 0
        # whole-run histogram of |period error| in 10 us bins (last bin: >= 20 ms)
        self.hist = [0] * 2001
        self._prev_start = 0

    def record(self, deadline_ns: int, start_ns: int, end_ns: int) -> None:
        i = self.count % self.capacity
        self.start[i] = start_ns
        self.late[i] = start_ns - deadline_ns
        self.work[i] = end_ns - start_ns
        if end_ns > deadline_ns + self.period_ns:
            self.overruns += 1
        if self._prev_start:
            b = abs(start_ns - self._prev_start - self.period_ns) // 10_000
            self.hist[b if b < 2000 else 2000] += 1
        self._prev_start = start_ns
        self.count += 1

    def phase(self, inputs_ns: int, step_ns: int, outputs_ns: int) -> None:
        """The tick about to be recorded (called by the tick, before ``record``): its phases' times."""
        row = self.phases[self.count % self.capacity]
        row[0] = inputs_ns
        row[1] = step_ns
        row[2] = outputs_ns

    def pause(self) -> None:
        """The loop pauses: the first tick after it is no period sample, and the next
        window starts after the pause."""
        self._prev_start = 0
        self._read = self.count

    def total_period_error_ms(self, q: float) -> float:
        """Quantile ``q`` (0..100) of |period error| over the whole run (10 us resolution, upper edge)."""
        h = np.array(self.hist)
        n = int(h.sum())
        if n == 0:
            return float("nan")
        k = int(np.searchsorted(np.cumsum(h), q / 100.0 * n))
        return (k + 1) * 0.01

    def window(self) -> WindowStats:
        """Statistics of the ticks recorded since the previous call."""
        end = self.count
        begin = max(self._read, end - self.capacity + 1)
        self._read = end
        n = end - begin
        if n < 2:
            return WindowStats(n, 0.0, 0.0, float("nan"), float("nan"), float("nan"), float("nan"), float("nan"))
        idx = np.arange(begin, end) % self.capacity
        starts = self.start[idx]
        dt = np.diff(starts)
        err = np.abs(dt - self.period_ns)
        seconds = (starts[-1] - starts[0]) / 1e9
        work = self.work[idx]
        late = self.late[idx]
        ph = self.phases[idx]
        marked = ph[ph[:, 0] >= 0]
        q = np.percentile(marked, [50, 99], axis=0) / 1e3 if marked.size else np.empty((2, 0))
        phase_us = tuple((float(p50), float(p99)) for p50, p99 in q.T)
        return WindowStats(
            ticks=n, seconds=seconds, rate_hz=(n - 1) / seconds if seconds > 0 else 0.0,
            period_error_p99_ms=float(np.percentile(err, 99)) / 1e6,
            period_error_max_ms=float(err.max()) / 1e6,
            step_time_p99_us=float(np.percentile(work, 99)) / 1e3,
            step_time_max_us=float(work.max()) / 1e3,
            lateness_p99_ms=float(np.percentile(late, 99)) / 1e6, phase_us=phase_us)
