"""The test and demo clients' real-time scheduling: the calling thread (and the DDS threads a
probe started inside inherits) at SCHED_FIFO while a client streams, where the process may
(root or CAP_SYS_NICE), below the nodes' loop threads (``ros.realtime``: 20)."""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["CLIENT_RT_PRIORITY", "fifo", "fine_timer_slack"]

CLIENT_RT_PRIORITY = 10


@contextmanager
def fifo(priority: int = CLIENT_RT_PRIORITY) -> Iterator[bool]:
    """The calling thread at SCHED_FIFO ``priority`` inside the block (yields whether it got it;
    priority <= 0 or a refusal: unchanged), the caller's scheduling back afterwards."""
    policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
    lifted = False
    if priority > 0:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            lifted = True
        except (OSError, AttributeError):
            pass
    try:
        yield lifted
    finally:
        if lifted:
            try:
                os.sched_setscheduler(0, policy, param)
            except OSError:
                pass


def fine_timer_slack() -> None:
    """This thread's timer slack to 1 ns (prctl PR_SET_TIMERSLACK; the default 50 us is added to
    every sleep), where the kernel allows it."""
    try:
        import ctypes

        ctypes.CDLL(None).prctl(29, ctypes.c_ulong(1), 0, 0, 0)
    except (OSError, AttributeError):
        pass
