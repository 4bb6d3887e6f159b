"""The muscle group node: m muscles in one process, one fixed-rate loop, one batch step per tick.

The Node subclass only declares parameters, publishers, subscriptions, timers and
the reset service, and calls the pure ``GroupCore.step()`` once per tick.
Topics come from the ``group:`` section of msgs_spec/topics.yaml; with
``per_muscle_topics: true`` the single-muscle contract is also served under
``<muscle>/``.  Ticks are timed by ``muscle_ros.ros.runtime.loop`` exactly as in the single
node (the loop thread takes the array inputs itself at the start of each tick).
"""

from __future__ import annotations

import collections
import functools
from dataclasses import replace
import os
import sys
import time
from collections.abc import Sequence
from typing import Any, Callable, ClassVar

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from ...model import ConfigError
from ...recording.node_record import GroupRecord
from ..engine.buffers import float_view
from ..contract import (
    APPLIED_INPUT,
    APPLIED_NAMES,
    EMG,
    JOINT_STATES,
    Contract,
    Direction,
    load_contract,
    load_group_contract,
    message_class,
    require_outputs,
    role,
)
from ..engine.channels import Channel, Verdict
from ..errors import ContractError, ParameterError
from .command_watch import watch_commands
from .emg_topics import emg_callback, group_emg
from ..engine.group_core import GroupCore
from .diag_cdr import diagnostic_array_cdr_steps
from .group_diag import group_statuses_steps
from .group_joint_topics import joint_outputs, joint_states_callback
from ..engine.group_params import (
    PER_MUSCLE_KEYS,
    GroupParams,
    build_chains,
    group_defaults,
    muscles_without_section,
    parse_group,
)
from ..engine.param_hints import PARAMS_FILES, muscle_defaults_note, params_file_note
from ..bag.record_meta import group_record
from .group_topics import SKEWED, PerMuscleTopics
from .lengths_topics import any_lengths, group_lengths
from ..runtime.loop import runs_in_thread
from ..engine.params import RUNTIME_SETTABLE, NodeParams, TopicScope, parse_params
from ..runtime.background import Steps
from ..runtime.polled import PolledGroup
from .fast_cdr import FLOAT64_ARRAY
from .preserialized import PreSerialized, TickOutputs
from ..bag.record_sink import RecordSink
from ...shutdown import StopRequest
from ..runtime.runner import run_node
from ..engine.timed import Dejitter
from .ticking import TickingNode

_mono = time.monotonic_ns

__all__ = ["GROUP_RUNTIME_SETTABLE", "MuscleGroupNode", "main"]

GROUP_DIAGNOSTICS = "diagnostics"          # the role of the group's diagnostics output (timer, not per tick)
GROUP_RUNTIME_SETTABLE = RUNTIME_SETTABLE       # as <muscle>.<key>: the single node's run-time keys


class MuscleGroupNode(TickingNode, Node):
    """m muscles: array inputs -> zero-order hold -> one batch step per tick -> array outputs."""

    configure_at_init: ClassVar[bool] = True     # a managed node (managed.py) configures on request

    def __init__(self, node_name: str = "muscles", *, contract: Contract | None = None,
                 on_loop_fail: Callable[[], None] | None = None, **kwargs: Any) -> None:
        super().__init__(node_name, automatically_declare_parameters_from_overrides=True, **kwargs)
        try:
            self.contract = contract or load_group_contract()
            self.on_loop_fail = on_loop_fail         # how a failed tick stops the process (None: context shutdown)
            self.configured = False
            dyn = ParameterDescriptor(dynamic_typing=True)
            for name, value in group_defaults().items():
                if not self.has_parameter(name) and name != "muscles":     # muscles has no default
                    self.declare_parameter(name, value, dyn)
            if self.has_parameter("muscles"):     # else configure's error names the params file's sections
                self._warn_unmatched_params_file()
            if self.configure_at_init:
                self.configure()
        except BaseException:
            self._abandon_start()
            raise

    def configure(self) -> None:
        """Parse the parameters, build the batch model, create the topics, service and timers,
        open the bag.  Raises ParameterError / RecordingUnavailable."""
        dyn = ParameterDescriptor(dynamic_typing=True)
        # (rclpy's annotation says values; it returns the Parameter objects)
        raw = {name: prm.value for name, prm in self.get_parameters_by_prefix("").items()}  # type: ignore[union-attr]
        self.gparams: GroupParams = self._parse_group(raw)             # ParameterError -> exit 2
        g = self.gparams
        for s in g.muscles:                                            # every muscle's effective keys
            if s.params.joint and f"{s.name}.drive" not in raw:
                self.get_logger().info(f"{s.name}: joint {s.params.joint!r}, displacement drive "
                                       f"(x_0 follows {JOINT_STATES})")
            ros = s.params.as_ros()
            for k in PER_MUSCLE_KEYS:
                if not self.has_parameter(f"{s.name}.{k}"):
                    self.declare_parameter(f"{s.name}.{k}", ros[k], dyn)
        self.params = g.node
        p = g.node
        self.chains = build_chains(g)                                  # ParameterError (<muscle>.form)
        try:
            self.core = GroupCore(g, self.chains)
            self.engine = self.core
        except ConfigError as exc:                                     # e.g. a model the batch refuses
            raise ParameterError(exc.field, str(exc), exc.allowed or "a valid model") from None
        self.contract = self.contract.for_node(joint_space=self.core.joints is not None,
                                               geometry=any_lengths(self.chains, g.names))
        self.sim_time = bool(self.get_parameter("use_sim_time").value)
        self.frame_id = p.frame_id or self.get_name()
        self.recording_error_logged = False
        m = g.m
        names = list(g.names)

        # -- the messages published every tick, keyed by the role of their msgs_spec topic -------
        tick_msgs = self._build_messages(names)
        require_outputs(self.contract, {r: JointState for r in tick_msgs}, {GROUP_DIAGNOSTICS: DiagnosticArray},
                        "muscle group node", key=role)                              # ContractError

        # -- publishers and subscriptions, from msgs_spec (group section) ------------------
        private = p.topic_scope is TopicScope.PRIVATE
        self.pubs: dict[str, Any] = {}
        for t in self.contract.outputs():
            self.pubs[role(t)] = self.create_publisher(message_class(t.type), t.ros_name(private), t.qos.to_rclpy())
        points_topic = self.contract.by_role("surface_points", Direction.OUT).name
        self._lengths_topic = self.contract.by_role("lengths", Direction.OUT).name
        self.outputs = TickOutputs([(self.pubs[r], ps, self.contract.by_role(r, Direction.OUT).name)
                                    for r, ps in tick_msgs.items()], self._copies,
                                   {points_topic: g.surface_points_every})
        self._polled = runs_in_thread(p, self.sim_time) and os.environ.get("MUSCLE_ROS_POLL_INPUTS", "1") != "0"
        group = PolledGroup() if self._polled else None
        self.subs = []
        self._takers: list[tuple[Any, Any, Any]] = []
        self._sub_types: list[str] = []
        self.emg = group_emg(self)
        for t in self.contract.inputs():
            cls = message_class(t.type)
            if t.name == JOINT_STATES:
                if cls is not JointState:
                    raise ContractError(f"msgs_spec input {t.name}: type {t.type}, the group node takes "
                                        "sensor_msgs/msg/JointState")
                cb = joint_states_callback(self, t.name)
            elif role(t) == EMG:                         # raw EMG blocks, one channel per muscle
                cb = emg_callback(self, t.name, self.emg, group=True)
            else:
                channel = Channel.of_topic(role(t))                    # ContractError: no such input
                if cls is not Float64MultiArray:
                    raise ContractError(f"msgs_spec input {t.name}: type {t.type}, the group node takes "
                                        "std_msgs/msg/Float64MultiArray")
                cb = self._input_callback(channel, t.name)
            sub = self.create_subscription(cls, t.ros_name(private), self._executor_callback(cb), t.qos.to_rclpy(),
                                           raw=True, callback_group=group)
            self.subs.append(sub)
            self._sub_types.append(t.type)
            self._takers.append((sub.handle.take_message, cls, cb))
        srv = self.contract.services[0]
        self.reset_srv = self.create_service(message_class(srv.type), srv.name, self._on_reset)

        # -- per-muscle topics (the single-muscle contract under <muscle>/) -------------------
        self._queue: collections.deque[tuple[Channel, int, Any, int, int | None]] = collections.deque()
        self.per_muscle: PerMuscleTopics | None = None
        if g.per_muscle_topics:
            self.per_muscle = PerMuscleTopics(self, load_contract(), self.core, names, private, self._queue)

        # -- recording ------------------------------------------------------------------------
        self.recorder: RecordSink | None = None
        if p.record:
            resolved = {t.name: self.resolve_topic_name(t.ros_name(private)) for t in self.contract.topics}
            self.recorder = RecordSink(p.record, self.contract, resolved, self._metadata(), node=self,
                                       max_duration_s=p.record_max_duration_s, max_size_mb=p.record_max_size_mb)

        # -- who may command (command_publishers; empty: anyone) ------------------------------
        entries = [(t.name, sub, t.type) for t, sub in zip(self.contract.inputs(), self.subs, strict=True)]
        self.command_watch = watch_commands(self, p.command_publishers, entries + (
            self.per_muscle.inputs if self.per_muscle is not None else []), private)
        self._command_gate = self.command_watch.gate if self.command_watch is not None else None

        # -- loop and diagnostics -------------------------------------------------------------
        self._diag_last: dict[str, Any] = {}
        self._reports_skipped = 0               # diagnostics reports not started: the previous one still pending
        self._cdr_cache: dict[str, bytes] = {}   # the report's encoded strings (names, forms, ...), kept
        self._diag_name = self.contract.by_role(GROUP_DIAGNOSTICS, Direction.OUT).name
        self._setup_loop(p)
        self.get_logger().info(
            f"muscle group {self.get_fully_qualified_name()}: {m} muscles ({', '.join(names[:8])}"
            f"{' ...' if m > 8 else ''}), {int(self.core.batch.offsets[-1])} points, {p.rate_hz:g} Hz, "
            f"loop {self.loop.kind.value}"
            + (", per-muscle topics" if g.per_muscle_topics else "")
            + (f", surface points at {g.surface_points_rate_hz:g} Hz" if g.surface_points_every > 1 else "")
            + (f", recording to {p.record}" if p.record else ""))

    def _parse_group(self, raw: dict[str, Any]) -> GroupParams:
        """parse_group; a missing ``muscles`` names the params files' sections when none is for
        this node; muscles without entries of their own: one log line with the values they run on."""
        try:
            g = parse_group(raw)
        except ParameterError as exc:
            note = params_file_note(PARAMS_FILES.get(), self.get_fully_qualified_name())
            if exc.name == "muscles" and exc.value is None and note:
                raise ParameterError(exc.name, exc.value, f"{exc.allowed}; {note}") from None
            raise
        bare = muscles_without_section(raw, g.names)
        if bare:
            ros = g.node.as_ros()
            joint_keys = ("joint", "moment_arm", "joint_ref")
            shown = {k: ros[k] for k in PER_MUSCLE_KEYS if k not in joint_keys or ros["joint"]}
            self.get_logger().info(muscle_defaults_note(bare, g.m, shown))
        return g

    def _build_messages(self, names: list[str]) -> dict[str, PreSerialized]:
        """The per-tick messages, serialized once (each tick patches the stamp and the numbers in
        place, see preserialized.py), keyed by output role; and the copies that fill them."""
        applied = self.contract.by_role(APPLIED_INPUT, Direction.OUT).joint_names
        if applied != APPLIED_NAMES:
            raise ContractError(f"msgs_spec {APPLIED_INPUT}.joint_names {list(applied)}: the group node writes "
                                f"{list(APPLIED_NAMES)}")
        b = self.core.batch
        m = len(names)
        self._state, self._origin, self._points, self._applied = JointState(), JointState(), JointState(), JointState()
        self._msgs = (self._state, self._origin, self._points, self._applied)
        self._stamp = self._state.header.stamp
        for msg in self._msgs:
            msg.header.frame_id = self.frame_id
            msg.header.stamp = self._stamp
        total = int(b.offsets[-1])
        self._state.name = names
        self._origin.name = names
        self._points.name = [f"{nm}/x{j}" for nm, n in zip(names, b.n, strict=False) for j in range(int(n))]
        self._applied.name = [f"{nm}/{f}" for nm in names for f in APPLIED_NAMES]
        self._state.position, self._state.velocity, self._state.effort = [0.0] * m, [0.0] * m, [0.0] * m
        self._origin.effort = [0.0] * m
        self._points.position, self._points.velocity, self._points.effort = [0.0] * total, [0.0] * total, [0.0] * total
        self._applied.position = [0.0] * (m * len(APPLIED_NAMES))
        pv = ("position", "velocity", "effort")
        ser = (PreSerialized(self._state, pv), PreSerialized(self._origin, ("effort",)),
               PreSerialized(self._points, pv), PreSerialized(self._applied, ("position",)))
        mv = float_view
        self._copies: tuple[tuple[memoryview[float], memoryview[float]], ...]
        self._copies = ((ser[0].views["position"], mv(b.x0)), (ser[0].views["velocity"], mv(b.v0)),
                        (ser[0].views["effort"], mv(b.p_kurcz)), (ser[1].views["effort"], mv(b.f_origin)),
                        (ser[2].views["position"], mv(b.surface_x)), (ser[2].views["velocity"], mv(b.surface_v)),
                        (ser[2].views["effort"], mv(b.surface_f)),
                        (ser[3].views["position"], mv(self.core.applied.reshape(-1))))
        out = {"state": ser[0], "origin_force": ser[1], "surface_points": ser[2], APPLIED_INPUT: ser[3]}
        if self.core.joints is not None:            # joint space: joint_torques and muscles/moment
            joint_ser, joint_copies = joint_outputs(self.core.joints, self.frame_id)
            out.update(joint_ser)
            self._copies += joint_copies
        gl = group_lengths(self.chains, b, names, self.frame_id)
        self.lengths = None if gl is None else gl[0]
        if gl is not None:                          # the parts' lengths of the muscles with geometry
            out["lengths"] = gl[1]
            self._copies += gl[2]
        return out

    # -- inputs ---------------------------------------------------------------------------------
    def _input_callback(self, channel: Channel, topic: str) -> Any:
        core = self.core
        log = self.get_logger()

        # an array command has no stamp: its time is its receive time, placed on the sender's
        # estimated grid (as the single node's unstamped inputs)
        dejitter = Dejitter() if self.params.dejitter else None

        malformed = functools.partial(core.malformed, channel)
        mode_logged: list[bool] = []

        def callback(data: bytes, recv_ns: int, seq: int | None) -> None:
            now = time.monotonic_ns()
            values = self._receive(topic, data, Float64MultiArray, malformed, FLOAT64_ARRAY)
            if values is None:
                return
            t_ns = dejitter.place(recv_ns, seq) if dejitter is not None else recv_ns
            verdict = core.offer(channel, values, now, t_ns)
            if verdict is Verdict.REJECTED_MODE:
                if not mode_logged:                  # said once; every entry is counted per muscle
                    mode_logged.append(True)
                    log.warning(f"{core.last_problem} ({verdict.value})")
            elif verdict is not Verdict.ACCEPTED:
                log.warning(f"{core.last_problem} ({verdict.value})", throttle_duration_sec=1.0)

        return callback

    def _drain_queue(self) -> None:
        q, core = self._queue, self.core
        while q:
            channel, i, value, now, t_ns = q.popleft()
            if value is None:
                core.malformed(channel, i)
            elif value is SKEWED:
                core.stamp_skewed(channel, i)
            elif core.offer_one(channel, i, value, now, t_ns) not in (Verdict.ACCEPTED, Verdict.CLAMPED):
                self.get_logger().warning(f"{core.names[i]}/{channel.topic}: {value!r} rejected",
                                          throttle_duration_sec=1.0)

    # -- the tick ---------------------------------------------------------------------------------
    def _tick(self, stamp_ns: int) -> None:
        t0 = _mono()
        if self._polled:
            self._take_inputs()
        if self._queue:
            self._drain_queue()
        if self.per_muscle is not None:
            self.per_muscle.drain_emg()
        t1 = _mono()
        self.core.step(stamp_ns)
        recorder = self.recorder                   # one reading for the plan and the write
        self.outputs.plan(recorder is not None)
        if self.lengths is not None and (self.per_muscle is not None or self.outputs.wants(self._lengths_topic)):
            self.lengths.update()                  # only for a tick that sends or records them
        t2 = _mono()
        self.outputs.write(stamp_ns, recorder)
        if self.per_muscle is not None:
            stamp = self._stamp
            stamp.sec = stamp_ns // 1_000_000_000
            stamp.nanosec = stamp_ns % 1_000_000_000
            self.per_muscle.publish(stamp)
        self.loop.stats.phase(t1 - t0, t2 - t1, _mono() - t2)

    # -- services and parameters ------------------------------------------------------------------
    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        now = self.get_clock().now().nanoseconds
        self.core.request_reset(time_ns=now)
        self._event("reset", f"{self.gparams.m} muscles to rest", now, {"muscles": ",".join(self.gparams.names)})
        response.success = True
        response.message = (f"{self.gparams.m} muscles returned to rest at the tick input_delay after this call, "
                            "in order with the commands (state zero, model time 0)")
        self.get_logger().info("reset requested")
        return response

    def _on_set_parameters(self, params: Sequence[Any]) -> SetParametersResult:
        index = {n: i for i, n in enumerate(self.gparams.names)}
        updates: list[tuple[int, str, Any]] = []
        for prm in params:
            muscle, _, key = prm.name.partition(".")
            if muscle not in index or key not in GROUP_RUNTIME_SETTABLE:
                return SetParametersResult(
                    successful=False,
                    reason=f"parameter '{prm.name}' is read-only at run time (settable: <muscle>."
                           f"{{{', '.join(sorted(GROUP_RUNTIME_SETTABLE))}}}); restart the node to change it")
            updates.append((index[muscle], key, prm.value))
        news: dict[int, NodeParams] = {}
        for i, key, value in updates:
            base = news.get(i, self.gparams.muscles[i].params)
            try:
                news[i] = parse_params({key: value}, base)
            except ParameterError as exc:
                return SetParametersResult(successful=False, reason=f"{self.gparams.names[i]}.{exc}")
        core = self.core
        now = self.get_clock().now().nanoseconds          # on the timeline: applied at now + input_delay
        for i, new in news.items():
            old = self.gparams.muscles[i].params
            core.request_params(i, old, new, now)
            if new.drive is not old.drive:
                self.get_logger().info(f"{core.names[i]}: drive -> {new.drive.value} (state carries over)")
        self.gparams = replace(self.gparams, muscles=tuple(
            replace(s, params=news[i]) if i in news else s for i, s in enumerate(self.gparams.muscles)))
        changes = {prm.name: prm.value for prm in params}
        self._event("parameters", ", ".join(f"{k} -> {v}" for k, v in changes.items()), now, changes, tuple(params))
        return SetParametersResult(successful=True)

    # -- diagnostics --------------------------------------------------------------------------------
    def _diagnostics_out(self) -> tuple[str, Any]:
        """The msgs_spec diagnostics topic and its publisher (events go there too)."""
        return self._diag_name, self.pubs[GROUP_DIAGNOSTICS]

    def _publish_diagnostics(self) -> None:
        if not self.context.ok():       # embedded under rclpy's own signal handlers: shutting down
            return
        rec_err = self.recorder.error if self.recorder else ""
        if rec_err and not self.recording_error_logged:
            self.recording_error_logged = True
            self.get_logger().error(f"recording to {self.params.record} failed: {rec_err}; "
                                    "publishing continues, the bag ends here")
        sec, nanosec = divmod(self.get_clock().now().nanoseconds, 1_000_000_000)
        wrong = self._wrong_type_publishers()
        # written to CDR (diag_cdr: no 60 ms C calls holding the GIL at hundreds of muscles), in
        # steps that the loop thread runs in its slack between ticks (runtime.background), then
        # published and recorded as those bytes; a report still pending skips this one
        if not self.loop.submit(self._report(sec, nanosec, rec_err, wrong), self._send_report):
            self._reports_skipped += 1

    def _report(self, sec: int, nanosec: int, rec_err: str, wrong: int) -> Steps[bytes]:
        group, muscles = yield from group_statuses_steps(self, rec_err, wrong)
        return (yield from diagnostic_array_cdr_steps(sec, nanosec, "", [group], muscles, self._cdr_cache))

    def _send_report(self, data: bytes) -> None:
        self._publish_diagnostics_cdr(self._diag_name, self.pubs[GROUP_DIAGNOSTICS], data)

    def _metadata(self) -> GroupRecord:
        """Enough to re-simulate every muscle: chain, solver, drive, limits (inputs: applied_input)."""
        return group_record(self.get_fully_qualified_name(), self.gparams, self.chains, self.contract.version)


def _managed(on_loop_fail: Callable[[], None]) -> MuscleGroupNode:
    return managed_group_class()(on_loop_fail=on_loop_fail)


@functools.cache
def managed_group_class() -> type[MuscleGroupNode]:
    """MuscleGroupNode as a lifecycle node (``--managed``), built on first use."""
    from .managed import managed                 # rclpy.lifecycle only when asked for

    return managed(MuscleGroupNode)


def main(args: Sequence[str] | None = None, stop: StopRequest | None = None) -> int:
    """Run a group node (``--managed``: as a lifecycle node) until SIGINT/SIGTERM; the exit code
    (as ``node.main``; 2: bad parameters)."""
    return run_node(lambda fail: MuscleGroupNode(on_loop_fail=fail), _managed, args, "group", stop)


if __name__ == "__main__":
    sys.exit(main())
