"""Real-time set-up of a node process: SCHED_FIFO for its threads, CPU wake-up latency.

Pure OS calls (no rclpy).  Linux applies scheduling per thread: ``sched_setscheduler``
with a thread id changes only that thread, and threads created later inherit the policy
of the thread that creates them.
"""

from __future__ import annotations

import os
import struct
import threading
from dataclasses import dataclass

from ..engine.params import AUTO_RT_PRIORITY, NodeParams, RtAuto

__all__ = ["RtSetup", "requested_priority", "set_fifo", "lift_process_threads", "lift_executor_and_dds",
           "CpuLatencyRequest"]

_DMA_LATENCY = "/dev/cpu_dma_latency"


def requested_priority(p: NodeParams) -> int:
    """The SCHED_FIFO priority the loop thread asks for (0 = normal scheduling)."""
    return AUTO_RT_PRIORITY if isinstance(p.realtime_priority, RtAuto) else int(p.realtime_priority)


def set_fifo(tid: int, priority: int) -> None:
    """SCHED_FIFO at ``priority`` for thread ``tid`` (0 = the calling thread); OSError if refused."""
    os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))


def lift_process_threads(priority: int, skip: frozenset[int] = frozenset()) -> int:
    """SCHED_FIFO ``priority`` for every thread of this process not in ``skip`` (e.g. the DDS
    receive and event threads, which deliver inputs and acknowledgements to the real-time loop:
    at normal priority they can be preempted while holding a writer's lock).  Returns how many."""
    n = 0
    try:
        tids = [int(t) for t in os.listdir("/proc/self/task")]
    except OSError:
        return 0
    for tid in tids:
        if tid in skip:
            continue
        try:
            if os.sched_getscheduler(tid) == os.SCHED_OTHER:
                set_fifo(tid, priority)
                n += 1
        except OSError:           # the thread ended meanwhile, or not permitted
            pass
    return n


class CpuLatencyRequest:
    """Hold a PM QoS CPU latency request (``/dev/cpu_dma_latency``) while open: with 0 us the
    idle CPUs poll instead of halting, so a sleeping loop wakes without the idle-exit delay
    (on a VM: without a halt and re-entry of the virtual CPU).  The request ends on close()."""

    def __init__(self, latency_us: int) -> None:
        self.latency_us = latency_us
        self.error = ""
        self._fd = -1
        try:
            self._fd = os.open(_DMA_LATENCY, os.O_WRONLY)
            os.write(self._fd, struct.pack("i", latency_us))
        except OSError as exc:
            self.error = f"{_DMA_LATENCY}: {exc.strerror or exc}"
            self.close()

    @property
    def active(self) -> bool:
        return self._fd >= 0

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1


@dataclass(frozen=True)
class RtSetup:
    """What the process got: the loop thread's priority (0 = normal) and why not, if refused."""

    priority: int
    refused: str = ""


def lift_executor_and_dds(loop_priority: int) -> RtSetup:
    """From the executor (main) thread before the loop thread starts: the calling thread and the
    process's other threads one below ``loop_priority``.  A new thread then inherits it."""
    below = max(1, loop_priority - 1)
    try:
        set_fifo(0, below)
    except (OSError, AttributeError) as exc:
        return RtSetup(0, str(getattr(exc, "strerror", None) or exc))
    lift_process_threads(below, frozenset({threading.get_native_id()}))
    return RtSetup(loop_priority)
