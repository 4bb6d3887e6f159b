"""Start, pause and stop of a ticking node, shared by the muscle node and the group node.

A host class (a ``rclpy.node.Node`` subclass) builds in its ``configure()`` the
attributes used here: ``params`` (NodeParams), ``loop`` (TickLoop), ``diag_timer``,
``recorder`` (RecordSink or None) and ``_overload`` (OverloadReporter), and sets
``configured``.  A plain node calls ``start()`` once after its executor exists; a
managed node (``managed``) calls ``start()`` / ``pause()`` on activate / deactivate.
"""

from __future__ import annotations

import gc
import os
import time
from typing import TYPE_CHECKING, Any, Callable

from rclpy.clock import Clock, ClockType
from rclpy.executors import Executor
from rclpy.node import Node
from rclpy.serialization import deserialize_message

from ..engine.clocks import ClockJump, ClockState, StampGate
from ...recording import serialize_cdr
from .fast_cdr import Decoder
from ..bag.events import PARAMETER_EVENTS, event_array, parameter_event
from ..runtime.loop import executor_for, make_loop
from ..runtime.overload import LoopWindow, OverloadReporter, log_overload_line, startup_rate_check
from ..engine.param_hints import PARAMS_FILES, params_file_note, unknown_parameter
from ..engine.params import GcMode, LoopKind

if TYPE_CHECKING:
    from ..engine.group_core import GroupCore
    from ..runtime.loop import TickLoop
    from .preserialized import TickOutputs
    from ..engine.params import NodeParams
    from ..bag.record_sink import RecordSink

_UNKNOWN_NODE = "_NODE_NAME_UNKNOWN_"     # what the graph shows for a node not yet discovered

__all__ = ["GRAPH_CHECK_PERIOD_S", "MAX_TAKE", "WAITING_LOG_EVERY_S", "TickingNode"]

MAX_TAKE = 64          # input messages taken per topic and tick at most (the reader keeps 10)
WAITING_LOG_EVERY_S = 10.0   # "waiting for /clock" is logged at the first diagnostics window, then this often
GRAPH_CHECK_PERIOD_S = 1.0    # how often the graph is searched for a second node of this name


class TickingNode:
    """Mixin: ``class MuscleNode(TickingNode, Node)``."""

    # command_publishers: ``gate(topic)`` = may the sample just taken from ``topic`` be used
    # (command_watch.CommandWatch.gate); None = anyone may command
    _command_gate: Callable[[str], bool] | None = None

    if TYPE_CHECKING:
        configured: bool
        params: NodeParams
        loop: TickLoop
        engine: GroupCore              # the node's engine (the single node's: its one-muscle GroupCore)
        outputs: TickOutputs
        diag_timer: Any
        recorder: RecordSink | None
        _overload: OverloadReporter
        _same_name_seen: int
        _wrong_types_logged: frozenset[tuple[str, str]]

        subs: list[Any]
        _sub_types: list[str]
        _takers: list[tuple[Any, Any, Any]]

        def get_logger(self) -> Any: ...
        def get_clock(self) -> Any: ...
        def get_parameter(self, name: str) -> Any: ...

    def _check_given_parameters(self, known: Any) -> None:
        """Refuse a parameter given on the command line or in a params file that this node does not
        have (rclpy ignores undeclared overrides): UnknownParameter naming the closest known names.
        Warn when a params file was given but none of its sections is for this node."""
        node: Any = self                  # the host rclpy Node
        # rclpy keeps every override addressed to this node (-p and params-file sections matching
        # its name) in Node._parameter_overrides (rclpy/node.py, Node.__init__: humble .. rolling)
        given = {name: prm.value for name, prm in getattr(node, "_parameter_overrides", {}).items()}
        bad = unknown_parameter(given, known)
        if bad is not None:
            raise bad
        self._warn_unmatched_params_file()

    def _warn_unmatched_params_file(self) -> None:
        """A warning when params files were given but none of their sections is for this node."""
        node: Any = self                  # the host rclpy Node
        note = params_file_note(PARAMS_FILES.get(), node.get_fully_qualified_name())
        if note:
            self.get_logger().warning(note + "; running on the parameters given with -p and the defaults")

    def _abandon_start(self) -> None:
        """Start-up failed (a bad parameter or msgs_spec): close a bag opened before what failed and
        give the DDS entities made so far back now, before the runner shuts the context down (a node
        collected after that can hang the process's exit).  rclpy's own ``destroy_node``, not a
        subclass's: a lifecycle mix-in is not set up yet."""
        recorder = getattr(self, "recorder", None)
        if recorder is not None:
            recorder.close()
        Node.destroy_node(self)        # type: ignore[arg-type]

    def _tick_cost_ns(self, reps: int = 15) -> float:
        """A lower bound on one tick: the engine's step and filling and serializing the outputs
        (median of ``reps``, no DDS); the engine goes back to rest, model time 0, before the first tick."""
        cost = self.outputs.cost_ns(self.engine.step, reps)
        self.engine.rest()
        return cost

    def _setup_loop(self, p: NodeParams) -> None:
        """End of configure: the tick loop, the overload reporter, the diagnostics timer, the
        run-time parameter callback; then the start-up rate check."""
        node: Any = self                  # the host rclpy Node
        self.loop = make_loop(node, p, node.sim_time, node._tick)
        self.loop.on_fail = node.on_loop_fail
        self.loop.on_clock_jump = self._on_clock_jump
        self.stamp_gate = StampGate(p.stamp_limits(), node.sim_time, self.loop.clock if node.sim_time else None)
        self._clock_logged: tuple[ClockState, float] = (ClockState.WALL, 0.0)   # last logged state, when
        self._overload = self._new_overload()
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.diag_timer = node.create_timer(1.0 / p.diagnostics_rate_hz, node._publish_diagnostics, clock=steady)
        node.add_on_set_parameters_callback(node._on_set_parameters)
        self._same_name_seen = 1
        self._wrong_types_logged: frozenset[tuple[str, str]] = frozenset()
        self.name_timer = node.create_timer(GRAPH_CHECK_PERIOD_S, self._check_same_name, clock=steady)
        self.configured = True
        warning = startup_rate_check(p.rate_hz, node._tick_cost_ns())
        if warning:
            self.get_logger().warning(warning)

    def _event(self, kind: str, message: str, request_ns: int, values: dict[str, object],
               parameters: tuple[Any, ...] = ()) -> None:
        """An event received at ``request_ns`` (on the timeline: applied at + input_delay) on
        /diagnostics and in the bag (``events``); changed ``parameters`` also as rclpy's ParameterEvent."""
        node: Any = self                  # the host rclpy Node
        topic, pub = node._diagnostics_out()
        fqn = node.get_fully_qualified_name()
        apply_ns = request_ns + int(round(self.params.input_delay_s() * 1e9))
        arr = event_array(fqn, kind, message, request_ns, apply_ns, values)
        pub.publish(arr)
        rec = self.recorder
        if rec is not None:
            rec.write_msg(topic, arr, request_ns, request_ns)
            if parameters:
                rec.write_extra(PARAMETER_EVENTS, "rcl_interfaces/msg/ParameterEvent",
                                parameter_event(fqn, parameters, request_ns), request_ns, request_ns)

    def _executor_callback(self, cb: Any) -> Any:
        """The subscription callback when the executor runs it (no message info): receive
        time = the node clock's now (follows /clock with use_sim_time)."""
        clock = self.get_clock()
        return lambda data: cb(data, clock.now().nanoseconds, None)

    def _receive(self, topic: str, data: bytes, cls: Any, malformed: Callable[[], object],
                 decoder: Decoder | None = None) -> Any:
        """An input callback's first part: record the raw message, deserialize it (with
        ``decoder``: its result, read from the bytes in place when they have the plain layout);
        undecodable bytes are a rejected input (``malformed()`` counts it, a throttled warning):
        None.  While a stranger publishes on ``topic`` (command_publishers) nothing is taken: None."""
        gate = self._command_gate
        if gate is not None and not gate(topic):
            return None
        rec = self.recorder
        if rec is not None:
            t = time.time_ns()
            rec.write_raw(topic, data, t, t)
        if decoder is not None:
            got = decoder.fast(data)
            if got is not None:
                return got
        try:
            msg = deserialize_message(data, cls)
        except Exception:  # noqa: BLE001 - any undecodable bytes are a rejected input
            malformed()
            self.get_logger().warning(f"{topic}: undecodable message rejected", throttle_duration_sec=1.0)
            return None
        return msg if decoder is None else decoder.from_msg(msg)

    def _take_inputs(self) -> None:
        """Loop thread: hand every input message that has arrived to its callback
        ``cb(data, receive time ns, publication sequence number)`` (``_takers``)."""
        for take, cls, cb in self._takers:
            for _ in range(MAX_TAKE):
                got = take(cls, True)
                if got is None:
                    break
                info = got[1]
                cb(got[0], info["received_timestamp"] or time.time_ns(), info["publication_sequence_number"])

    # -- clocks -------------------------------------------------------------------------
    def _new_overload(self) -> OverloadReporter:
        """On sim time the rate is judged per sim second: too slow means the sim outruns the node."""
        sim = bool(getattr(self, "sim_time", False))
        return OverloadReporter(self.params.rate_hz, advice="lower rate_hz, or run the simulation slower: sim time "
                                "advances faster than this node can step" if sim else "lower rate_hz")

    def _stamp_skewed(self, topic: str, offset_ns: int, stamp_ns: int) -> None:
        """The throttled WARN for a stamp from another clock (the caller counts it)."""
        self.get_logger().warning(self.stamp_gate.message(topic, offset_ns, stamp_ns, time.time_ns()),
                                  throttle_duration_sec=1.0)

    def _loop_window(self, ticks: int, skipped: int, overruns: int) -> str:
        """Once per diagnostics window: the sim clock's state (logged when it changes), the
        overload lines (on sim time over sim seconds: a slow /clock is no overload); returns
        the clock problem for the health message ('' if none)."""
        loop = self.loop
        wall = time.monotonic()
        now_ns = self.get_clock().now().nanoseconds
        state = loop.clock.look(now_ns, wall)
        self._log_clock_state(state, now_ns, wall)
        if state is ClockState.WALL:
            clock_s = wall
        elif state is ClockState.RUNNING:
            clock_s = now_ns / 1e9
        else:                                  # waiting or paused: no overload judgement, start afresh
            self._overload = self._new_overload()
            return ("waiting for /clock (use_sim_time: true, no /clock message yet)" if state is ClockState.WAITING
                    else f"sim time paused at {now_ns / 1e9:.3f} s (/clock not advancing)")
        log_overload_line(self.get_logger(), self._overload.update(LoopWindow(clock_s, ticks, skipped, overruns)))
        return ""

    def _log_clock_state(self, state: ClockState, now_ns: int, wall: float) -> None:
        last, since = self._clock_logged
        log = self.get_logger()
        if state is ClockState.WAITING:
            if last is not ClockState.WAITING or wall - since >= WAITING_LOG_EVERY_S:
                log.warning("use_sim_time is true and no /clock message has arrived: the loop waits for /clock "
                            "(start the simulator, or `muscle-ros replay BAG --clock`); no tick until then")
                self._clock_logged = (state, wall)
            return
        if state is last:
            return
        if state is ClockState.RUNNING:
            log.info(f"/clock at {now_ns / 1e9:.3f} s: ticking on sim time")
        elif state is ClockState.PAUSED:
            log.info(f"sim time paused at {now_ns / 1e9:.3f} s (/clock not advancing): no ticks until it moves")
        self._clock_logged = (state, wall)

    def _clock_values(self) -> dict[str, object]:
        """The clock's diagnostics keys."""
        c = self.loop.clock
        out: dict[str, object] = {"clock": c.state.value, "clock_jumps_back": c.jumps_back}
        if c.sim_time:
            out["sim_time_s"] = self.get_clock().now().nanoseconds / 1e9
            out["sim_rate"] = c.sim_rate          # sim seconds per wall second over the last window
            out["clock_step_ms"] = c.step_ns / 1e6
            out["clock_jumps_forward"] = c.jumps_forward   # /clock steps beyond the 1 s catch-up (ticks skipped)
        return out

    def _on_clock_jump(self, jump: ClockJump) -> None:
        """/clock went back (the loop has re-anchored its grid): log it and record it as an event."""
        self.get_logger().warning(
            f"/clock jumped back by {-jump.delta_ns / 1e9:.6f} s (from {jump.before_ns / 1e9:.6f} s to "
            f"{jump.after_ns / 1e9:.6f} s): the tick grid restarts at the new time; the model state carries on "
            "(call ~/reset if the simulation restarted)", throttle_duration_sec=1.0)
        self._record_clock_event(jump)          # every jump is an event, the log line at most once a second

    def _record_clock_event(self, jump: ClockJump) -> None:
        """The event, published and recorded on /diagnostics like every event (``events``): the
        status ``<node>: event`` (WARN) stamped with the new time, kind clock_jump_back, keys
        from_ns, to_ns, jump_s."""
        node: Any = self
        arr = event_array(node.get_fully_qualified_name(), "clock_jump_back",
                          f"/clock jumped back by {-jump.delta_ns / 1e9:.6f} s: tick grid reset",
                          jump.after_ns, jump.after_ns,
                          {"event": "clock_jump_back", "from_ns": jump.before_ns, "to_ns": jump.after_ns,
                           "jump_s": jump.delta_ns / 1e9}, level=1)
        topic, pub = node._diagnostics_out()
        self._publish_diagnostics_array(topic, pub, arr)

    def _wrong_type_publishers(self) -> int:
        """Publishers on our input topics whose type is not the subscription's (``subs``/``_sub_types``);
        a new set of them is logged once (a warning naming topic, node and both types)."""
        node: Any = self                  # the host rclpy Node
        wrong: list[tuple[str, str, str]] = []
        for sub, typ in zip(self.subs, self._sub_types, strict=True):
            try:
                infos = node.get_publishers_info_by_topic(sub.topic_name)
            except Exception:  # graph queries can fail during shutdown
                return 0
            wrong += [(sub.topic_name, f"{i.node_namespace.rstrip('/')}/{i.node_name}", i.topic_type)
                      for i in infos if i.topic_type != typ]
        # logged once its node is named: discovery can list a publisher before its node's name
        # (rmw's _NODE_NAME_UNKNOWN_), which would log the same publisher twice
        named = [w for w in wrong if not w[1].endswith(_UNKNOWN_NODE)]
        seen = frozenset((t, who) for t, who, _typ in named)
        if seen - self._wrong_types_logged:
            expected = dict(zip((s.topic_name for s in self.subs), self._sub_types, strict=True))
            self.get_logger().warning(
                "publisher of the wrong type on an input topic, its messages never arrive: "
                + "; ".join(f"{t}: {who} publishes {typ}, this node takes {expected[t]}" for t, who, typ in named))
        self._wrong_types_logged = seen
        return len(wrong)

    def _check_same_name(self) -> None:
        """Warn (once per new count) when the graph holds more than one node with this node's fully
        qualified name, as ``ros2 node list`` shows them: their topics, services and parameters collide."""
        node: Any = self                  # the host rclpy Node
        try:
            graph = node.get_node_names_and_namespaces()
        except Exception:  # graph queries can fail during shutdown
            return
        fqn = node.get_fully_qualified_name()
        n = sum(1 for name, ns in graph if f"{ns.rstrip('/')}/{name}" == fqn)
        if n > self._same_name_seen:
            domain = os.environ.get("ROS_DOMAIN_ID", "0") or "0"
            self.get_logger().warning(
                f"{n} nodes named {fqn} in the graph (ROS_DOMAIN_ID={domain}): their topics, services and "
                "parameters collide; give each its own name or namespace (-r __node:=NAME, -r __ns:=/NS)")
        self._same_name_seen = max(n, 1)

    def _publish_diagnostics_array(self, topic: str, pub: Any, arr: Any) -> None:
        """Publish one DiagnosticArray on msgs_spec ``topic`` and record it (serialized once)."""
        self._publish_diagnostics_cdr(topic, pub, serialize_cdr(arr))

    def _publish_diagnostics_cdr(self, topic: str, pub: Any, data: bytes) -> None:
        """Publish one DiagnosticArray given as its CDR bytes (diag_cdr) and record the same bytes."""
        pub.publish(data)
        rec = self.recorder
        if rec is not None:
            t = time.time_ns()
            rec.write_raw(topic, data, t, t)

    def make_executor(self) -> Executor:
        """The executor this node spins in (chosen by the loop; before configure: by ``loop``)."""
        if self.configured:
            return self.loop.make_executor()
        value = self.get_parameter("loop").value            # as declared, not parsed yet
        return executor_for(LoopKind(value) if value in {k.value for k in LoopKind} else LoopKind.THREAD)

    def start(self) -> None:
        """Start (or resume) ticking and diagnostics, after the executor exists; freeze the GC first if asked."""
        if self.params.gc_mode is not GcMode.DEFAULT:
            gc.collect()
            gc.freeze()
            if self.params.gc_mode is GcMode.DISABLE:
                gc.disable()
        self.diag_timer.reset()
        self.loop.start()

    def pause(self) -> None:
        """Stop ticking and diagnostics; the model state, inputs held and the bag stay."""
        self.loop.stop()
        self.diag_timer.cancel()
        self._overload = self._new_overload()     # a pause is no overload

    def stop(self) -> None:
        """Stop ticking and close the bag (nothing to do when not configured)."""
        if not self.configured:
            return
        self.loop.stop()
        if self.recorder is not None:
            self.recorder.close()
            if self.recorder.error:
                self.get_logger().error(f"recording ended with an error: {self.recorder.error}")
            self.recorder = None
