"""clients.process.NodeProcess (log appending, the kill after a refused SIGINT) and the measurement
window the node benchmarks share (bench.window): what they do, not how fast."""

from __future__ import annotations

import gc
import signal

import numpy as np
import pytest

from muscle_ros.clients.process import NodeProcess
from muscle_ros.bench.window import first_seen, percentile, stream_window


def test_node_process_appends_to_its_log_and_reports_its_own_output(tmp_path) -> None:
    log = tmp_path / "node.log"
    for _ in range(2):
        p = NodeProcess(0, module="platform", log_path=log, append_log=True)
        p.proc.wait(timeout=30)
        assert p.stop() == 0 and not p.killed
        assert p.output.count("\n") == 1            # this run's line only
    assert log.read_text().count("\n") == 2         # both runs kept


def test_node_process_kills_what_ignores_sigint(tmp_path) -> None:
    p = NodeProcess(0, module="timeit", extra_args=["-n", "1000000000", "-r", "1", "pass"],
                    preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    assert p.alive()
    assert p.stop(timeout=0.5) == -signal.SIGKILL and p.killed and not p.alive()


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
