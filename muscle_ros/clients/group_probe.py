"""A client of a muscle group node for tests and benchmarks: array inputs, group outputs.

Wraps ``probe.Probe`` (its context, executor, diagnostics, reset and parameter
calls; its single-muscle topics when ``muscle_bases`` are given) and adds the
group topics of msgs_spec (``group:`` section) under ``base``.
"""

from __future__ import annotations

import array
import time
from collections.abc import Iterable, Mapping, Sequence
from typing import Any, Protocol

import numpy as np
from rclpy.serialization import deserialize_message

from ..ros.contract import load_group_contract, message_class, role
from .probe import WRITER_QOS, Probe, RawListener, Received

__all__ = ["GroupProbe", "RawSampler"]


class RawSampler(Protocol):
    """Takes the serialized bytes of each message of one topic (in the receive thread)."""

    def __call__(self, data: bytes) -> None: ...

    def __len__(self) -> int: ...


class GroupProbe:
    def __init__(self, domain_id: int, base: str, listen: Iterable[str] = ("state", "applied_input"),
                 muscle_bases: Iterable[str] = (), muscle_listen: Iterable[str] = ("applied_input",),
                 name: str = "group_probe", samplers: Mapping[str, "RawSampler"] | None = None) -> None:
        """``samplers``: output roles whose serialized messages go to a callable (e.g. one that reads
        a few fields from the bytes) instead of being stored; ``len(sampler)`` is what it received."""
        self.probe = Probe(domain_id, bases=tuple(muscle_bases), listen=tuple(muscle_listen), name=name)
        self.node = self.probe.node
        self.base = base.rstrip("/")
        self.contract = load_group_contract()
        self.pubs: dict[str, Any] = {}
        self.types: dict[str, type] = {}
        for t in self.contract.inputs():
            if not t.relative:          # /joint_states: a joint-space client publishes it itself
                continue
            self.pubs[role(t)] = self.node.create_publisher(message_class(t.type), f"{self.base}/{t.name}",
                                                            WRITER_QOS)
        wanted = set(listen)
        self.received: dict[str, list[Received]] = {}
        self.samplers = dict(samplers or {})
        self.listener = RawListener(self.node, self.probe.context, name="group-probe-rx")
        for t in self.contract.outputs():
            r = role(t)
            if r in self.samplers and t.relative:
                self.listener.add_sink(message_class(t.type), f"{self.base}/{t.name}", self.samplers[r])
                continue
            if r not in wanted or not t.relative:
                continue
            self.received[r] = []
            self.types[r] = message_class(t.type)
            self.listener.add(self.types[r], f"{self.base}/{t.name}", self.received[r])
        self.listener.start()

    def stop_receiving(self) -> None:
        self.listener.stop()
        self.probe.stop_receiving()

    def publish(self, channel_role: str, values: Sequence[float] | np.ndarray) -> int:
        """One array command; returns its send time (ns).  The values go in as one array.array
        (7 µs for 700 values against 87 µs for a list of Python floats, measured)."""
        from std_msgs.msg import Float64MultiArray

        data = array.array("d")
        data.frombytes(np.ascontiguousarray(values, dtype=np.float64).tobytes())
        t = time.time_ns()
        self.pubs[channel_role].publish(Float64MultiArray(data=data))
        return t

    def wait_connected(self, timeout: float = 30.0) -> None:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            ok = all(p.get_subscription_count() > 0 for p in self.pubs.values())
            ok = ok and all(self.received.values()) and all(len(x) > 0 for x in self.samplers.values())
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
        return self.probe.statuses(name)

    def close(self) -> None:
        self.stop_receiving()
        self.probe.close()
