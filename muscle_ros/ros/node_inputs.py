"""The node's input topics beyond the Float64 ones: which channel a contract input feeds, and
the /joint_states callback of joint-space muscles (angle -> x_0(q) through the core)."""

from __future__ import annotations

import functools
import time
from typing import Any

from geometry_msgs.msg import PointStamped
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from .contract import INPUT_TOPICS, JOINT_STATES, STAMPED_SUFFIX
from .core import Channel, Verdict
from .errors import ContractError

__all__ = ["JOINT_STATES", "input_kind", "joint_state_callback"]


def input_kind(name: str, cls: type) -> tuple[Channel, bool]:
    """(channel, stamped) of a contract input topic: a Float64 ``<input>`` or a PointStamped
    ``<input>_stamped`` (header.stamp = the time the command is for) feeding the channel ``<input>``.
    Anything else: ContractError naming the topic."""
    if cls is PointStamped and name.endswith(STAMPED_SUFFIX):
        return Channel.of_topic(name.removesuffix(STAMPED_SUFFIX)), True
    if cls is Float64 and name in INPUT_TOPICS:
        return Channel.of_topic(name), False
    raise ContractError(f"msgs_spec input {name!r} ({cls.__module__}.{cls.__name__}): the node has no code to "
                        f"take it (std_msgs/msg/Float64 inputs {', '.join(INPUT_TOPICS)}, geometry_msgs/msg/"
                        f"PointStamped <input>{STAMPED_SUFFIX}, or sensor_msgs/msg/JointState {JOINT_STATES})")


def joint_state_callback(node: Any, topic: str) -> Any:
    """/joint_states: the muscle's joint angle -> x_0(q) (stamps as for stamped inputs)."""
    core = node.core
    log = node.get_logger()
    joint = core.joint
    assert joint is not None
    name = joint.joint
    cache: list[Any] = [None, -1]          # the last name list seen and the joint's index in it

    malformed = functools.partial(core.malformed, Channel.INSERTION_DISPLACEMENT)

    def callback(data: bytes, recv_ns: int, seq: int | None) -> None:
        now = time.monotonic_ns()
        msg = node._receive(topic, data, JointState, malformed)
        if msg is None:
            return
        names = msg.name
        if names != cache[0]:
            cache[0] = list(names)
            cache[1] = cache[0].index(name) if name in cache[0] else -1
        i = cache[1]
        if i < 0 or i >= len(msg.position):
            core.joint_missing()
            log.warning(f"{topic}: no position for joint {name!r} (names {list(names)}); "
                        "holding the last valid angle", throttle_duration_sec=1.0)
            return
        q = float(msg.position[i])
        st = msg.header.stamp
        stamp = st.sec * 1_000_000_000 + st.nanosec
        off = node.stamp_gate.offset(stamp, recv_ns)      # a stamp from another clock: refused
        if off is not None:
            core.stamp_skewed(Channel.INSERTION_DISPLACEMENT)
            node._stamp_skewed(topic, off, stamp)
            return
        t_ns = stamp or recv_ns                           # an unset stamp: receive time
        verdict = core.offer_angle(q, now, t_ns)
        if verdict is not Verdict.ACCEPTED:
            log.warning(f"{topic}: {name} = {q!r} rejected ({verdict.value}); holding the last valid angle",
                        throttle_duration_sec=1.0)

    return callback
