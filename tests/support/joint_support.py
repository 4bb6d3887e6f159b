"""Shared pieces of the joint-space tests (single node and group node): the closed-form isometric
force, a /joint_states publisher, holding inputs until an output is stationary, bad joint states."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from muscle_ros.model import form


def isometric_p_kurcz(form_name: str, x0: float) -> float:
    """Closed-form static P_kurcz at a = 1 with the insertion held at x0: element j carries
    T_j = P_kurcz + w_j and x0 = Σ T_j / K_j (a series chain at rest)."""
    chain = form(form_name)
    k = np.array(chain.stiffness)
    w = np.array(chain.internal_force_weights())
    return float((x0 - np.sum(w / k)) / np.sum(1.0 / k))


class JointStates:
    """A /joint_states publisher on a probe's rclpy node."""

    def __init__(self, node: Any) -> None:
        from sensor_msgs.msg import JointState

        self._type = JointState
        self.pub = node.create_publisher(JointState, "/joint_states", 10)

    def send(self, names: Sequence[str], positions: Sequence[float], stamp_ns: int | None = None) -> None:
        m = self._type()
        m.name = list(names)
        m.position = [float(p) for p in positions]
        if stamp_ns is not None:
            m.header.stamp.sec, m.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
        self.pub.publish(m)

    def wait_subscribed(self, timeout: float, what: str) -> None:
        end = time.monotonic() + timeout
        while self.pub.get_subscription_count() == 0:
            assert time.monotonic() < end, what
            time.sleep(0.05)


def hold_until_stationary(publish: Callable[[], None], read: Callable[[], Any], timeout: float) -> None:
    """Publish the inputs every 10 ms until ``read()`` (an output, scalar or array) stops changing
    between two 0.5 s rounds (to 1e-12 relative).  A loaded machine may skip ticks, so this waits
    for a stationary output rather than a fixed time."""
    end = time.monotonic() + timeout
    previous = None
    while time.monotonic() < end:
        for _ in range(50):
            publish()
            time.sleep(0.01)
        now = np.asarray(read(), dtype=float)
        if previous is not None and np.all(np.abs(now - previous) < 1e-12 * np.abs(now)):
            return
        previous = now


def send_bad_joint_states(js: JointStates, messages: Callable[[], list[tuple[int, Any]]], q: float) -> None:
    """Five JointStates without the joint and five with a NaN angle: the outputs keep coming and
    keep the last good angle ``q``."""
    n0 = len(messages())
    for _ in range(5):
        js.send(["shoulder"], [0.3])
        js.send(["elbow"], [math.nan])
        time.sleep(0.02)
    end = time.monotonic() + 10.0
    while len(messages()) <= n0 + 100 and time.monotonic() < end:   # (0.1 s of ticks at least)
        time.sleep(0.05)
    after = messages()
    assert len(after) > n0
    assert all(m.position[0] == q for _t, m in after[n0:])


def wait_for_diagnostics(read: Callable[[], list[dict[str, str]]], ok: Callable[[list[dict[str, str]]], bool],
                         timeout: float = 15.0) -> list[dict[str, str]]:
    """Poll ``read()`` (statuses, oldest first) until ``ok`` holds for them (diagnostics come
    at 1 Hz, later on a loaded machine); the statuses, or an AssertionError with the last ones."""
    end = time.monotonic() + timeout
    while True:
        got = read()
        if got and ok(got):
            return got
        if time.monotonic() > end:
            raise AssertionError(f"diagnostics never showed the expected values: {got[-2:]}")
        time.sleep(0.2)
