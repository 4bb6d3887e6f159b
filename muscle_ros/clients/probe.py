"""A client of muscle nodes for tests and benchmarks: publishes inputs, records outputs.

Runs its own rclpy context and executor thread in the calling process.
Outputs are taken raw (bytes + receive time) so the client keeps up at 1 kHz;
``messages(topic)`` deserializes afterwards.
"""

from __future__ import annotations

import threading
import time
import warnings
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message

from ..ros.contract import load_contract, message_class
from ..ros.runtime.polled import PolledGroup
from ..ros.nodes.preserialized import PreSerialized
from ..ros.runtime.runner import release_context
from . import rclpy_private
from .process import NodeProcess, check_domain

__all__ = ["DIAGNOSTICS", "NodeProcess", "Probe", "RawListener", "READER_QOS", "Received", "WRITER_QOS"]

DIAGNOSTICS = "/diagnostics"          # the contract's (msgs_spec/topics.yaml) absolute diagnostics topic


@dataclass(frozen=True)
class Received:
    recv_ns: int            # time.time_ns() at the callback
    data: bytes


# what every probe listens and publishes with: deep enough for a 1 kHz stream and a slow reader
READER_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
WRITER_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)


def _recorder(store: list[Received]) -> Callable[[bytes], None]:
    now = time.time_ns

    def cb(data: bytes) -> None:
        store.append(Received(now(), data))

    return cb


class RawListener:
    """Raw subscriptions whose messages are appended (with their receive time) to lists.

    ``fast``: taken by a thread of their own waiting on a wait set of just them
    (``rclpy_private.RawTaker``) instead of by the executor, which rebuilds its wait set in
    Python for every message (~20 % of a core per 1 kHz stream on the test machine).  On an
    rclpy the adapter does not support it warns and the executor takes them (the public path).
    """

    def __init__(self, node: Node, context: Context, fast: bool = True, name: str = "probe-rx") -> None:
        if fast:
            try:
                rclpy_private.check_supported()
            except rclpy_private.UnsupportedRclpy as exc:
                warnings.warn(f"{exc}; receiving through the executor instead", RuntimeWarning, stacklevel=3)
                fast = False
        self.fast = fast
        self._node, self._context, self._name = node, context, name
        self._group = PolledGroup() if fast else None
        self.subscriptions: list[Any] = []
        self._sinks: list[tuple[Any, Callable[[bytes], None]]] = []
        self._taker: rclpy_private.RawTaker | None = None

    def add(self, msg_type: Any, topic: str, store: list[Received]) -> Any:
        """Subscribe to ``topic``; its messages go to ``store``.  Before ``start``."""
        return self.add_sink(msg_type, topic, _recorder(store))

    def add_sink(self, msg_type: Any, topic: str, cb: Callable[[bytes], None]) -> Any:
        """Subscribe to ``topic``; ``cb`` gets the serialized bytes of each message.  Before ``start``."""
        sub = self._node.create_subscription(msg_type, topic, cb, READER_QOS, raw=True, callback_group=self._group)
        self.subscriptions.append(sub)
        self._sinks.append((sub, cb))
        return sub

    def start(self) -> None:
        if self.fast and self._sinks:
            self._taker = rclpy_private.RawTaker(self._context, self._sinks, self._name).start()

    def stop(self) -> None:
        """End the receive thread (fast) - what was received stays."""
        if self._taker is not None:
            self._taker.stop()


class Probe:
    """Publish to and listen on the topics of one or more muscle nodes.

    ``bases`` are the topic prefixes of the nodes: "" for a node in "/" with
    relative topics, "/arm" for namespace /arm, "/arm/biceps" for a private-scope node.
    """

    def __init__(self, domain_id: int, bases: Iterable[str] = ("",),
                 listen: Iterable[str] | None = None,
                 diagnostics: bool = True, name: str = "muscle_probe",
                 listen_bases: Iterable[str] | None = None, fast_receive: bool = True,
                 ros_args: Sequence[str] = ()) -> None:
        """``ros_args``: ``--ros-args ...`` for this client's context.  rclpy installs no signal
        handlers for a context other than its default one (rclpy/__init__.py ``init``, jazzy)."""
        check_domain(domain_id)
        self.contract = load_contract()
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id, args=[name, *ros_args] if ros_args else [])
        self.node = Node(name, context=self.context)
        self.nodes = tuple(b.rstrip("/") for b in bases)
        self.received: dict[str, list[Received]] = {}
        self.pubs: dict[str, Any] = {}
        self._templates: dict[str, PreSerialized] = {}
        self._clients: dict[str, Any] = {}
        topics = (tuple(t.name for t in self.contract.for_node().outputs() if t.relative) if listen is None
                  else tuple(listen))
        listened = set(self.nodes if listen_bases is None else (b.rstrip("/") for b in listen_bases))
        self.listener = RawListener(self.node, self.context, fast_receive)
        for fqn in self.nodes:
            for t in self.contract.for_node().inputs():
                self.pubs[f"{fqn}/{t.name}"] = self.node.create_publisher(
                    message_class(t.type), f"{fqn}/{t.name}", WRITER_QOS)
            for topic in (topics if fqn in listened else ()):
                full = f"{fqn}/{topic}"
                self.received[full] = []
                self.listener.add(message_class(self.contract.topic(topic).type), full, self.received[full])
        if diagnostics:
            self.received[DIAGNOSTICS] = []
            self.listener.add(message_class(self.contract.topic(DIAGNOSTICS).type), DIAGNOSTICS,
                              self.received[DIAGNOSTICS])
        self._subs = self.listener.subscriptions
        self.listener.start()
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        try:
            self.executor.spin()
        except Exception:  # shutdown races end the thread
            pass

    # -- inputs --------------------------------------------------------------------------------
    def _template(self, key: str, make: Callable[[], PreSerialized]) -> PreSerialized:
        ps = self._templates.get(key)
        if ps is None:
            ps = self._templates[key] = make()
        return ps

    def publish(self, topic: str, value: float) -> int:
        """Publish Float64 ``value`` on ``/node/topic`` (or a full name); returns the send time (ns).
        Sent as bytes patched in a message serialized once (preserialized.py): a real-time sender
        in Python cannot afford rclpy's conversion of a message object on every call."""
        from std_msgs.msg import Float64

        pub = self.pubs[topic if topic in self.pubs else f"{self.nodes[0]}/{topic.lstrip('/')}"]
        ps = self._template("Float64", lambda: PreSerialized(Float64(), ("data",)))
        ps.views["data"][0] = float(value)
        t = time.time_ns()
        pub.publish(ps.data())
        return t

    def publish_stamped(self, topic: str, value: float, stamp_ns: int) -> int:
        """Publish PointStamped (point.x = ``value``, header.stamp = ``stamp_ns``); returns the send time."""
        from geometry_msgs.msg import PointStamped

        pub = self.pubs[topic if topic in self.pubs else f"{self.nodes[0]}/{topic.lstrip('/')}"]
        ps = self._template("PointStamped", lambda: PreSerialized(PointStamped(), ("point.x",)))
        ps.views["point.x"][0] = float(value)
        ps.set_stamp(*divmod(int(stamp_ns), 1_000_000_000))
        t = time.time_ns()
        pub.publish(ps.data())
        return t

    def wait_connected(self, timeout: float = 15.0) -> None:
        """Until every input publisher has a subscriber and every output has a publisher."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            ok = all(p.get_subscription_count() > 0 for p in self.pubs.values())
            ok = ok and all(s.topic_name == DIAGNOSTICS or self.node.count_publishers(s.topic_name) > 0
                            for s in self._subs)
            if ok and all(self.received[s.topic_name] for s in self._subs if s.topic_name != DIAGNOSTICS):
                return
            time.sleep(0.05)
        raise TimeoutError(f"muscle topics under {self.nodes} not connected within {timeout} s")

    # -- outputs -------------------------------------------------------------------------------
    def messages(self, topic: str, since_ns: int = 0, until_ns: int | None = None) -> list[tuple[int, Any]]:
        full = topic if topic in self.received else f"{self.nodes[0]}/{topic}"
        name = DIAGNOSTICS if full == DIAGNOSTICS else full.rsplit("/", 1)[1]
        typ = message_class(self.contract.topic(name).type)
        rows = list(self.received[full])
        end = until_ns if until_ns is not None else 1 << 62
        return [(r.recv_ns, deserialize_message(r.data, typ)) for r in rows if since_ns <= r.recv_ns <= end]

    def stop_receiving(self) -> None:
        """End the fast_receive thread (what was received stays), e.g. before analysing it."""
        self.listener.stop()

    def count(self, topic: str) -> int:
        full = topic if topic in self.received else f"{self.nodes[0]}/{topic}"
        return len(self.received[full])

    def clear(self) -> None:
        for v in self.received.values():
            v.clear()

    def diagnostics(self, node_fqn: str = "/muscle") -> list[dict[str, str]]:
        """Key/values (plus _level, _message, _hardware_id) of every received status of ``node_fqn``."""
        return self.statuses(f"{node_fqn}: muscle")

    def statuses(self, name: str) -> list[dict[str, str]]:
        """Key/values (plus _level, _message, _hardware_id) of every received status called ``name``."""
        out = []
        for _t, arr in self.messages(DIAGNOSTICS):
            for st in arr.status:
                if st.name == name:
                    d = {kv.key: kv.value for kv in st.values}
                    d["_level"] = str(int.from_bytes(st.level, "little") if isinstance(st.level, bytes) else st.level)
                    d["_message"] = st.message
                    d["_hardware_id"] = st.hardware_id
                    out.append(d)
        return out

    def call_reset(self, node_fqn: str = "/muscle", timeout: float = 5.0) -> Any:
        from std_srvs.srv import Trigger

        cli = self._client(Trigger, f"{node_fqn}/reset", timeout)
        return self._call(cli, Trigger.Request(), timeout)

    def set_parameters(self, values: dict[str, Any], node_fqn: str = "/muscle", timeout: float = 5.0) -> Any:
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        cli = self._client(SetParameters, f"{node_fqn}/set_parameters", timeout)
        req = SetParameters.Request(parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()])
        return self._call(cli, req, timeout)

    def change_state(self, transition: str, node_fqn: str = "/muscle", timeout: float = 30.0) -> bool:
        """Trigger lifecycle ``transition`` (configure, activate, deactivate, cleanup, shutdown)
        through ``<node>/change_state`` (lifecycle_msgs/srv/ChangeState); its success."""
        from lifecycle_msgs.msg import Transition
        from lifecycle_msgs.srv import ChangeState

        ids = {"configure": Transition.TRANSITION_CONFIGURE, "activate": Transition.TRANSITION_ACTIVATE,
               "deactivate": Transition.TRANSITION_DEACTIVATE, "cleanup": Transition.TRANSITION_CLEANUP}
        req = ChangeState.Request()
        if transition == "shutdown":        # by label: the id depends on the current state
            req.transition.label = "shutdown"
        elif transition in ids:
            req.transition.id = ids[transition]
        else:
            raise ValueError(f"transition {transition!r}: expected one of {', '.join([*ids, 'shutdown'])}")
        cli = self._client(ChangeState, f"{node_fqn}/change_state", timeout)
        return bool(self._call(cli, req, timeout).success)

    def lifecycle_state(self, node_fqn: str = "/muscle", timeout: float = 30.0) -> str:
        """The label of the node's current lifecycle state (``<node>/get_state``)."""
        from lifecycle_msgs.srv import GetState

        cli = self._client(GetState, f"{node_fqn}/get_state", timeout)
        return str(self._call_again(cli, GetState.Request(), timeout).current_state.label)

    def _client(self, srv_type: Any, name: str, timeout: float) -> Any:
        clients = self._clients
        if name not in clients:
            clients[name] = self.node.create_client(srv_type, name)
        if not clients[name].wait_for_service(timeout_sec=timeout):
            raise TimeoutError(f"service {name} not available")
        return clients[name]

    def _call(self, cli: Any, req: Any, timeout: float) -> Any:
        fut = cli.call_async(req)
        end = time.monotonic() + timeout
        while not fut.done():
            if time.monotonic() > end:
                raise TimeoutError("service call timed out")
            time.sleep(0.01)
        return fut.result()

    def _call_again(self, cli: Any, req: Any, timeout: float, attempt_s: float = 2.0) -> Any:
        """``_call`` for an idempotent request, sent again every ``attempt_s`` until answered: with
        rmw_fastrtps a server whose response writer has not yet discovered a new client's response
        reader drops the response after 100 ms ("failed to send response (timeout): client will
        not receive response", ros2/ros2#1253), and the first call would wait for ever."""
        end = time.monotonic() + timeout
        while True:
            fut = cli.call_async(req)
            due = min(end, time.monotonic() + attempt_s)
            while not fut.done() and time.monotonic() < due:
                time.sleep(0.01)
            if fut.done():
                return fut.result()
            cli.remove_pending_request(fut)
            if time.monotonic() >= end:
                raise TimeoutError("service call timed out")

    def close(self) -> None:
        self.listener.stop()
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        if self.context.ok():
            rclpy.shutdown(context=self.context)
        self._thread.join(timeout=2.0)
        release_context(self.context)     # its DDS participant now, not at interpreter exit
