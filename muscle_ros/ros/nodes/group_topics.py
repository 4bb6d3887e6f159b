"""``per_muscle_topics: true``: the single-muscle contract of each group muscle under ``<muscle>/``.

For controllers written against the single node: every muscle publishes
contractile_force, origin_force, surface_points and applied_input exactly as a
single node would, and takes its Float64 inputs and ``*_stamped`` inputs on the single node's timeline (a stamped
sample at its stamp + input_delay, an unstamped one at its receive time on the sender's estimated
grid + input_delay; the other muscles' commanded paths are left as they were).  This is the one place the group
loops over muscles per tick (one publish per muscle and topic is unavoidable);
the aggregated topics need none of it.  Inputs arrive in executor callbacks and
are queued for the tick (the loop thread applies them), so they cost nothing
while no message arrives.
"""

from __future__ import annotations

import collections
import time

import numpy as np
from collections.abc import Sequence
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, WrenchStamped
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray

from ..engine.buffers import float_view
from ..contract import (
    APPLIED_INPUT,
    APPLIED_NAMES,
    DIAGNOSTICS,
    EMG,
    Contract,
    message_class,
    require_outputs,
)
from ..engine.channels import Channel
from .emg_input import EmgInput
from ..errors import ContractError
from ..engine.group_core import GroupCore
from .node_inputs import input_kind
from ..engine.timed import Dejitter

__all__ = ["SKEWED", "PerMuscleTopics"]

#: queued per-muscle inputs: (Channel, muscle index, value | None (undecodable) | SKEWED, monotonic ns,
#: the sample's time on the tick clock or None)
SKEWED = "skewed"


class PerMuscleTopics:
    def __init__(self, node: Any, contract: Contract, core: GroupCore, names: Sequence[str], private: bool,
                 queue: collections.deque[Any]) -> None:
        b = core.batch
        self._pk = float_view(b.p_kurcz)
        self._fo = float_view(b.f_origin)
        self.subs = []
        self.inputs: list[tuple[str, Any, str]] = []     # (gate key <muscle>/<input>, subscription, type)
        items = []
        # the single node's Float64 and stamped inputs (input_kind checks their types; /joint_states
        # is the group's)
        lengths = getattr(node, "lengths", None)      # the group's PartLengths (muscles with geometry) or None
        single = contract.for_node(geometry=lengths is not None)
        # <muscle>/emg: that muscle's raw EMG through an EMG chain of its own (drained by the tick, drain_emg)
        inputs = tuple((t, *input_kind(t.name, message_class(t.type))) for t in single.inputs() if t.name != EMG)
        emg_topic = next((t for t in single.inputs() if t.name == EMG), None)
        self._core = core
        self._emg_queue: collections.deque[tuple[int, bytes, int, int]] = collections.deque()
        self._emg: list[EmgInput] = []
        g = node.gparams
        clock = node.get_clock()
        handled = {"contractile_force": WrenchStamped, "origin_force": WrenchStamped, "surface_points": JointState,
                   APPLIED_INPUT: JointState}
        if lengths is not None:
            handled["lengths"] = JointState
        require_outputs(single, handled, {DIAGNOSTICS: DiagnosticArray},          # /diagnostics: the group's
                        "group node's per-muscle topics")
        if single.topic(APPLIED_INPUT).joint_names != APPLIED_NAMES:
            raise ContractError(f"msgs_spec {APPLIED_INPUT}.joint_names: the group node writes {list(APPLIED_NAMES)}")
        outputs = tuple(single.topic(o) for o in handled if o != "lengths")
        with_lengths = {} if lengths is None else {m: k for k, m in enumerate(lengths.muscles)}
        sx, sv, sf = float_view(b.surface_x), float_view(b.surface_v), float_view(b.surface_f)
        for i, name in enumerate(names):
            base = f"~/{name}" if private else name
            pubs = [node.create_publisher(handled[t.name], f"{base}/{t.name}", t.qos.to_rclpy()) for t in outputs]
            wk, wo, pts, ap = WrenchStamped(), WrenchStamped(), JointState(), JointState()
            for msg in (wk, wo, pts, ap):
                msg.header.frame_id = name
                msg.header.stamp = node._stamp          # the group's stamp object, set once per tick
            lo, hi = int(b.offsets[i]), int(b.offsets[i + 1])
            pts.name = [f"x{j}" for j in range(hi - lo)]
            pts.position, pts.velocity, pts.effort = [0.0] * (hi - lo), [0.0] * (hi - lo), [0.0] * (hi - lo)
            ap.name = list(APPLIED_NAMES)
            ap.position = [0.0] * len(APPLIED_NAMES)
            copies: tuple[tuple[Any, Any], ...]
            copies = ((memoryview(pts.position), sx[lo:hi]), (memoryview(pts.velocity), sv[lo:hi]),
                      (memoryview(pts.effort), sf[lo:hi]), (memoryview(ap.position), memoryview(core.applied[i])))
            publish = tuple(zip(pubs, (wk, wo, pts, ap), strict=True))
            if i in with_lengths:                 # this muscle's three parts of the group's lengths
                lt = single.topic("lengths")
                lm = JointState()
                lm.header.frame_id, lm.header.stamp = name, node._stamp
                lm.name = ["musculotendon", "belly", "tendon"]
                lm.position, lm.velocity, lm.effort = [0.0] * 3, [0.0] * 3, [0.0] * 3
                k = 3 * with_lengths[i]
                copies += tuple((memoryview(getattr(lm, f)), float_view(getattr(lengths, f))[k:k + 3])
                                for f in ("position", "velocity", "effort"))
                publish += ((node.create_publisher(JointState, f"{base}/{lt.name}", lt.qos.to_rclpy()), lm),)
            items.append((wk.wrench.force, wo.wrench.force, copies, publish))
            if emg_topic is not None:
                mp = g.muscles[i].params
                self._emg.append(EmgInput(g.node.emg_filter(), [mp.emg_max], [mp.takes_emg], g.node.emg_delay_s))
                self.subs.append(node.create_subscription(Float64MultiArray, f"{base}/{emg_topic.name}",
                                                          self._emg_callback(i, clock), emg_topic.qos.to_rclpy(),
                                                          raw=True))
            for t, channel, stamped in inputs:
                cls = PointStamped if stamped else Float64
                key = f"{name}/{t.name}"
                self.subs.append(node.create_subscription(cls, f"{base}/{t.name}",
                                                          self._callback(queue, channel, i, stamped, node, key),
                                                          t.qos.to_rclpy(), raw=True))
                self.inputs.append((key, self.subs[-1], t.type))
        self._items = tuple(items)

    @staticmethod
    def _callback(queue: collections.deque[Any], channel: Channel, i: int, stamped: bool = False,
                  node: Any = None, key: str = "") -> Any:
        """Executor thread: decode, date (a stamped input: its header stamp, checked against the
        clock like the single node's; else its receive time on the sender's estimated grid) and
        queue for the tick."""
        dejitter = Dejitter() if node is not None and node.params.dejitter and not stamped else None
        clock = node.get_clock() if node is not None else None

        def cb(data: bytes) -> None:
            gate = getattr(node, "_command_gate", None)       # command_publishers: a stranger on the topic
            if gate is not None and not gate(key):
                return
            now = time.monotonic_ns()
            recv_ns = clock.now().nanoseconds if clock is not None else None
            t_ns = recv_ns
            try:
                if stamped:
                    msg = deserialize_message(data, PointStamped)
                    value: float | None = msg.point.x
                    stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
                    if recv_ns is not None:
                        off = node.stamp_gate.offset(stamp, recv_ns)     # a stamp from another clock: refused
                        if off is not None:
                            node._stamp_skewed(key, off, stamp)
                            queue.append((channel, i, SKEWED, now, None))
                            return
                        t_ns = stamp or recv_ns                            # an unset stamp: receive time
                else:
                    value = deserialize_message(data, Float64).data
                    if dejitter is not None and recv_ns is not None:
                        t_ns = dejitter.place(recv_ns)
            except Exception:  # noqa: BLE001 - undecodable bytes are a rejected input
                value = None
            queue.append((channel, i, value, now, t_ns))

        return cb

    def _emg_callback(self, i: int, clock: Any) -> Any:
        queue = self._emg_queue

        def cb(data: bytes) -> None:                # executor thread: queued, the tick applies it
            queue.append((i, data, clock.now().nanoseconds, time.monotonic_ns()))

        return cb

    def drain_emg(self) -> None:
        """The tick thread: every queued <muscle>/emg block through that muscle's chain into the core
        (executor callbacks carry no sequence numbers: a lost block is not detected here)."""
        q, core = self._emg_queue, self._core
        while q:
            i, data, t_ns, now = q.popleft()
            emg = self._emg[i]
            try:
                msg = deserialize_message(data, Float64MultiArray)
            except Exception:  # noqa: BLE001 - undecodable bytes are a rejected block
                emg.blocks += 1
                emg.rejected_blocks += 1
                continue
            block = emg.offer(np.frombuffer(msg.data, dtype=np.float64), t_ns, None)
            if not block.accepted.any():
                continue
            values = np.zeros((core.m, block.excitation.shape[1]))
            values[i] = block.excitation[0]
            mask = np.zeros(core.m, dtype=bool)
            mask[i] = True
            core.offer_series(Channel.EXCITATION, block.times_ns, values, mask, now)

    def publish(self, _stamp: Any) -> None:
        """Copy muscle i's outputs into its messages and publish them (the stamp is shared)."""
        pk, fo = self._pk, self._fo
        for i, (fk, fog, copies, publish) in enumerate(self._items):
            fk.x = pk[i]
            fog.x = fo[i]
            for dst, src in copies:
                dst[:] = src
            for pub, msg in publish:
                pub.publish(msg)
