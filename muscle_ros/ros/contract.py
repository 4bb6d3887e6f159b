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
from typing import Any, Callable, Mapping

import yaml

from .. import MSGS_SPEC_DIR
from ..recording.qos import QosProfile, keep_last
from ..recording.qos import Reliability as RecReliability
from .errors import ContractError

__all__ = [
    "Direction", "Reliability", "TopicWhen", "QosSpec", "TopicSpec", "ServiceSpec", "Contract",
    "load_contract", "CONTRACT_FILE", "message_class", "contract_from_dict",
    "load_group_contract", "role", "require_outputs",
    "FLOAT64", "APPLIED_INPUT", "JOINT_STATES", "STAMPED_SUFFIX", "DIAGNOSTICS", "EMG",
    "INPUT_TOPICS", "OUTPUT_TOPICS", "APPLIED_NAMES",
    "GROUP_INPUT_ROLES", "GROUP_INPUT_TOPICS", "GROUP_OUTPUT_ROLES", "GROUP_OUTPUT_TOPICS",
]

CONTRACT_FILE = MSGS_SPEC_DIR / "topics.yaml"


class Direction(str, Enum):
    IN = "in"
    OUT = "out"


class Reliability(str, Enum):
    RELIABLE = "reliable"
    BEST_EFFORT = "best_effort"


class TopicWhen(str, Enum):
    """Which nodes have the topic: every node, only a node with joint-space muscles, or only a
    node with a muscle whose chain has geometry (lengths; every preset form has it)."""

    ALWAYS = "always"
    JOINT_SPACE = "joint_space"
    GEOMETRY = "geometry"


@dataclass(frozen=True)
class QosSpec:
    reliability: Reliability
    depth: int

    def to_profile(self) -> QosProfile:
        """The profile in the recording layer's (rosbag2's) form: KEEP_LAST ``depth``, VOLATILE,
        the rest the rmw default."""
        rel = RecReliability.RELIABLE if self.reliability is Reliability.RELIABLE else RecReliability.BEST_EFFORT
        return keep_last(rel, self.depth)

    def to_rclpy(self) -> Any:
        """The rclpy QoSProfile (``ros.qos.to_rclpy`` of ``to_profile``)."""
        from .qos import to_rclpy          # rclpy only when a node asks

        return to_rclpy(self.to_profile())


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

    def per_tick_outputs(self) -> tuple[TopicSpec, ...]:
        """The outputs published once per tick (no ``rate_hz``)."""
        return tuple(t for t in self.outputs() if t.rate_hz is None)

    def periodic_outputs(self) -> tuple[TopicSpec, ...]:
        """The outputs published at their own ``rate_hz`` (/diagnostics)."""
        return tuple(t for t in self.outputs() if t.rate_hz is not None)

    def by_role(self, name: str, direction: Direction | None = None) -> TopicSpec:
        """The topic whose role (last name segment, see ``role``) is ``name``."""
        found = [t for t in self.topics if role(t) == name and (direction is None or t.direction is direction)]
        if len(found) != 1:
            raise ContractError(f"msgs_spec: expected one topic with role {name!r}, found "
                                f"{[t.name for t in found]} (topics: {', '.join(t.name for t in self.topics)})")
        return found[0]

    def for_node(self, joint_space: bool = False, geometry: bool = True) -> "Contract":
        """The topics a node has: all ``always`` ones, plus the joint-space ones if it has joints and
        the geometry ones (``lengths``) if a muscle has geometry (the default: every preset does)."""
        keep = ({TopicWhen.ALWAYS} | ({TopicWhen.JOINT_SPACE} if joint_space else set())
                | ({TopicWhen.GEOMETRY} if geometry else set()))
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


def _read_spec(path: str | Path) -> Any:
    p = Path(path)
    if not p.is_file():
        raise ContractError(f"msgs_spec file not found: {p}")
    with p.open() as fh:
        return yaml.safe_load(fh)


@lru_cache(maxsize=4)
def load_contract(path: str | Path = CONTRACT_FILE) -> Contract:
    """Read msgs_spec/topics.yaml (cached)."""
    return contract_from_dict(_read_spec(path))


@lru_cache(maxsize=4)
def load_group_contract(path: str | Path = CONTRACT_FILE) -> Contract:
    """The group node's contract: the ``group:`` section of msgs_spec/topics.yaml (cached)."""
    return contract_from_dict(_read_spec(path), "group")


def role(topic: TopicSpec) -> str:
    """A group topic's role: the last segment of its name (``muscles/state`` -> ``state``)."""
    return topic.name.rsplit("/", 1)[-1]


def message_class(type_name: str) -> type:
    """The Python class of ``pkg/msg/Type`` or ``pkg/srv/Type``."""
    pkg, kind, name = type_name.split("/")
    module = importlib.import_module(f"{pkg}.{kind}")
    return getattr(module, name)


def require_outputs(contract: Contract, per_tick: Mapping[str, type], periodic: Mapping[str, type], node: str,
                    key: Callable[[TopicSpec], str] = lambda t: t.name) -> None:
    """Refuse a contract whose outputs are not exactly what ``node`` publishes.

    ``per_tick``/``periodic``: key (``key(topic)``: its name, or its role) -> message class of the
    outputs the node publishes every tick / on its diagnostics timer.  A contract output the node
    has no code for would be a publisher that never publishes: ContractError naming it; the
    same for an output the node publishes that the contract lacks, or a type that differs."""
    for when, want, topics in (("every tick", per_tick, contract.per_tick_outputs()),
                               ("at rate_hz", periodic, contract.periodic_outputs())):
        have = {key(t): t for t in topics}
        unknown = sorted(t.name for k, t in have.items() if k not in want)
        if unknown:
            raise ContractError(f"msgs_spec output {', '.join(unknown)}: the {node} has no code to publish it "
                                f"(it publishes {when}: {', '.join(sorted(want)) or 'nothing'}); remove it from "
                                "msgs_spec/topics.yaml or implement it")
        missing = sorted(set(want) - set(have))
        if missing:
            raise ContractError(f"msgs_spec has no output {', '.join(missing)} that the {node} publishes {when} "
                                f"(msgs_spec outputs {when}: {', '.join(t.name for t in topics) or 'none'})")
        for k, t in have.items():
            if message_class(t.type) is not want[k]:
                raise ContractError(f"msgs_spec output {t.name}: type {t.type}, but the {node} publishes "
                                    f"{want[k].__module__}.{want[k].__name__}")


FLOAT64 = "std_msgs/msg/Float64"
APPLIED_INPUT = "applied_input"          # the output whose joint_names are the applied-input row

_SINGLE = load_contract()
_GROUP = load_group_contract()

INPUT_TOPICS: tuple[str, ...] = tuple(t.name for t in _SINGLE.inputs() if t.type == FLOAT64)
"""The single node's Float64 inputs, in contract order (= the model input channels)."""
OUTPUT_TOPICS: tuple[str, ...] = tuple(t.name for t in _SINGLE.for_node().per_tick_outputs())
"""The outputs every single node publishes each tick (joint-space ones not included)."""
APPLIED_NAMES: tuple[str, ...] = _SINGLE.topic(APPLIED_INPUT).joint_names
"""The row of ``applied_input``: the inputs a step used, then drive code and step index."""
JOINT_STATES: str = next(t.name for t in _SINGLE.inputs() if t.when is TopicWhen.JOINT_SPACE)
"""The joint-space input (angles in; x_0(q) to the displacement channel)."""
DIAGNOSTICS: str = _SINGLE.periodic_outputs()[0].name
"""The diagnostics output (published on the diagnostics timer, not per tick)."""
EMG = "emg"                              # the raw EMG input (role): blocks into the envelope, not a channel
STAMPED_SUFFIX = "_stamped"              # a PointStamped input <input>_stamped feeds the channel <input>
GROUP_INPUT_TOPICS: tuple[str, ...] = tuple(t.name for t in _GROUP.inputs() if t.relative and role(t) != EMG)
"""The group node's array command inputs (``muscles/<input>``; the EMG blocks are not commands)."""
GROUP_INPUT_ROLES: tuple[str, ...] = tuple(role(t) for t in _GROUP.inputs() if t.relative and role(t) != EMG)
GROUP_OUTPUT_TOPICS: tuple[str, ...] = tuple(t.name for t in _GROUP.for_node().per_tick_outputs())
"""The outputs every group node publishes each tick (joint-space ones not included)."""
GROUP_OUTPUT_ROLES: tuple[str, ...] = tuple(role(t) for t in _GROUP.for_node().per_tick_outputs())

if not set(INPUT_TOPICS) <= set(APPLIED_NAMES) or GROUP_INPUT_ROLES != INPUT_TOPICS:
    raise ContractError(f"msgs_spec: {APPLIED_INPUT}.joint_names {list(APPLIED_NAMES)} must name every Float64 "
                        f"input {list(INPUT_TOPICS)}, and the group inputs {list(GROUP_INPUT_ROLES)} be the same")
