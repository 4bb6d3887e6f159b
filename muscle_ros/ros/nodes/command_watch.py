"""The rclpy side of ``command_publishers``: graph look-ups on a timer, the per-sample gate, the
log lines and the bag events of ``command_guard.CommandGuard`` (the decisions are made there).

Every ``CHECK_PERIOD_S`` (steady clock, in the executor, never in the tick) the watch reads
each guarded subscription's matched-publisher count (rmw, ~1 us) and looks the topic up in
the graph (``Node.get_publishers_info_by_topic``, ~0.1 ms) only when the count differs from
the vetted one, while an unnamed publisher waits for its name or a stranger is present, and
for a few topics in turn (``SWEEP_PER_CHECK``), so that one publisher leaving while another
joins (the count unchanged) is still seen within ``len(topics) / SWEEP_PER_CHECK`` checks.
The tick path is ``gate(key)``: one count read and one comparison per sample taken.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

import yaml
from rcl_interfaces.msg import Log
from rclpy.clock import Clock, ClockType

from .command_guard import CommandGuard, EventKind, Publisher, StrangerEvent, node_fqn
from ..contract import CONTRACT_FILE
from ..errors import ContractError

__all__ = ["CHECK_PERIOD_S", "SWEEP_PER_CHECK", "EVENTS", "CommandWatch", "diagnostic_values", "event_log",
           "recorded_type", "watch_commands"]

EVENTS = "events"            # msgs_spec ``recorded``: the bag topic of the run's events

CHECK_PERIOD_S = 0.1
SWEEP_PER_CHECK = 2          # topics looked up per check even when nothing seems to have changed


class CommandWatch:
    """Guard the command subscriptions ``entries`` = (key, subscription, type name) of ``node``."""

    def __init__(self, node: Any, allowed: Sequence[str], entries: Sequence[tuple[str, Any, str]],
                 on_event: Callable[[StrangerEvent], None] | None = None) -> None:
        self._node = node
        self._entries = tuple(entries)
        self.guard = CommandGuard(allowed, {key: sub.topic_name for key, sub, _t in entries})
        self._count = {key: sub.handle.get_publisher_count for key, sub, _t in entries}
        self._type = {key: typ for key, _s, typ in entries}
        self._on_event = on_event
        self._sweep = 0
        self.failed_checks = 0
        self.check(sweep_all=True)           # before the first tick: samples wait for this
        self._timer = node.create_timer(CHECK_PERIOD_S, self.check, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def gate(self, key: str) -> bool:
        """The tick path: may the sample just taken from ``key`` be used?"""
        return self.guard.admits(key, self._count[key]())

    def _publishers(self, name: str, typ: str) -> list[Publisher]:
        infos = self._node.get_publishers_info_by_topic(name)
        return [Publisher(node_fqn(i.node_namespace, i.node_name), bytes(i.endpoint_gid).hex())
                for i in infos if i.topic_type == typ]      # another type cannot match (counted apart)

    def check(self, sweep_all: bool = False) -> None:
        """One graph check (the timer's callback)."""
        guard = self.guard
        n = len(self._entries)
        sweep = set(range(n)) if sweep_all else {(self._sweep + j) % n for j in range(min(SWEEP_PER_CHECK, n))}
        self._sweep = (self._sweep + SWEEP_PER_CHECK) % max(n, 1)
        now = time.monotonic()
        for i, (key, sub, _typ) in enumerate(self._entries):
            try:
                before = self._count[key]()
                if i not in sweep and not guard.needs_check(key, before):
                    continue
                pubs = self._publishers(sub.topic_name, self._type[key])
                after = self._count[key]()
            except Exception:  # noqa: BLE001 - graph queries fail during shutdown; the topic stays as it was
                self.failed_checks += 1
                continue
            for ev in guard.observe(key, before, pubs, after, now):
                self._report(ev)

    def strangers(self) -> tuple[str, ...]:
        """``<node>@<topic>`` of every stranger present (for the diagnostics' health)."""
        return tuple(f"{p.node}@{topic}" for topic, p in self.guard.strangers())

    def diagnostic_values(self) -> dict[str, object]:
        """The ``command_*`` diagnostics keys."""
        g = self.guard
        return {"command_publishers": ",".join(sorted(g.allowed)),
                "command_strangers": g.summary(),
                "command_stranger_gids": ",".join(p.gid for _t, p in g.strangers()),
                "command_strangers_seen": g.appeared,
                "command_blocked_topics": ",".join(g.blocked_topics()),
                "command_refused_samples": g.refused()}

    def _report(self, ev: StrangerEvent) -> None:
        log = self._node.get_logger()
        if ev.kind is EventKind.APPEARED:
            log.error(ev.text())
        else:
            log.info(ev.text())
        if self._on_event is not None:
            self._on_event(ev)


def recorded_type(name: str = EVENTS) -> str:
    """The message type of msgs_spec's ``recorded`` topic ``name`` (ContractError if it has none)."""
    with open(CONTRACT_FILE) as fh:
        spec = yaml.safe_load(fh)
    for t in spec.get("recorded", ()):
        if t.get("name") == name:
            return str(t["type"])
    raise ContractError(f"msgs_spec has no recorded topic {name!r} (section 'recorded')")


def event_log(ev: StrangerEvent, logger: str, stamp_ns: int) -> Log:
    """The bag message of one stranger event (rcl_interfaces/msg/Log, as /rosout carries)."""
    msg = Log()
    msg.stamp.sec, msg.stamp.nanosec = divmod(int(stamp_ns), 1_000_000_000)
    msg.level = Log.ERROR if ev.kind is EventKind.APPEARED else Log.INFO
    msg.name = logger
    msg.msg = ev.text()
    msg.function = ev.kind.value
    return msg


def watch_commands(node: Any, allowed: Sequence[str], entries: Sequence[tuple[str, Any, str]],
                   private: bool) -> CommandWatch | None:
    """The watch of a node's command subscriptions (None when ``allowed`` is empty: anyone may
    command), its events written to the node's bag (``node.recorder``) on msgs_spec's ``events``."""
    if not allowed:
        return None
    typ = recorded_type(EVENTS)
    rec = node.recorder
    if rec is not None:
        rec.add_topic(EVENTS, node.resolve_topic_name(f"~/{EVENTS}" if private else EVENTS), typ)
    logger = node.get_logger().name

    def on_event(ev: StrangerEvent) -> None:
        sink = node.recorder
        if sink is not None:
            t = time.time_ns()
            sink.write_msg(EVENTS, event_log(ev, logger, node.get_clock().now().nanoseconds), t, t)

    return CommandWatch(node, allowed, entries, on_event)


def diagnostic_values(watch: CommandWatch | None) -> tuple[tuple[str, ...], dict[str, object]]:
    """(strangers present, the ``command_*`` keys) of a node's watch; without a watch: no
    strangers and ``command_publishers`` empty (anyone may command)."""
    if watch is None:
        return (), {"command_publishers": ""}
    return watch.strangers(), watch.diagnostic_values()
