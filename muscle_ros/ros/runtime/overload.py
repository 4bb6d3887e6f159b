"""When the loop cannot hold its rate: what to tell the terminal, and how often.  Pure (no rclpy).

``/diagnostics`` already reports every window; a user who never echoes it
would not learn that the configured rate is not being held.  The node feeds
``OverloadReporter`` one ``LoopWindow`` per diagnostics period and logs what it
returns: one line when an overload starts, one every ``report_every_s`` while
it lasts (figures since the previous line), one when it clears (figures over
the whole episode).  ``startup_rate_check`` says at start-up when the period is
below the measured cost of one tick, i.e. the rate is unreachable whatever the
load.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

__all__ = ["LoopWindow", "OverloadReporter", "OverloadLine", "log_overload_line", "startup_rate_check"]

RATE_RATIO = 0.90          # achieved / configured below this: overloaded
SKIPPED_RATIO = 0.10       # skipped / run ticks above this: overloaded


@dataclass(frozen=True)
class LoopWindow:
    """Loop counters over one diagnostics window (deltas), at monotonic time ``now_s``."""
    now_s: float
    ticks: int
    skipped: int
    overruns: int


@dataclass(frozen=True)
class OverloadLine:
    message: str
    cleared: bool            # True: the overload is over (log at INFO); False: WARN


@dataclass
class _Sums:
    seconds: float = 0.0
    ticks: int = 0
    skipped: int = 0
    overruns: int = 0

    def add(self, seconds: float, w: LoopWindow) -> None:
        self.seconds += seconds
        self.ticks += w.ticks
        self.skipped += w.skipped
        self.overruns += w.overruns

    def rate(self) -> float:
        return self.ticks / self.seconds if self.seconds > 0 else 0.0


class OverloadReporter:
    """Throttled overload lines from successive windows (the clock is the windows' ``now_s``)."""

    def __init__(self, rate_hz: float, report_every_s: float = 5.0, advice: str = "lower rate_hz") -> None:
        if not rate_hz > 0 or not report_every_s > 0:
            raise ValueError("rate_hz and report_every_s must be > 0")
        self.rate_hz = rate_hz
        self.advice = advice                # the line's remedy (on sim time: also a slower simulation)
        self.report_every_s = report_every_s
        self._prev_s: float | None = None
        self._since_line = _Sums()
        self._episode: _Sums | None = None      # None: not overloaded
        self._last_line_s = 0.0

    def overloaded(self, seconds: float, w: LoopWindow) -> bool:
        if seconds <= 0:
            return False
        achieved = w.ticks / seconds
        return achieved < RATE_RATIO * self.rate_hz or w.skipped > SKIPPED_RATIO * max(w.ticks, 1)

    def update(self, w: LoopWindow) -> OverloadLine | None:
        prev, self._prev_s = self._prev_s, w.now_s
        if prev is None:                    # the first window only starts the clock
            return None
        seconds = w.now_s - prev
        if self.overloaded(seconds, w):
            if self._episode is None:
                self._episode, self._since_line = _Sums(), _Sums()
                self._episode.add(seconds, w)
                self._since_line.add(seconds, w)
                return self._line(w.now_s, "loop overloaded")
            self._episode.add(seconds, w)
            self._since_line.add(seconds, w)
            if w.now_s - self._last_line_s >= self.report_every_s:
                return self._line(w.now_s, "loop still overloaded")
            return None
        if self._episode is None:
            return None
        ep, self._episode = self._episode, None
        return OverloadLine(
            f"loop overload cleared after {ep.seconds:.1f} s ({self.rate_hz:g} Hz held again); during it: "
            f"{ep.rate():.1f} Hz achieved, {ep.skipped} ticks skipped, {ep.overruns} overruns", cleared=True)

    def _line(self, now_s: float, what: str) -> OverloadLine:
        s, self._since_line = self._since_line, _Sums()
        self._last_line_s = now_s
        return OverloadLine(
            f"{what}: {s.rate():.1f} Hz achieved of {self.rate_hz:g} Hz configured; {s.skipped} ticks skipped, "
            f"{s.overruns} overruns in the last {s.seconds:.1f} s (see /diagnostics; {self.advice})", cleared=False)


def startup_rate_check(rate_hz: float, tick_cost_ns: float) -> str | None:
    """A warning when the period is below the measured cost of one tick (else None)."""
    period_ns = 1e9 / rate_hz
    if not tick_cost_ns > period_ns:
        return None
    return (f"rate_hz {rate_hz:g}: the period ({period_ns / 1e3:.1f} us) is below the measured cost of one tick "
            f"(~{tick_cost_ns / 1e3:.1f} us: model step and output serialisation, measured at start-up); this rate "
            f"is unreachable here, expect at most ~{1e9 / tick_cost_ns:.0f} Hz and skipped ticks")


def log_overload_line(logger: Any, line: OverloadLine | None) -> None:
    """Write ``line`` to an rclpy logger: INFO when the overload cleared, else WARN.

    Two call sites on purpose: rclpy's logger raises ``ValueError('Logger severity cannot be
    changed between calls.')`` when one call site logs at two severities.
    """
    if line is None:
        return
    if line.cleared:
        logger.info(line.message)
    else:
        logger.warning(line.message)
