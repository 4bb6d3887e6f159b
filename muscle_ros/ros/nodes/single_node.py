"""The real-time muscle node (its topics: docs/contract.md, msgs_spec/topics.yaml).

The Node subclass only declares parameters, publishers, subscriptions, timers
and the reset service, and calls the pure ``MuscleCore.step()`` once per tick.
Ticks are timed by ``muscle_ros.ros.runtime.loop`` (a dedicated thread sleeping to
absolute deadlines by default, which also takes the input messages at the start
of each tick; rclpy timers and subscription callbacks when ``use_sim_time`` is
set or ``loop`` asks for them).  ``MUSCLE_ROS_POLL_INPUTS=0`` in the environment
hands the inputs back to the executor (for comparisons only).
"""

from __future__ import annotations

import functools
import os
import sys
import time
from typing import Any, Callable, ClassVar, Sequence

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, WrenchStamped
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

from ...recording.node_record import NodeRecord
from ..engine.buffers import float_view
from ..contract import (
    APPLIED_INPUT,
    APPLIED_NAMES,
    DIAGNOSTICS,
    EMG,
    JOINT_STATES,
    Contract,
    load_contract,
    message_class,
    require_outputs,
)
from .fast_cdr import FLOAT64, POINT_STAMPED
from .emg_topics import emg_callback, emg_values, single_emg
from .lengths_topics import lengths_message, single_lengths
from .node_inputs import input_kind
from .group_joint_topics import joint_states_callback
from ..engine.timed import Dejitter
from ..engine.channels import Channel, Verdict
from ..engine.core import MuscleCore
from .command_watch import diagnostic_values, watch_commands
from .diagnostics import HealthInputs, assess, build_status, loop_figures
from ..errors import ContractError, ParameterError
from ..runtime.loop import runs_in_thread
from ..runtime.polled import PolledGroup
from .preserialized import PreSerialized, TickOutputs
from ..engine.params import DEFAULTS, RUNTIME_SETTABLE, NodeParams, TopicScope, build_chain, parse_params
from ..bag.record_meta import node_record
from ..bag.record_sink import RecordSink
from ...shutdown import StopRequest
from ..runtime.runner import run_node
from ..engine.signal_params import wrong_dynamics_text
from .ticking import TickingNode

_mono = time.monotonic_ns

__all__ = ["MuscleNode", "main"]



class MuscleNode(TickingNode, Node):
    """One muscle: inputs -> zero-order hold -> one model step per tick -> outputs."""

    configure_at_init: ClassVar[bool] = True     # a managed node (managed.py) configures on request

    def __init__(self, node_name: str = "muscle", *, contract: Contract | None = None,
                 on_loop_fail: Callable[[], None] | None = None, **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        try:
            self.contract = contract or load_contract()
            self.on_loop_fail = on_loop_fail         # how a failed tick stops the process (None: context shutdown)
            self.configured = False
            dyn = ParameterDescriptor(dynamic_typing=True)
            for name, value in DEFAULTS.as_ros().items():
                self.declare_parameter(name, value, dyn)
            self._check_given_parameters(DEFAULTS.as_ros())       # UnknownParameter -> exit 2
            if self.configure_at_init:
                self.configure()
        except BaseException:
            self._abandon_start()
            raise

    def configure(self) -> None:
        """Parse the parameters, build the model, create the topics, service and timers, open
        the bag.  Raises ParameterError / RecordingUnavailable."""
        raw = {name: self.get_parameter(name).value for name in DEFAULTS.as_ros()}
        # rclpy keeps the --ros-args/params-file values apart from the declared defaults
        drive_given = "drive" in self._parameter_overrides
        self.params: NodeParams = parse_params(raw, drive_given=drive_given)   # ParameterError -> exit 2
        p = self.params
        if p.joint and not drive_given:
            self.get_logger().info(f"joint {p.joint!r}: displacement drive (x_0 follows {JOINT_STATES})")
        self.chain = build_chain(p)                             # ParameterError (form)
        self.core = MuscleCore(p, self.chain, self.get_name())             # a one-muscle GroupCore
        self.engine = self.core.group
        self.lengths = single_lengths(self.chain, self.core.batch)    # None: a chain without geometry
        if self.lengths is None:
            self.get_logger().info(f"{self.chain.name} has no geometry metadata: no lengths output")
        self.contract = self.contract.for_node(joint_space=self.core.joint is not None,
                                               geometry=self.lengths is not None)
        self.sim_time = bool(self.get_parameter("use_sim_time").value)
        self.frame_id = p.frame_id or self.get_name()
        self.recording_error_logged = False

        # -- the messages published every tick, keyed by their msgs_spec topic --------------
        tick_msgs = self._build_messages()
        require_outputs(self.contract, {n: type(m) for n, m in tick_msgs.items()},
                        {DIAGNOSTICS: DiagnosticArray}, "muscle node")              # ContractError

        # -- publishers and subscriptions, from msgs_spec ---------------------------
        private = p.topic_scope is TopicScope.PRIVATE
        self.pubs: dict[str, Any] = {}
        for t in self.contract.outputs():
            self.pubs[t.name] = self.create_publisher(message_class(t.type), t.ros_name(private), t.qos.to_rclpy())
        self.outputs = self._outputs(tick_msgs)
        self.subs = []
        # With the loop thread the inputs are taken by the loop itself at the start of each tick
        # (the executor never waits on them): no executor wake-up and Python wait-set rebuild
        # per input message, no GIL contention with the tick, and an input that has arrived
        # is used by the very next tick.
        self._polled = runs_in_thread(p, self.sim_time) and os.environ.get("MUSCLE_ROS_POLL_INPUTS", "1") != "0"
        group = PolledGroup() if self._polled else None
        self._takers: list[tuple[Any, Any, Any]] = []
        self._sub_types: list[str] = []
        self.dejitters = {c: Dejitter() for c in Channel}
        self.emg = single_emg(self)
        for t in self.contract.inputs():
            cls = message_class(t.type)
            if t.name == JOINT_STATES:
                cb = joint_states_callback(self, t.name, self.core.group)
            elif t.name == EMG:                          # raw EMG blocks -> envelope -> excitation
                cb = emg_callback(self, t.name, self.emg, group=False)
            else:
                channel, stamped = input_kind(t.name, cls)
                cb = self._input_callback(channel, t.name, stamped)
            sub = self.create_subscription(cls, t.ros_name(private), self._executor_callback(cb),
                                           t.qos.to_rclpy(), raw=True, callback_group=group)
            self.subs.append(sub)
            self._sub_types.append(t.type)
            self._takers.append((sub.handle.take_message, cls, cb))
        srv = self.contract.services[0]
        self.reset_srv = self.create_service(message_class(srv.type), srv.name, self._on_reset)

        # -- recording ----------------------------------------------------------------
        self.recorder: RecordSink | None = None
        if p.record:
            resolved = {t.name: self.resolve_topic_name(t.ros_name(private))
                        for t in self.contract.topics}
            self.recorder = RecordSink(p.record, self.contract, resolved, self._metadata(), node=self,
                                       max_duration_s=p.record_max_duration_s, max_size_mb=p.record_max_size_mb)

        # -- who may command (command_publishers; empty: anyone) -----------------------------
        self.command_watch = watch_commands(self, p.command_publishers, [
            (t.name, sub, t.type) for t, sub in zip(self.contract.inputs(), self.subs, strict=True)], private)
        self._command_gate = self.command_watch.gate if self.command_watch is not None else None

        # -- loop and diagnostics ------------------------------------------------------
        self._diag_last = {"overruns": 0, "skipped": 0, "rejected": 0, "faults": 0, "ticks": 0}
        self._setup_loop(p)
        self.get_logger().info(
            f"muscle {self.get_fully_qualified_name()}: form {self.chain.name} (n={self.chain.n}), "
            f"solver {p.solver.value}, drive {p.drive.value}, {p.rate_hz:g} Hz, loop {self.loop.kind.value}"
            + (f", recording to {p.record}" if p.record else ""))

    def _build_messages(self) -> dict[str, Any]:
        """The per-tick messages keyed by the msgs_spec output each is published on (for the
        contract check); ``_tick_fields`` gives per message its float64 fields that change per tick,
        each with the array its numbers are copied from.  ``_outputs`` serializes them once."""
        if self.contract.topic(APPLIED_INPUT).joint_names != APPLIED_NAMES:
            raise ContractError(f"msgs_spec {APPLIED_INPUT}.joint_names "
                                f"{list(self.contract.topic(APPLIED_INPUT).joint_names)}: the node writes "
                                f"{list(APPLIED_NAMES)}")
        n = self.chain.n
        points, applied = JointState(), JointState()
        points.name = [f"x{j}" for j in range(n)]
        points.position = points.velocity = points.effort = [0.0] * n
        applied.name = list(APPLIED_NAMES)
        applied.position = [0.0] * len(APPLIED_NAMES)
        msgs: dict[str, Any] = {"contractile_force": WrenchStamped(), "origin_force": WrenchStamped(),
                                "surface_points": points, APPLIED_INPUT: applied}
        # the core's outputs (x, v, element force of the surface points, P_kurcz, F_origin, the
        # applied inputs) are overwritten in place each step: every field is copied from one of them
        core = self.core
        pv = ("position", "velocity", "effort")
        fields: dict[str, tuple[tuple[str, Any], ...]] = {
            "contractile_force": (("wrench.force.x", core.p_kurcz),),
            "origin_force": (("wrench.force.x", core.f_origin),),
            "surface_points": tuple(zip(pv, (core.x, core.v, core.f), strict=True)),
            APPLIED_INPUT: (("position", core.applied),)}
        if self.core.joint is not None:              # joint space: the muscle's moment on its joint
            jm = JointState()
            jm.name = [self.core.joint.joint]
            jm.position, jm.effort = [0.0], [0.0]
            msgs["joint_torques"] = jm
            self._joint_values = np.zeros(2)         # [q, torque], written by the tick
            fields["joint_torques"] = (("position", self._joint_values[0:1]), ("effort", self._joint_values[1:2]))
        if self.lengths is not None:                 # the parts' lengths (model.lengths)
            msgs["lengths"] = lengths_message(self.lengths)
            fields["lengths"] = tuple((f, getattr(self.lengths, f)) for f in pv)
        for msg in msgs.values():
            msg.header.frame_id = self.frame_id
        self._tick_fields = fields
        return msgs

    def _outputs(self, msgs: dict[str, Any]) -> TickOutputs:
        """Each tick message serialized once (preserialized.py) with its publisher and bag topic."""
        outputs, copies = [], []
        for name, msg in msgs.items():
            ps = PreSerialized(msg, [f for f, _src in self._tick_fields[name]])
            outputs.append((self.pubs[name], ps, name))
            copies += [(ps.views[f], float_view(src)) for f, src in self._tick_fields[name]]
        return TickOutputs(outputs, copies)

    # -- inputs -----------------------------------------------------------------------
    def _input_callback(self, channel: Channel, topic: str, stamped: bool) -> Any:
        core = self.core
        log = self.get_logger()
        dejitter = self.dejitters[channel] if self.params.dejitter and not stamped else None
        cls, decoder = (PointStamped, POINT_STAMPED) if stamped else (Float64, FLOAT64)

        malformed = functools.partial(core.malformed, channel)
        mode_logged: list[bool] = []

        def callback(data: bytes, recv_ns: int, seq: int | None) -> None:
            now = time.monotonic_ns()
            got = self._receive(topic, data, cls, malformed, decoder)
            if got is None:
                return
            if stamped:
                value, stamp = got
                off = self.stamp_gate.offset(stamp, recv_ns)       # a stamp from another clock: refused
                if off is not None:
                    core.stamp_skewed(channel)
                    self._stamp_skewed(topic, off, stamp)
                    return
                t_ns = stamp or recv_ns                              # an unset stamp: receive time
            else:
                value = got
                t_ns = dejitter.place(recv_ns, seq) if dejitter is not None else recv_ns
            verdict = core.offer(channel, value, now, t_ns)
            if verdict is Verdict.ACCEPTED:
                return
            if verdict is Verdict.REJECTED_MODE:
                if not mode_logged:                  # said once; every one is counted (<topic>.rejected)
                    mode_logged.append(True)
                    log.warning(wrong_dynamics_text(topic, self.params))
            elif verdict is Verdict.CLAMPED:
                log.warning(f"{topic}: {value!r} outside [0, 1], clamped", throttle_duration_sec=1.0)
            else:
                log.warning(f"{topic}: {value!r} rejected ({verdict.value}); holding the last valid value",
                            throttle_duration_sec=1.0)

        return callback

    # -- the tick -------------------------------------------------------------------------
    def _tick(self, stamp_ns: int) -> None:
        """Step once and publish every output with ``stamp_ns`` (ROS time)."""
        t0 = _mono()
        if self._polled:
            self._take_inputs()
        t1 = _mono()
        core = self.core
        core.step(stamp_ns)
        recorder = self.recorder                   # one reading for the plan and the write
        self.outputs.plan(recorder is not None)
        if self.lengths is not None and self.outputs.wants("lengths"):
            self.lengths.update()                  # only for a tick that sends or records them
        if core.joint is not None:
            jv = self._joint_values
            jv[0] = core.q
            jv[1] = core.torque
        t2 = _mono()
        self.outputs.write(stamp_ns, recorder)
        self.loop.stats.phase(t1 - t0, t2 - t1, _mono() - t2)

    # -- services and parameters --------------------------------------------------------
    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        now = self.get_clock().now().nanoseconds
        self.core.request_reset(now)
        self._event("reset", "reset to rest", now, {})
        response.success = True
        response.message = ("muscle returned to rest at the tick input_delay after this call, in order with the "
                            "commands (state zero, model time 0)")
        self.get_logger().info("reset requested")
        return response

    def _on_set_parameters(self, params: Sequence[Any]) -> SetParametersResult:
        updates = {}
        for prm in params:
            if prm.name == "use_sim_time":
                return SetParametersResult(successful=False, reason="use_sim_time is fixed at start-up")
            if prm.name not in RUNTIME_SETTABLE:
                return SetParametersResult(
                    successful=False,
                    reason=f"parameter '{prm.name}' is read-only at run time (settable: "
                           f"{', '.join(sorted(RUNTIME_SETTABLE))}); restart the node to change it")
            updates[prm.name] = prm.value
        try:
            new = parse_params(updates, self.params)
        except ParameterError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        now = self.get_clock().now().nanoseconds          # on the timeline: applied at now + input_delay
        self.core.group.request_params(0, self.params, new, now)
        if new.drive is not self.params.drive:
            self.get_logger().info(f"drive -> {new.drive.value} (state carries over)")
        changes = {prm.name: prm.value for prm in params}
        self._event("parameters", ", ".join(f"{k} -> {v}" for k, v in changes.items()), now, changes, tuple(params))
        self.params = new
        return SetParametersResult(successful=True)

    # -- diagnostics ------------------------------------------------------------------------
    def _publish_diagnostics(self) -> None:
        if not self.context.ok():       # embedded under rclpy's own signal handlers: shutting down
            return
        core, loop = self.core, self.loop
        w = loop.stats.window()
        last = self._diag_last
        now = {"overruns": loop.stats.overruns, "skipped": loop.scheduler.skipped,
               "rejected": core.total_rejected(), "faults": core.model_faults, "ticks": loop.stats.count}
        delta = {k: now[k] - last[k] for k in now}
        self._diag_last = now
        clock_problem = self._loop_window(delta["ticks"], delta["skipped"], delta["overruns"])
        stale = tuple(JOINT_STATES if core.joint is not None and c is Channel.INSERTION_DISPLACEMENT else c.topic
                      for c in core.stale_channels(time.monotonic_ns(), self.params.stale_timeout_s))
        wrong = self._wrong_type_publishers()
        rec_err = self.recorder.error if self.recorder else ""
        if rec_err and not self.recording_error_logged:
            self.recording_error_logged = True
            self.get_logger().error(f"recording to {self.params.record} failed: {rec_err}; "
                                    "publishing continues, the bag ends here")
        strangers, command = diagnostic_values(self.command_watch)
        health = assess(HealthInputs(self.params.rate_hz, w, delta["overruns"], delta["skipped"],
                                     delta["rejected"], stale, wrong, rec_err, delta["faults"], clock_problem,
                                     strangers))
        values: dict[str, object] = {
            **loop_figures(self.params.rate_hz, w, loop),
            **self._clock_values(),
            "rejected_inputs": core.total_rejected(),
            "clamped_inputs": core.total_clamped(),
            "stale_inputs": len(stale),
            "stale_topics": ",".join(stale),
            "wrong_type_publishers": wrong,
            "model_faults": core.model_faults,
            "resets": core.resets,
            "model_time_s": core.time,
            "solver": self.params.solver.value,
            "form": self.chain.name,
            "drive": core.drive.value,
            "activation_dynamics": self.params.activation_dynamics.value,
            "loop": loop.kind.value,
            "realtime_priority": loop.realtime_priority,
            "realtime_dropped": loop.demoted_count,
            "cpu_dma_latency_us": loop.cpu_latency_us,
            "record": self.params.record,
            "recording_error": rec_err,
            **command,
        }
        values["input_delay_s"] = self.params.input_delay_s()
        if core.joint is not None:
            values["joint"] = core.joint.joint
            values["joint_states.missing_joint"] = core.missing_joint
            values["joint_states.late"] = core.angle_timing().late
            values["joint_states.skewed"] = core.skewed[Channel.INSERTION_DISPLACEMENT.value]
            values["joint_angle_rad"] = core.q
            values["joint_torque_nm"] = core.torque
        values["late_inputs"] = core.total_late()
        values.update(emg_values(self.emg))
        for c in Channel:
            cnt = core.counters(c)
            tim = core.timing(c)
            values[f"{c.topic}.received"] = cnt.received
            values[f"{c.topic}.rejected"] = cnt.rejected
            values[f"{c.topic}.skewed"] = cnt.rejected_skewed
            values[f"{c.topic}.late"] = tim.late
            values[f"{c.topic}.underruns"] = tim.underruns
            values[f"{c.topic}.applied_limited"] = core.applied_limited[c.value]
            values[f"{c.topic}.hold"] = self.params.hold_of(c.topic).value
            dj = self.dejitters[c].state()
            values[f"{c.topic}.sender_period_ms"] = dj.period_ns / 1e6
            values[f"{c.topic}.arrival_jitter_us"] = dj.noise_ns / 1e3
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        arr.status = [build_status(f"{self.get_fully_qualified_name()}: muscle", self.chain.name, health, values)]
        self._publish_diagnostics_array(DIAGNOSTICS, self.pubs[DIAGNOSTICS], arr)

    def _diagnostics_out(self) -> tuple[str, Any]:
        """The msgs_spec diagnostics topic and its publisher (events go there too)."""
        return DIAGNOSTICS, self.pubs[DIAGNOSTICS]

    def _metadata(self) -> NodeRecord:
        return node_record(self.get_fully_qualified_name(), self.params, self.chain,
                           self.core.description, self.contract.version)


def _managed(on_loop_fail: Callable[[], None]) -> MuscleNode:
    return managed_node_class()(on_loop_fail=on_loop_fail)


@functools.cache
def managed_node_class() -> type[MuscleNode]:
    """MuscleNode as a lifecycle node (``--managed``), built on first use."""
    from .managed import managed                 # rclpy.lifecycle only when asked for

    return managed(MuscleNode)


def main(args: Sequence[str] | None = None, stop: StopRequest | None = None) -> int:
    """Run a muscle node (``--managed``: as a lifecycle node) until SIGINT/SIGTERM; the exit code."""
    return run_node(lambda fail: MuscleNode(on_loop_fail=fail), _managed, args, "node", stop)


if __name__ == "__main__":
    sys.exit(main())
