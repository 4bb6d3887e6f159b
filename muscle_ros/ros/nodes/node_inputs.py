"""Which model input a single-node contract topic feeds (Float64 ``<input>`` or PointStamped
``<input>_stamped``); /joint_states goes through the group's callback (group_joint_topics)."""

from __future__ import annotations

from geometry_msgs.msg import PointStamped
from std_msgs.msg import Float64

from ..contract import INPUT_TOPICS, JOINT_STATES, STAMPED_SUFFIX
from ..engine.channels import Channel
from ..errors import ContractError

__all__ = ["input_kind"]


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
