"""Who may command a muscle: the decision logic of ``command_publishers`` (pure, no rclpy).

``command_publishers`` lists the node FQNs allowed to publish on the node's command
inputs; empty = anyone (no guard).  rclpy cannot say which publisher sent a sample (no
publisher GID in the message info), so a topic is trusted or not as a whole: while a
publisher of another node is on the graph of a command topic, the node takes nothing from
that topic (it holds the last accepted value, as for a stale input) and reports the
stranger; when the stranger leaves, the topic is trusted again.

The graph is read off the tick (``CommandGuard.observe`` from the rclpy adapter
``command_watch``, on a timer); the tick path is ``admits(key, matched)``: one dict look-up
and one comparison of the subscription's matched-publisher count with the count the last
graph check vetted.  A publisher that matches after the check changes the count, so its
samples are refused until the next check has seen who it is — even the very first sample.

A publisher whose node name the graph does not know yet (rmw's ``_NODE_NAME_UNKNOWN_``: its
endpoint was discovered before its node's participant info) blocks the topic at once but is
reported as a stranger only if it stays unnamed for ``unknown_grace_s``.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from enum import Enum

__all__ = ["UNKNOWN_NODE", "EventKind", "Publisher", "StrangerEvent", "TopicState", "CommandGuard", "node_fqn"]

UNKNOWN_NODE = "/_NODE_NAMESPACE_UNKNOWN_/_NODE_NAME_UNKNOWN_"      # rmw_dds_common's placeholder FQN


def node_fqn(namespace: str, name: str) -> str:
    """``/ns/name`` from a graph entry's node namespace and name."""
    return f"{namespace.rstrip('/')}/{name}"


class EventKind(str, Enum):
    APPEARED = "stranger_appeared"
    LEFT = "stranger_left"


@dataclass(frozen=True)
class Publisher:
    """One publisher on a command topic, as the graph shows it."""

    node: str                 # its node's FQN (UNKNOWN_NODE while the graph does not know it)
    gid: str                  # endpoint GID, hex

    @property
    def known(self) -> bool:
        return self.node != UNKNOWN_NODE and "_NODE_NAME_UNKNOWN_" not in self.node


@dataclass(frozen=True)
class StrangerEvent:
    kind: EventKind
    topic: str                # resolved topic name
    node: str                 # the stranger's node FQN (UNKNOWN_NODE if never named)
    gid: str
    time_s: float             # the caller's clock (monotonic) at the graph check

    def text(self) -> str:
        """One line for the log and the bag (``key=value`` fields after a sentence)."""
        what = ("takes no commands from this topic until it leaves" if self.kind is EventKind.APPEARED
                else "commands from this topic are taken again")
        return (f"{self.kind.value}: node={self.node} topic={self.topic} gid={self.gid} "
                f"(not in command_publishers); {what}")


@dataclass
class TopicState:
    """The guard's view of one command topic."""

    key: str                                # the caller's key (contract name, or <muscle>/<name>)
    topic: str                              # resolved name
    vetted: int = -1                        # matched count the last check found all allowed; -1: none
    strangers: dict[str, Publisher] = field(default_factory=dict)   # gid -> reported stranger
    unknown_since: dict[str, float] = field(default_factory=dict)   # gid -> first seen unnamed
    refused: int = 0                        # samples not taken because the topic was not vetted

    @property
    def blocked(self) -> bool:
        return self.vetted < 0


class CommandGuard:
    """The state of every guarded command topic of one node.

    ``topics``: key -> resolved topic name.  ``allowed``: the node FQNs of command_publishers
    (must not be empty: an empty list means no guard and no CommandGuard)."""

    def __init__(self, allowed: Iterable[str], topics: Mapping[str, str], unknown_grace_s: float = 2.0) -> None:
        self.allowed = frozenset(allowed)
        if not self.allowed:
            raise ValueError("CommandGuard needs at least one allowed node (empty command_publishers: no guard)")
        self.unknown_grace_s = unknown_grace_s
        self.topics: dict[str, TopicState] = {k: TopicState(k, name) for k, name in topics.items()}
        self._vetted: dict[str, int] = {k: -1 for k in topics}       # the tick path reads only this
        self.appeared = 0                    # stranger appearances reported, over the run
        self.left = 0

    # -- the tick path ---------------------------------------------------------------------
    def admits(self, key: str, matched: int) -> bool:
        """May a sample just taken from topic ``key`` be used?  ``matched``: the subscription's
        matched-publisher count read after taking it (so it counts the sample's publisher)."""
        if matched == self._vetted[key]:
            return True
        self.topics[key].refused += 1
        return False

    # -- the graph check (off the tick) -----------------------------------------------------
    def needs_check(self, key: str, matched: int) -> bool:
        """Whether topic ``key`` must be looked up in the graph now: its matched count differs from
        the vetted one, or unnamed publishers are waiting for their name."""
        st = self.topics[key]
        return matched != st.vetted or bool(st.unknown_since) or bool(st.strangers)

    def observe(self, key: str, matched_before: int, publishers: Sequence[Publisher], matched_after: int,
                now_s: float) -> list[StrangerEvent]:
        """Take one graph look-up of topic ``key``: ``publishers`` = the publishers of the topic's
        type on the graph, read between two reads of the matched count.  Returns the stranger
        events (appeared / left) since the last look-up and updates whether the topic is vetted."""
        st = self.topics[key]
        events: list[StrangerEvent] = []
        unknown = {p.gid: p for p in publishers if not p.known}
        for gid in list(st.unknown_since):
            if gid not in unknown:
                del st.unknown_since[gid]
        for gid in unknown:
            st.unknown_since.setdefault(gid, now_s)
        strangers = {p.gid: p for p in publishers if p.known and p.node not in self.allowed}
        for gid, since in st.unknown_since.items():          # unnamed for too long: a stranger
            if now_s - since >= self.unknown_grace_s:
                strangers[gid] = unknown[gid]
        for gid, p in strangers.items():
            old = st.strangers.get(gid)
            if old is None or old.node != p.node:          # new, or an unnamed one named at last
                events.append(StrangerEvent(EventKind.APPEARED, st.topic, p.node, gid, now_s))
                if old is None:
                    self.appeared += 1
                st.strangers[gid] = p
        for gid in [g for g in st.strangers if g not in strangers]:    # gone (or named, and allowed)
            p = st.strangers.pop(gid)
            events.append(StrangerEvent(EventKind.LEFT, st.topic, p.node, gid, now_s))
            self.left += 1
        # vetted: every matched publisher is one of the listed ones and all of them are allowed
        clean = not strangers and not unknown
        ok = clean and matched_before == matched_after and matched_after <= len(publishers)
        st.vetted = matched_after if ok else -1
        self._vetted[key] = st.vetted
        return events

    # -- reports ---------------------------------------------------------------------------
    def strangers(self) -> tuple[tuple[str, Publisher], ...]:
        """(topic, publisher) of every stranger now present, in topic order."""
        return tuple((st.topic, p) for st in self.topics.values() for p in st.strangers.values())

    def blocked_topics(self) -> tuple[str, ...]:
        return tuple(st.topic for st in self.topics.values() if st.blocked)

    def refused(self) -> int:
        return sum(st.refused for st in self.topics.values())

    def summary(self) -> str:
        """``/node@topic`` of each stranger present, comma-separated (for diagnostics)."""
        return ",".join(f"{p.node}@{topic}" for topic, p in self.strangers())
