"""The topic contract of msgs_spec/topics.yaml as typed, frozen data.

The node builds its publishers, subscriptions and service from this; the
tests compare it with docs/contract.md and with a running node's graph.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from enum import Enum
from functools import lru_cache
from pathlib import Path
from typing import Any, Mapping

import yaml

from .. import MSGS_SPEC_DIR
from .errors import ContractError

__all__ = [
    "Direction", "Reliability", "TopicWhen", "QosSpec", "TopicSpec", "ServiceSpec", "Contract",
    "load_contract", "CONTRACT_FILE", "message_class", "INPUT_TOPICS", "OUTPUT_TOPICS",
    "load_group_contract", "GROUP_OUTPUT_ROLES", "role",
]

CONTRACT_FILE = MSGS_SPEC_DIR / "topics.yaml"


class Direction(str, Enum):
    IN = "in"
    OUT = "out"


class Reliability(str, Enum):
    RELIABLE = "reliable"
    BEST_EFFORT = "best_effort"


class TopicWhen(str, Enum):
    """Which nodes have the topic: every node, or only a node with joint-space muscles."""

    ALWAYS = "always"
    JOINT_SPACE = "joint_space"


@dataclass(frozen=True)
class QosSpec:
    reliability: Reliability
    depth: int

    def to_rclpy(self) -> Any:
        """The rclpy QoSProfile (KEEP_LAST, VOLATILE)."""
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

        rel = (ReliabilityPolicy.RELIABLE if self.reliability is Reliability.RELIABLE
               else ReliabilityPolicy.BEST_EFFORT)
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=self.depth, reliability=rel,
                          durability=DurabilityPolicy.VOLATILE)


@dataclass(frozen=True)
class TopicSpec:
    name: str
    direction: Direction
    type: str                       # pkg/msg/Type
    qos: QosSpec
    fields: Mapping[str, Mapping[str, Any]]
    joint_names: tuple[str, ...] = ()
    rate_hz: float | None = None    # None: once per tick
    when: TopicWhen = TopicWhen.ALWAYS

    @property
    def relative(self) -> bool:
        return not self.name.startswith("/")

    def ros_name(self, private: bool = False) -> str:
        """The name the node uses: as given, or private ('~/name') for relative topics."""
        return f"~/{self.name}" if private and self.relative else self.name

    def resolved(self, namespace: str, node: str, private: bool = False) -> str:
        """The fully qualified name for a node ``node`` in ``namespace``."""
        if not self.relative:
            return self.name
        base = namespace.rstrip("/") + ("/" + node if private else "")
        return f"{base}/{self.name}"


@dataclass(frozen=True)
class ServiceSpec:
    name: str
    type: str
    meaning: str


@dataclass(frozen=True)
class Contract:
    version: int
    topics: tuple[TopicSpec, ...]
    services: tuple[ServiceSpec, ...]

    def topic(self, name: str) -> TopicSpec:
        for t in self.topics:
            if t.name == name:
                return t
        raise ContractError(f"msgs_spec has no topic {name!r} (has: {', '.join(t.name for t in self.topics)})")

    def inputs(self) -> tuple[TopicSpec, ...]:
        return tuple(t for t in self.topics if t.direction is Direction.IN)

    def outputs(self) -> tuple[TopicSpec, ...]:
        return tuple(t for t in self.topics if t.direction is Direction.OUT)

    def for_node(self, joint_space: bool = False) -> "Contract":
        """The topics a node has: all ``always`` ones, plus the joint-space ones if it has joints."""
        keep = {TopicWhen.ALWAYS} | ({TopicWhen.JOINT_SPACE} if joint_space else set())
        return Contract(self.version, tuple(t for t in self.topics if t.when in keep), self.services)


_TOPIC_KEYS = {"name", "direction", "type", "qos", "fields", "joint_names", "rate_hz", "when"}


def _qos(name: str, d: Any) -> QosSpec:
    if not isinstance(d, Mapping):
        raise ContractError(f"qos profile {name!r}: expected a mapping")
    try:
        rel = Reliability(str(d["reliability"]))
    except (KeyError, ValueError):
        raise ContractError(f"qos profile {name!r}: reliability must be one of "
                            f"{', '.join(r.value for r in Reliability)}") from None
    if d.get("history", "keep_last") != "keep_last" or d.get("durability", "volatile") != "volatile":
        raise ContractError(f"qos profile {name!r}: only keep_last/volatile are supported")
    depth = d.get("depth")
    if not isinstance(depth, int) or isinstance(depth, bool) or depth < 1:
        raise ContractError(f"qos profile {name!r}: depth must be an integer >= 1")
    return QosSpec(rel, depth)


def contract_from_dict(data: Mapping[str, Any], section: str = "") -> Contract:
    if not isinstance(data, Mapping) or "topics" not in data:
        raise ContractError("msgs_spec: expected a mapping with 'topics'")
    profiles = {k: _qos(k, v) for k, v in dict(data.get("qos", {})).items()}
    if section:                       # e.g. 'group': its own topics/services, the file's QoS profiles
        if not isinstance(data.get(section), Mapping) or "topics" not in data[section]:
            raise ContractError(f"msgs_spec: no '{section}' section with 'topics'")
        data = data[section]
    topics = []
    for i, t in enumerate(data["topics"]):
        unknown = set(t) - _TOPIC_KEYS
        if unknown:
            raise ContractError(f"topics[{i}]: unknown keys {sorted(unknown)} (allowed: {sorted(_TOPIC_KEYS)})")
        try:
            direction = Direction(t["direction"])
        except (KeyError, ValueError):
            raise ContractError(f"topics[{i}] ({t.get('name')}): direction must be 'in' or 'out'") from None
        qname = t.get("qos")
        if qname not in profiles:
            raise ContractError(f"topics[{i}] ({t.get('name')}): qos {qname!r} is not one of {sorted(profiles)}")
        try:
            when = TopicWhen(str(t.get("when", TopicWhen.ALWAYS.value)))
        except ValueError:
            raise ContractError(f"topics[{i}] ({t.get('name')}): when must be one of "
                                f"{', '.join(w.value for w in TopicWhen)}") from None
        typ = str(t.get("type", ""))
        if typ.count("/") != 2 or "/msg/" not in typ:
            raise ContractError(f"topics[{i}]: type {typ!r} is not pkg/msg/Type")
        topics.append(TopicSpec(
            name=str(t["name"]), direction=direction, type=typ, qos=profiles[qname],
            fields={str(k): dict(v) for k, v in dict(t.get("fields", {})).items()},
            joint_names=tuple(str(n) for n in t.get("joint_names", ())),
            rate_hz=float(t["rate_hz"]) if "rate_hz" in t else None, when=when))
    services = tuple(ServiceSpec(str(s["name"]), str(s["type"]), str(s.get("meaning", "")))
                     for s in data.get("services", ()))
    names = [t.name for t in topics]
    if len(set(names)) != len(names):
        raise ContractError("msgs_spec: repeated topic name")
    return Contract(int(data.get("version", 1)), tuple(topics), services)


@lru_cache(maxsize=4)
def load_contract(path: str | Path = CONTRACT_FILE) -> Contract:
    """Read msgs_spec/topics.yaml (cached)."""
    p = Path(path)
    if not p.is_file():
        raise ContractError(f"msgs_spec file not found: {p}")
    with p.open() as fh:
        return contract_from_dict(yaml.safe_load(fh))


@lru_cache(maxsize=4)
def load_group_contract(path: str | Path = CONTRACT_FILE) -> Contract:
    """The group node's contract: the ``group:`` section of msgs_spec/topics.yaml (cached)."""
    p = Path(path)
    if not p.is_file():
        raise ContractError(f"msgs_spec file not found: {p}")
    with p.open() as fh:
        return contract_from_dict(yaml.safe_load(fh), "group")


def role(topic: TopicSpec) -> str:
    """A group topic's role: the last segment of its name (``muscles/state`` -> ``state``)."""
    return topic.name.rsplit("/", 1)[-1]


def message_class(type_name: str) -> type:
    """The Python class of ``pkg/msg/Type`` or ``pkg/srv/Type``."""
    pkg, kind, name = type_name.split("/")
    module = importlib.import_module(f"{pkg}.{kind}")
    return getattr(module, name)


INPUT_TOPICS = ("external_force", "activation", "insertion_displacement")
OUTPUT_TOPICS = ("contractile_force", "origin_force", "surface_points", "applied_input")
GROUP_OUTPUT_ROLES = ("state", "origin_force", "surface_points", "applied_input")
