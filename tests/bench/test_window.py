"""The measurement window the node benchmarks share (bench.window): what it does, not how fast."""

from __future__ import annotations

import gc

import numpy as np
import pytest

from muscle_ros.bench.window import first_seen, percentile, stream_window


def test_stream_window_sends_in_order_without_gc_and_stops_receiving_once() -> None:
    seen: list[tuple[int, bool]] = []
    stops: list[bool] = []
    last: list[int] = []
    gc_before = gc.isenabled()
    win = stream_window(0.05, 200.0, lambda k: seen.append((k, gc.isenabled())),
                        stop_receiving=lambda: stops.append(gc.isenabled()), settle_s=0.0,
                        at_last_send=lambda: last.append(len(seen)))
    assert [k for k, _ in seen] == list(range(1, len(seen) + 1)) and win.sends == len(seen) >= 1
    assert not any(enabled for _, enabled in seen) and stops == [False] and last == [len(seen)]
    assert gc.isenabled() == gc_before and win.t_end_ns >= win.t_start_ns and win.seconds >= 0


def test_stream_window_restores_gc_when_sending_fails() -> None:
    gc_before = gc.isenabled()

    def fail(_k: int) -> None:
        raise RuntimeError("publisher gone")

    with pytest.raises(RuntimeError, match="publisher gone"):
        stream_window(1.0, 100.0, fail, stop_receiving=lambda: None)
    assert gc.isenabled() == gc_before


def test_first_seen_and_percentile() -> None:
    assert first_seen([0.1, 0.1, 0.2, 0.1, 0.3]) == {0.1: 0, 0.2: 2, 0.3: 4}
    assert np.isnan(percentile(np.array([]), 99)) and percentile(np.arange(101.0), 50) == 50.0
