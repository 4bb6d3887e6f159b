"""Shared pieces of the ROS tests (no tests here): holding inputs for a while, the fields a
topic of the contract names existing on its message type, and a node process's threads'
scheduling."""

from __future__ import annotations

import os
import time
from typing import Any


def hold(probe: Any, values: dict[str, Any], seconds: float, prefix: str = "") -> None:
    """Publish every ``prefix + key`` (``probe.publish``: a Probe's topics or a GroupProbe's roles)
    with its value every 20 ms for ``seconds``."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        for k, v in values.items():
            probe.publish(f"{prefix}{k}", v)
        time.sleep(0.02)


def assert_fields_exist(topic: Any) -> None:
    """Every field path of a contract topic (``a.b.c``) is an attribute path of its message type."""
    from muscle_ros.ros.contract import message_class

    msg = message_class(topic.type)()
    for path in topic.fields:
        obj = msg
        for part in path.split("."):
            assert hasattr(obj, part), f"{topic.name}: {topic.type} has no field {path}"
            obj = getattr(obj, part)


def thread_scheduling(pid: int) -> dict[str, tuple[int, int]]:
    """(policy, real-time priority) of every thread of process ``pid``, keyed ``<name>/<tid>``
    (``os.SCHED_OTHER`` 0, ``os.SCHED_FIFO`` 1); a thread that ends meanwhile is left out."""
    out: dict[str, tuple[int, int]] = {}
    for tid in os.listdir(f"/proc/{pid}/task"):
        try:
            with open(f"/proc/{pid}/task/{tid}/comm") as f:
                name = f.read().strip()
            out[f"{name}/{tid}"] = (os.sched_getscheduler(int(tid)), os.sched_getparam(int(tid)).sched_priority)
        except OSError:
            continue
    return out
