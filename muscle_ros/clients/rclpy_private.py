"""The one place the clients use rclpy's private C binding: a thread that takes serialized
messages from a few subscriptions on a wait set of just them.

Why: an rclpy executor rebuilds its wait set in Python for every message it delivers,
which costs a measuring client a large share of a core per 1 kHz stream.  rclpy has no
public wait set, so this adapter uses the pybind11 module ``rclpy._rclpy_pybind11``
(reached as ``rclpy.impl.implementation_singleton.rclpy_implementation``), and only these
members of it, as defined on ros2/rclpy's ``jazzy`` branch:

- ``WaitSet(n_subscriptions, n_guard_conditions, n_timers, n_clients, n_services,
  n_events, context)`` (rclpy/src/rclpy/wait_set.cpp, ``define_waitset``: ``py::init<size_t
  x 6, Context &>``), with ``clear_entities()``, ``add_subscription(subscription)`` and
  ``wait(timeout_ns)`` (rcl_wait with the GIL released; a timeout is not an error);
- ``Subscription.take_message(msg_type, raw)`` (rclpy/src/rclpy/subscription.cpp): with
  ``raw=True`` a tuple ``(bytes, message_info dict)``, or ``None`` when nothing is there
  (RCL_RET_SUBSCRIPTION_TAKE_FAILED);
- the public ``rclpy.subscription.Subscription.handle`` (the binding's Subscription) and
  ``rclpy.context.Context.handle`` (the binding's Context) to reach them.

Those members are the same in the humble, iron, jazzy and rolling sources, but they are
no API promise, so the adapter accepts only the rclpy releases it was checked against
(Jazzy: 7.1.x, ``SUPPORTED``) and otherwise raises ``UnsupportedRclpy`` naming the found and
the supported versions.  ``Probe`` then falls back to the public path (executor callbacks).
"""

from __future__ import annotations

import importlib.metadata
import re
import threading
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

__all__ = ["SUPPORTED", "RawTaker", "UnsupportedRclpy", "check_supported", "rclpy_version"]

# (major, minor) release lines whose private members above were read and tested: ROS 2 Jazzy
SUPPORTED: tuple[tuple[int, int], ...] = ((7, 1),)
_WAIT_NS = 100_000_000          # how long one wait lasts before the stop flag is looked at again


class UnsupportedRclpy(RuntimeError):
    """The installed rclpy is not a release this adapter was written against."""


def _supported_text() -> str:
    return ", ".join(f"{a}.{b}.x" for a, b in SUPPORTED)


def rclpy_version() -> str:
    """The installed rclpy's version: its Python distribution's (a pip/venv install), else the
    ``<version>`` of the ament package.xml in ``<prefix>/share/rclpy`` (a ROS install)."""
    try:
        return importlib.metadata.version("rclpy")
    except importlib.metadata.PackageNotFoundError:
        pass
    import rclpy

    here = Path(rclpy.__file__).resolve()
    for parent in here.parents:
        xml = parent / "share" / "rclpy" / "package.xml"
        if xml.is_file():
            m = re.search(r"<version>\s*([^<\s]+)\s*</version>", xml.read_text(encoding="utf-8"))
            if m:
                return m.group(1)
    raise UnsupportedRclpy(f"cannot tell the rclpy version (no 'rclpy' distribution, no share/rclpy/package.xml "
                           f"above {here}); supported: {_supported_text()}")


def check_supported(version: str | None = None) -> str:
    """The installed (or the given) rclpy version if the adapter supports it; else UnsupportedRclpy."""
    found = rclpy_version() if version is None else version
    m = re.match(r"(\d+)\.(\d+)", found)
    if m is None or (int(m.group(1)), int(m.group(2))) not in SUPPORTED:
        raise UnsupportedRclpy(f"rclpy {found} is not supported by muscle_ros.clients.rclpy_private (it uses "
                               f"rclpy's private wait set binding); supported: {_supported_text()}")
    return found


def _binding() -> Any:
    check_supported()
    from rclpy.impl.implementation_singleton import rclpy_implementation

    return rclpy_implementation


class RawTaker:
    """A daemon thread that takes every message of ``sinks`` (subscription, callback of the
    serialized bytes) as soon as it is there, on a wait set of just these subscriptions.

    The subscriptions belong in a callback group the executor never runs (``ros.polled.PolledGroup``).
    Construction raises UnsupportedRclpy on an rclpy it was not written against."""

    def __init__(self, context: Any, sinks: Sequence[tuple[Any, Callable[[bytes], None]]],
                 name: str = "raw-taker") -> None:
        self._impl = _binding()
        self._context = context
        self._sinks = [(sub.handle, sub.msg_type, cb) for sub, cb in sinks]
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self.error: BaseException | None = None

    def start(self) -> RawTaker:
        self._thread.start()
        return self

    def _run(self) -> None:
        sinks = self._sinks
        try:
            ws = self._impl.WaitSet(len(sinks), 0, 0, 0, 0, 0, self._context.handle)
            while not self._stop.is_set():
                ws.clear_entities()
                for handle, _typ, _cb in sinks:
                    ws.add_subscription(handle)
                ws.wait(_WAIT_NS)
                for handle, typ, cb in sinks:
                    while True:
                        got = handle.take_message(typ, True)
                        if got is None:
                            break
                        cb(got[0])
        except Exception as exc:  # the context shutting down under us ends the thread
            self.error = exc

    def stop(self, timeout: float = 2.0) -> None:
        """End the thread (idempotent); what the callbacks stored stays."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=timeout)
