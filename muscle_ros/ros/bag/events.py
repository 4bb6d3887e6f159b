"""Events as the bag and every ROS tool see them: a reset, a drive change, new limits, a
/clock that jumped back (``ticking``), a stranger on a command topic (``command_watch``).

Each event goes on the commands' timeline (``timeline.Timeline``: applied at its receive time
+ input_delay) and is published and recorded as

- a ``diagnostic_msgs/DiagnosticStatus`` named ``<node fqn>: event`` on ``/diagnostics``
  (header stamp = the receive time; keys ``kind``, ``request_time_ns``, ``apply_time_ns`` and
  the event's own: ``muscles`` for a group's reset, the changed ``<name>``s), so a live monitor,
  Foxglove's diagnostics panel and a bag reader see what happened when;
- for a parameter change also the ``rcl_interfaces/msg/ParameterEvent`` that rclpy itself
  publishes on ``/parameter_events`` (as ``ros2 bag record /parameter_events`` would keep it),
  written into the node's bag.

Why a diagnostic status for resets rather than the ``~/reset/_service_event`` of service
introspection: rosbag2 (Jazzy, rosbag2_cpp local_message_definition_source.cpp) looks up a
type's definition as ``share/<pkg>/<ns>/<Type>.msg`` or ``.idl``; for ``std_srvs/srv/Trigger_Event``
neither file exists (only Trigger.srv/.idl), so the bag would hold it with an empty schema,
which Foxglove cannot decode.  ``muscle-ros replay`` reads both kinds back and re-issues them.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from enum import Enum
from typing import Any

__all__ = ["EVENT_SUFFIX", "PARAMETER_EVENTS", "EventKey", "event_array", "parameter_event"]

EVENT_SUFFIX = ": event"              # DiagnosticStatus.name = "<node fqn>: event"
PARAMETER_EVENTS = "/parameter_events"


class EventKey(str, Enum):
    """The keys an event status carries besides its own."""

    KIND = "kind"
    REQUEST = "request_time_ns"
    APPLY = "apply_time_ns"


def event_array(node_fqn: str, kind: str, message: str, request_ns: int, apply_ns: int,
                values: Mapping[str, object] = {}, level: int = 0) -> Any:
    """A DiagnosticArray with the one status ``<node_fqn>: event`` (``level``: OK; a clock jump
    is WARN), stamped ``request_ns``."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    st = DiagnosticStatus()
    st.level = bytes([level])
    st.name = node_fqn + EVENT_SUFFIX
    st.message = message
    st.hardware_id = kind
    kv = {EventKey.KIND.value: kind, EventKey.REQUEST.value: request_ns, EventKey.APPLY.value: apply_ns,
          **values}
    st.values = [KeyValue(key=str(k), value=str(v)) for k, v in kv.items()]
    arr = DiagnosticArray()
    arr.header.stamp.sec, arr.header.stamp.nanosec = divmod(int(request_ns), 1_000_000_000)
    arr.status = [st]
    return arr


def parameter_event(node_fqn: str, parameters: Iterable[Any], request_ns: int) -> Any:
    """The ParameterEvent rclpy publishes for changed ``parameters`` (rclpy Parameter objects)."""
    from rcl_interfaces.msg import ParameterEvent

    ev = ParameterEvent()
    ev.stamp.sec, ev.stamp.nanosec = divmod(int(request_ns), 1_000_000_000)
    ev.node = node_fqn
    ev.changed_parameters = [p.to_parameter_msg() for p in parameters]
    return ev
