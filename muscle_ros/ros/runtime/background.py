"""Work done in small steps in the tick loop's own slack, between ticks (pure: clocks passed in).

A group's 1 Hz diagnostics report at 700 muscles is ~14 ms of Python.  Built in the executor
thread it competes for the GIL with the loop thread (the interpreter hands the GIL over every
switch interval), so the ~30 ticks of that stretch each take up to twice as long: measured
with ``bench-node --group 700``, the report alone put the node's p99 period error from 0.35 ms
(diagnostics every 5 s) to 0.65 ms (every second).  Here the report is a generator that yields
between short steps (most ~0.05 ms, the longest ~0.5 ms), and the loop thread runs its steps after a tick while the next
deadline is at least ``SLACK_NEED_NS`` away: no second thread wants the GIL, and no tick waits.
"""

from __future__ import annotations

from collections.abc import Callable, Generator
from dataclasses import dataclass
from typing import Any, TypeVar

__all__ = ["SLACK_NEED_NS", "SLACK_PATIENCE_NS", "Job", "Steps", "drain"]

T = TypeVar("T")
#: work in small steps: a generator that yields between steps and returns its result
Steps = Generator[None, None, T]
SLACK_NEED_NS = 250_000        # a step starts only this long before the next deadline or earlier
SLACK_PATIENCE_NS = 500_000_000   # a job that waited this long gets one step per batch of ticks, slack or not


def drain(steps: Steps[T]) -> T:
    """Run ``steps`` to the end at once; its result."""
    while True:
        try:
            next(steps)
        except StopIteration as done:
            return done.value


@dataclass
class Job:
    """One piece of background work: its ``steps``, and ``done(result)`` called (in the loop
    thread) when they end; ``since_ns`` = when it was submitted (the loop's clock)."""

    steps: Steps[Any]
    done: Callable[[Any], None]
    since_ns: int

    def run(self, now: Callable[[], int], deadline_ns: int, need_ns: int = SLACK_NEED_NS,
            patience_ns: int = SLACK_PATIENCE_NS) -> bool:
        """Steps while ``deadline_ns - now() >= need_ns`` (one step regardless once the job has
        waited ``patience_ns``: an overloaded loop still reports); True when the job has ended."""
        forced = now() - self.since_ns >= patience_ns
        while forced or deadline_ns - now() >= need_ns:
            try:
                next(self.steps)
            except StopIteration as end:
                self.done(end.value)
                return True
            if forced:
                break
        return False
