"""Start, pause and stop of a ticking node, shared by the muscle node and the group node.

A host class (a ``rclpy.node.Node`` subclass) builds in its ``configure()`` the
attributes used here: ``params`` (NodeParams), ``loop`` (TickLoop), ``diag_timer``,
``recorder`` (RecordSink or None) and ``_overload`` (OverloadReporter), and sets
``configured``.  A plain node calls ``start()`` once after its executor exists; a
managed node (``managed``) calls ``start()`` / ``pause()`` on activate / deactivate.
"""

from __future__ import annotations

import gc
import time
from typing import TYPE_CHECKING, Any, Callable

from rclpy.clock import Clock, ClockType
from rclpy.executors import Executor
from rclpy.serialization import deserialize_message

from .loop import executor_for, make_loop
from .overload import OverloadReporter, startup_rate_check
from .params import GcMode, LoopKind

if TYPE_CHECKING:
    from .loop import TickLoop
    from .params import NodeParams
    from .record_sink import RecordSink

__all__ = ["MAX_TAKE", "TickingNode"]

MAX_TAKE = 64          # input messages taken per topic and tick at most (the reader keeps 10)


class TickingNode:
    """Mixin: ``class MuscleNode(TickingNode, Node)``."""

    # command_publishers: ``gate(topic)`` = may the sample just taken from ``topic`` be used
    # (command_watch.CommandWatch.gate); None = anyone may command
    _command_gate: Callable[[str], bool] | None = None

    if TYPE_CHECKING:
        configured: bool
        params: NodeParams
        loop: TickLoop
        diag_timer: Any
        recorder: RecordSink | None
        _overload: OverloadReporter

        subs: list[Any]
        _sub_types: list[str]
        _takers: list[tuple[Any, Any, Any]]

        def get_logger(self) -> Any: ...
        def get_clock(self) -> Any: ...
        def get_parameter(self, name: str) -> Any: ...

    def _setup_loop(self, p: NodeParams) -> None:
        """End of configure: the tick loop, the overload reporter, the diagnostics timer, the
        run-time parameter callback; then the start-up rate check."""
        node: Any = self                  # the host rclpy Node
        self.loop = make_loop(node, p, node.sim_time, node._tick)
        self.loop.on_fail = node.on_loop_fail
        self._overload = OverloadReporter(p.rate_hz)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.diag_timer = node.create_timer(1.0 / p.diagnostics_rate_hz, node._publish_diagnostics, clock=steady)
        node.add_on_set_parameters_callback(node._on_set_parameters)
        self.configured = True
        warning = startup_rate_check(p.rate_hz, node._tick_cost_ns())
        if warning:
            self.get_logger().warning(warning)

    def _executor_callback(self, cb: Any) -> Any:
        """The subscription callback when the executor runs it (no message info): receive
        time = the node clock's now (follows /clock with use_sim_time)."""
        clock = self.get_clock()
        return lambda data: cb(data, clock.now().nanoseconds, None)

    def _receive(self, topic: str, data: bytes, cls: Any, malformed: Callable[[], object]) -> Any:
        """An input callback's first part: record the raw message, deserialize it; undecodable
        bytes are a rejected input (``malformed()`` counts it, a throttled warning): None.
        While a stranger publishes on ``topic`` (command_publishers) nothing is taken: None."""
        gate = self._command_gate
        if gate is not None and not gate(topic):
            return None
        rec = self.recorder
        if rec is not None:
            t = time.time_ns()
            rec.write_raw(topic, data, t, t)
        try:
            return deserialize_message(data, cls)
        except Exception:  # noqa: BLE001 - any undecodable bytes are a rejected input
            malformed()
            self.get_logger().warning(f"{topic}: undecodable message rejected", throttle_duration_sec=1.0)
            return None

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

    def _wrong_type_publishers(self) -> int:
        """Publishers on our input topics whose type is not the subscription's (``subs``/``_sub_types``)."""
        node: Any = self                  # the host rclpy Node
        n = 0
        for sub, typ in zip(self.subs, self._sub_types, strict=True):
            try:
                infos = node.get_publishers_info_by_topic(sub.topic_name)
            except Exception:  # graph queries can fail during shutdown
                return 0
            n += sum(1 for i in infos if i.topic_type != typ)
        return n

    def _publish_diagnostics_array(self, topic: str, pub: Any, arr: Any) -> None:
        """Publish one DiagnosticArray on msgs_spec ``topic`` and record it."""
        pub.publish(arr)
        rec = self.recorder
        if rec is not None:
            t = time.time_ns()
            rec.write_msg(topic, arr, t, t)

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
        self._overload = OverloadReporter(self.params.rate_hz)     # a pause is no overload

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
