"""Shared pieces of the ROS tests (no tests here): holding inputs for a while, and the fields a
topic of the contract names existing on its message type."""

from __future__ import annotations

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
