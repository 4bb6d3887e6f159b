"""The loop thread's background work: stepped in the thread between ticks, not beside them
(a ThreadLoop over a stand-in node: no DDS)."""

from __future__ import annotations

import threading
import time
from types import SimpleNamespace
from typing import Any

from muscle_ros.ros.engine.params import parse_params
from muscle_ros.ros.runtime.background import Steps
from muscle_ros.ros.runtime.loop import ThreadLoop


class _Node:
    def __init__(self) -> None:
        self.context = SimpleNamespace(ok=lambda: True, try_shutdown=lambda: None)
        self.errors: list[str] = []

    def get_logger(self) -> Any:
        return SimpleNamespace(info=lambda *a, **k: None, warning=lambda *a, **k: None,
                               error=lambda msg, **k: self.errors.append(msg), fatal=lambda *a, **k: None)

    def get_clock(self) -> Any:
        return SimpleNamespace(now=lambda: SimpleNamespace(nanoseconds=time.time_ns()))


def _loop(ticks: list[int]) -> ThreadLoop:
    params = parse_params({"rate_hz": 1000.0, "realtime_priority": 0, "cpu_dma_latency_us": -1})
    return ThreadLoop(_Node(), params, lambda stamp: ticks.append(threading.get_ident()))


def _steps(n: int, threads: list[int]) -> Steps[str]:
    for _ in range(n):
        threads.append(threading.get_ident())
        time.sleep(20e-6)                 # a little work per step
        yield
    return "report"


def test_submitted_work_runs_in_the_loop_thread_between_ticks_and_ends_with_done():
    ticks: list[int] = []
    loop = _loop(ticks)
    loop.start()
    try:
        time.sleep(0.05)
        threads: list[int] = []
        done: list[Any] = []
        assert loop.submit(_steps(40, threads), done.append)
        assert not loop.submit(_steps(1, []), done.append)     # one job at a time: not taken
        end = time.monotonic() + 5.0
        while not done and time.monotonic() < end:
            time.sleep(0.01)
        assert done == ["report"]
        assert set(threads) == {loop._thread.ident} == set(ticks)   # no second thread did the work
        n = len(ticks)
        time.sleep(0.1)
        assert len(ticks) > n + 10                                  # ticking goes on
        assert loop.submit(_steps(1, []), done.append)              # the next job is taken again
    finally:
        loop.stop()


def test_with_no_loop_thread_running_work_runs_at_once_in_the_caller():
    loop = _loop([])
    threads: list[int] = []
    done: list[Any] = []
    assert loop.submit(_steps(3, threads), done.append)
    assert done == ["report"] and set(threads) == {threading.get_ident()}


def test_a_failing_job_is_logged_and_dropped_and_the_loop_goes_on():
    ticks: list[int] = []
    loop = _loop(ticks)
    loop.start()
    try:
        def bad() -> Steps[None]:
            yield
            raise ValueError("broken report")

        assert loop.submit(bad(), lambda _: None)
        end = time.monotonic() + 5.0
        while not loop.node.errors and time.monotonic() < end:
            time.sleep(0.01)
        n = len(ticks)
        time.sleep(0.1)
        assert len(ticks) > n + 10 and loop.error is None
        assert "broken report" in loop.node.errors[0]
        assert loop.submit(_steps(1, []), lambda _: None)           # pending work was dropped
    finally:
        loop.stop()
