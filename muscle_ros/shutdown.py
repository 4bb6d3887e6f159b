"""An ordered stop on SIGINT/SIGTERM for our own processes (node, record, replay).

rclpy's default signal handlers (``SignalHandlerOptions.ALL``) shut the context
down from a signal thread while the executor may be inside a callback or
building its wait set, and while our loop thread publishes: a diagnostics
publish then fails with "publisher's context is invalid" (or the wait set with
"the given context is not valid") and the process ends with a traceback.  So
our processes initialise rclpy with ``SignalHandlerOptions.NO`` and install
these handlers instead: a signal only *requests* the stop; the main thread
leaves its ``spin_once`` loop (within one timeout), stops the tick loop, closes
the bag, destroys the node and only then shuts the context down.
"""

from __future__ import annotations

import signal
import threading
from types import FrameType
from typing import Any

__all__ = ["StopRequest", "SPIN_TIMEOUT_S"]

SPIN_TIMEOUT_S = 0.1     # a requested stop is seen within this long by a spin_once loop


class StopRequest:
    """SIGINT/SIGTERM (or ``request()``) set a flag; ``restore()`` puts the old handlers back."""

    def __init__(self, signals: tuple[signal.Signals, ...] = (signal.SIGINT, signal.SIGTERM)) -> None:
        self.event = threading.Event()
        self.signum = 0
        self._old: dict[signal.Signals, Any] = {s: signal.signal(s, self._handle) for s in signals}

    def _handle(self, signum: int, _frame: FrameType | None) -> None:
        self.signum = signum
        self.event.set()

    def request(self) -> None:
        """Ask for the stop from code (any thread), e.g. when the tick loop failed."""
        self.event.set()

    def __call__(self) -> bool:
        return self.event.is_set()

    def restore(self) -> None:
        for s, h in self._old.items():
            signal.signal(s, h)
        self._old = {}
