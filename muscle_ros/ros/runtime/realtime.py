"""Real-time set-up of a node process: SCHED_FIFO for its threads, CPU wake-up latency.

Pure OS calls (no rclpy).  Linux applies scheduling per thread: ``sched_setscheduler``
with a thread id changes only that thread, and threads created later inherit the policy
of the thread that creates them.
"""

from __future__ import annotations

import os
import struct
import threading
from collections import deque
from dataclasses import dataclass

from ..engine.params import AUTO_RT_PRIORITY, NodeParams, RtAuto

__all__ = ["RtSetup", "requested_priority", "set_fifo", "lift_process_threads", "lift_executor_and_dds",
           "CpuLatencyRequest", "SATURATED_IDLE", "dropped_priority", "IdleMeter"]

_DMA_LATENCY = "/dev/cpu_dma_latency"
#: a machine with less idle CPU than this share of all its CPUs, over a loop's behind stretch, is
#: saturated: beside real-time threads its normal threads (a shell, the launcher) may get none
SATURATED_IDLE = 0.05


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


def dropped_priority(loop_priority: int, idle_fraction: float | None) -> int:
    """The SCHED_FIFO priority a loop thread that has fallen behind drops to (0 = normal scheduling).

    Two below its own: under the process's executor and DDS threads (one below,
    ``lift_executor_and_dds``), which then get the CPU first (signals, diagnostics, inputs), and
    still above a controller at a lower real-time priority and every normal thread.  Dropped to
    normal scheduling instead, the loop sat below that controller and its own threads and
    collapsed (40-55 % of the ticks published; docs/performance.md, "Where a loop that falls
    behind drops to").  Normal scheduling only when the machine had (almost) no idle CPU over the
    stretch (``idle_fraction`` < SATURATED_IDLE, or unknown): then real-time threads may be
    starving every other thread, as more saturated real-time loops than cores do."""
    if idle_fraction is None or idle_fraction < SATURATED_IDLE or loop_priority - 2 < 1:
        return 0
    return loop_priority - 2


class IdleMeter:
    """The whole machine's idle CPU share over the last ``keep`` samples' span (0.5-0.75 s with
    the defaults), for the loop thread.

    ``poll(now)`` samples /proc/stat's first line (idle + iowait of all CPUs) every ``every_s``
    (one ``pread`` of a kept descriptor: ~13 µs on the test VM, the kernel formats the whole
    file); ``fraction(now)`` reads it once more and returns the idle share of all CPUs since the
    oldest kept sample, None without /proc/stat or without a sample at least ``every_s`` old."""

    def __init__(self, path: str = "/proc/stat", every_s: float = 0.25, keep: int = 3) -> None:
        self.every_ns = int(every_s * 1e9)
        self._samples: deque[tuple[int, int]] = deque(maxlen=keep)
        self._next_ns = 0
        self._tick_ns = 1e9 / os.sysconf("SC_CLK_TCK")
        self.ncpu = 0
        try:
            self._fd = os.open(path, os.O_RDONLY)
            text = os.pread(self._fd, 1 << 16, 0).decode()
            self.ncpu = sum(1 for ln in text.splitlines() if ln.startswith("cpu") and ln[3:4].isdigit())
        except (OSError, UnicodeDecodeError):
            self._fd = -1

    def _idle_ns(self) -> int | None:
        if self._fd < 0 or self.ncpu <= 0:
            return None
        try:
            fields = os.pread(self._fd, 256, 0).split(b"\n", 1)[0].split()
            return int((int(fields[4]) + int(fields[5])) * self._tick_ns)     # cpu user nice system idle iowait
        except (OSError, ValueError, IndexError):
            return None

    def poll(self, now_ns: int) -> None:
        if now_ns >= self._next_ns:
            self._next_ns = now_ns + self.every_ns
            idle = self._idle_ns()
            if idle is not None:
                self._samples.append((now_ns, idle))

    def fraction(self, now_ns: int) -> float | None:
        idle = self._idle_ns()
        if idle is None or not self._samples:
            return None
        t0, idle0 = self._samples[0]
        if now_ns - t0 < self.every_ns:
            return None
        return max(0.0, min(1.0, (idle - idle0) / (self.ncpu * (now_ns - t0))))

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1
