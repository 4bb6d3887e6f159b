"""The measurement window the node benchmarks share: inputs streamed at a fixed rate with no
garbage collection in the measuring client, then a short settle, then receiving stops."""

from __future__ import annotations

import gc
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

__all__ = ["Window", "first_seen", "percentile", "stream_window"]


@dataclass(frozen=True)
class Window:
    t_start_ns: int          # time.time_ns() as the first input went out
    t_end_ns: int            # ... after the last one and the settle
    sends: int

    @property
    def seconds(self) -> float:
        return (self.t_end_ns - self.t_start_ns) / 1e9


def stream_window(duration_s: float, input_rate_hz: float, send: Callable[[int], None], *,
                  stop_receiving: Callable[[], None], settle_s: float = 0.2, after_s: float = 0.0,
                  at_last_send: Callable[[], None] | None = None) -> Window:
    """``send(k)`` for k = 1, 2, ... at ``input_rate_hz`` for ``duration_s``; ``at_last_send()``
    right after the last; ``settle_s`` later the window ends; ``after_s`` later still (e.g. for
    the next diagnostics) ``stop_receiving()``.

    No collection in the client from the first send until receiving stops: a full one over the
    ~10^5 received messages holds the GIL for tens of ms (the node freezes its objects for the
    same reason), and what arrives after the window is neither counted nor allowed to compete
    for the GIL while the caller computes its figures."""
    gc_was = gc.isenabled()
    gc.disable()
    try:
        t_start = time.time_ns()
        k = 0
        next_t = time.monotonic()
        end = next_t + duration_s
        while time.monotonic() < end:
            k += 1
            send(k)
            next_t += 1.0 / input_rate_hz
            time.sleep(max(0.0, next_t - time.monotonic()))
        if at_last_send is not None:
            at_last_send()
        time.sleep(settle_s)
        t_end = time.time_ns()
        if after_s > 0:
            time.sleep(after_s)
        stop_receiving()
    finally:
        if gc_was:
            gc.enable()
    return Window(t_start, t_end, k)


def percentile(a: np.ndarray, q: float) -> float:
    """``np.percentile`` of ``a`` (NaN when empty)."""
    return float(np.percentile(a, q)) if a.size else float("nan")


def first_seen(values: list[float]) -> dict[float, int]:
    """The index of the first row carrying each distinct value (the first tick that used an input)."""
    out: dict[float, int] = {}
    for i, v in enumerate(values):
        if v not in out:
            out[v] = i
    return out
