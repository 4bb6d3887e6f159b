"""The group node's joint-space topics: the ``/joint_states`` callback and the preserialized
``joint_torques`` (name = joints, position = q, effort = Σ τ) and ``muscles/moment``
(name = joint-space muscles, position = r(q), effort = τ) outputs (msgs_spec ``group:``,
``when: joint_space``)."""

from __future__ import annotations

import time
from typing import Any

from sensor_msgs.msg import JointState

from ..engine.buffers import float_view
from ..engine.channels import Channel, Verdict
from ..engine.group_core import GroupCore
from ..engine.group_joints import GroupJoints
from .preserialized import PreSerialized

__all__ = ["joint_outputs", "joint_states_callback"]


def joint_outputs(jn: GroupJoints, frame_id: str) -> tuple[dict[str, PreSerialized], tuple[Any, ...]]:
    """(role of the msgs_spec output -> serialized message, (destination, source) copies) of the two topics."""
    torques, moment = JointState(), JointState()
    for msg in (torques, moment):
        msg.header.frame_id = frame_id
    torques.name = list(jn.joints)
    torques.position, torques.effort = [0.0] * jn.nj, [0.0] * jn.nj
    moment.name = list(jn.muscles)
    moment.position, moment.effort = [0.0] * jn.k, [0.0] * jn.k
    ser = (PreSerialized(torques, ("position", "effort")), PreSerialized(moment, ("position", "effort")))
    mv = float_view
    copies = ((ser[0].views["position"], mv(jn.q_joint)), (ser[0].views["effort"], mv(jn.torque)),
              (ser[1].views["position"], mv(jn.r)), (ser[1].views["effort"], mv(jn.tau)))
    return {"joint_torques": ser[0], "moment": ser[1]}, copies


def joint_states_callback(node: Any, topic: str, core: GroupCore | None = None) -> Any:
    """/joint_states -> ``GroupCore.offer_joint_state`` (the header stamp is the angles' time; an unset
    stamp: the receive time), for the group node and the single node alike (``core``: the node's
    GroupCore when ``node.core`` is not one)."""
    if core is None:
        core = node.core
    assert core is not None and core.joints is not None
    log = node.get_logger()
    muscles = core.joints.index

    def malformed() -> None:
        for i in muscles:
            core.malformed(Channel.INSERTION_DISPLACEMENT, int(i))

    def callback(data: bytes, recv_ns: int, _seq: int | None) -> None:
        now = time.monotonic_ns()
        msg = node._receive(topic, data, JointState, malformed)
        if msg is None:
            return
        st = msg.header.stamp
        stamp = st.sec * 1_000_000_000 + st.nanosec
        off = node.stamp_gate.offset(stamp, recv_ns)      # a stamp from another clock: refused
        if off is not None:
            core.joint_state_skewed()
            node._stamp_skewed(topic, off, stamp)
            return
        verdict = core.offer_joint_state(msg.name, msg.position, now, stamp or recv_ns)   # unset stamp: receive time
        if verdict is not Verdict.ACCEPTED:
            log.warning(f"{core.last_problem} ({verdict.value})", throttle_duration_sec=1.0)

    return callback
