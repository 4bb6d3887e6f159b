"""A client of a muscle group node for tests and benchmarks: array inputs, group outputs.

Wraps ``probe.Probe`` (its context, executor, diagnostics, reset and parameter
calls; its single-muscle topics when ``muscle_bases`` are given) and adds the
group topics of msgs_spec (``group:`` section) under ``base``.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterable, Sequence
from typing import Any

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message

from ..ros.contract import load_group_contract, message_class, role
from ..ros.polled import PolledGroup
from .probe import Probe, Received

__all__ = ["GroupProbe"]


class GroupProbe:
    def __init__(self, domain_id: int, base: str, listen: Iterable[str] = ("state", "applied_input"),
                 muscle_bases: Iterable[str] = (), muscle_listen: Iterable[str] = ("applied_input",),
                 name: str = "group_probe") -> None:
        self.probe = Probe(domain_id, bases=tuple(muscle_bases), listen=tuple(muscle_listen), name=name)
        self.node = self.probe.node
        self.base = base.rstrip("/")
        self.contract = load_group_contract()
        reader = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.VOLATILE)
        writer = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.VOLATILE)
        self.pubs: dict[str, Any] = {}
        self.types: dict[str, type] = {}
        for t in self.contract.inputs():
            if not t.relative:          # /joint_states: a joint-space client publishes it itself
                continue
            self.pubs[role(t)] = self.node.create_publisher(message_class(t.type), f"{self.base}/{t.name}", writer)
        wanted = set(listen)
        self.received: dict[str, list[Received]] = {}
        self._subs = []
        group = PolledGroup()
        for t in self.contract.outputs():
            r = role(t)
            if r not in wanted or not t.relative:
                continue
            self.received[r] = []
            self.types[r] = message_class(t.type)
            self._subs.append((r, self.node.create_subscription(self.types[r], f"{self.base}/{t.name}",
                                                                 lambda _m: None, reader, raw=True,
                                                                 callback_group=group)))
        self._stop = threading.Event()
        self._rx = threading.Thread(target=self._receive, name="group-probe-rx", daemon=True)
        self._rx.start()

    def _receive(self) -> None:
        """Take the group outputs on a wait set of just them (as Probe's fast receive does)."""
        from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

        subs = [(sub.handle, sub.msg_type, self.received[r]) for r, sub in self._subs]
        now = time.time_ns
        try:
            ws = _rclpy.WaitSet(len(subs), 0, 0, 0, 0, 0, self.probe.context.handle)
            while not self._stop.is_set():
                ws.clear_entities()
                for handle, _typ, _store in subs:
                    ws.add_subscription(handle)
                ws.wait(100_000_000)
                for handle, typ, store in subs:
                    while True:
                        got = handle.take_message(typ, True)
                        if got is None:
                            break
                        store.append(Received(now(), got[0]))
        except Exception:  # noqa: BLE001 - shutdown races end the thread
            pass

    def stop_receiving(self) -> None:
        self._stop.set()
        self._rx.join(timeout=2.0)
        self.probe.stop_receiving()

    def publish(self, channel_role: str, values: Sequence[float]) -> int:
        from std_msgs.msg import Float64MultiArray

        t = time.time_ns()
        self.pubs[channel_role].publish(Float64MultiArray(data=[float(v) for v in values]))
        return t

    def wait_connected(self, timeout: float = 30.0) -> None:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            ok = all(p.get_subscription_count() > 0 for p in self.pubs.values())
            ok = ok and all(self.received[r] for r, _s in self._subs)
            if ok:
                try:
                    self.probe.wait_connected(timeout=max(0.1, end - time.monotonic()))
                except TimeoutError:
                    pass
                else:
                    return
            time.sleep(0.05)
        raise TimeoutError(f"group topics under {self.base} not connected within {timeout} s")

    def messages(self, r: str) -> list[tuple[int, Any]]:
        return [(x.recv_ns, deserialize_message(x.data, self.types[r])) for x in list(self.received[r])]

    def statuses(self, name: str) -> list[dict[str, str]]:
        """Key/values (plus _level, _message, _hardware_id) of every received status called ``name``."""
        out = []
        for _t, arr in self.probe.messages("/diagnostics"):
            for st in arr.status:
                if st.name == name:
                    d = {kv.key: kv.value for kv in st.values}
                    d["_level"] = str(int.from_bytes(st.level, "little") if isinstance(st.level, bytes) else st.level)
                    d["_message"] = st.message
                    d["_hardware_id"] = st.hardware_id
                    out.append(d)
        return out

    def close(self) -> None:
        self.stop_receiving()
        self.probe.close()
