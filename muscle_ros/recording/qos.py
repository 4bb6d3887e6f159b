"""Offered QoS profiles in the form rosbag2 (Jazzy, bag version 9) stores them.

In metadata.yaml (version 9) ``offered_qos_profiles`` is a YAML list of mappings with
string enums (``keep_last``, ``reliable``, ``volatile``, ``automatic``); in the MCAP
channel metadata the same list is stored as YAML text.  Durations are ``{sec, nsec}``;
"infinite" is RMW_DURATION_INFINITE = 9223372036 s + 854775807 ns.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from typing import Any, Iterable, Mapping, Sequence, Self

import yaml

from .errors import RecordingInputError

__all__ = [
    "History",
    "Reliability",
    "Durability",
    "Liveliness",
    "QosDuration",
    "QosProfile",
    "INFINITE",
    "UNSPECIFIED",
    "DEFAULT_QOS",
    "keep_last",
    "qos_to_dicts",
    "dump_qos_yaml",
    "parse_qos",
]


class _QosEnum(Enum):
    """String enum with the rmw integer codes (bag version 8 stored integers)."""

    @classmethod
    def parse(cls, value: object, field: str) -> Self:
        if isinstance(value, cls):
            return value
        if isinstance(value, bool):
            raise RecordingInputError(field, value, cls._allowed())
        if isinstance(value, int):
            for member in cls:
                if _INT_CODES[cls.__name__].get(member.value) == value:
                    return member
        if isinstance(value, str):
            try:
                return cls(value.strip().lower())
            except ValueError:
                pass
        raise RecordingInputError(field, value, cls._allowed())

    @property
    def code(self) -> int:
        """The rmw integer code (rmw/types.h; rclpy's policy enums use the same values)."""
        return _INT_CODES[type(self).__name__][self.value]

    @classmethod
    def _allowed(cls) -> str:
        return "one of " + ", ".join(m.value for m in cls) + " (or its rmw integer code)"


class History(_QosEnum):
    SYSTEM_DEFAULT = "system_default"
    KEEP_LAST = "keep_last"
    KEEP_ALL = "keep_all"
    UNKNOWN = "unknown"


class Reliability(_QosEnum):
    SYSTEM_DEFAULT = "system_default"
    RELIABLE = "reliable"
    BEST_EFFORT = "best_effort"
    UNKNOWN = "unknown"
    BEST_AVAILABLE = "best_available"


class Durability(_QosEnum):
    SYSTEM_DEFAULT = "system_default"
    TRANSIENT_LOCAL = "transient_local"
    VOLATILE = "volatile"
    UNKNOWN = "unknown"
    BEST_AVAILABLE = "best_available"


class Liveliness(_QosEnum):
    SYSTEM_DEFAULT = "system_default"
    AUTOMATIC = "automatic"
    MANUAL_BY_TOPIC = "manual_by_topic"
    UNKNOWN = "unknown"
    BEST_AVAILABLE = "best_available"


# rmw_qos_*_policy_e integer values (rmw/types.h, Jazzy).
_INT_CODES: dict[str, dict[str, int]] = {
    "History": {"system_default": 0, "keep_last": 1, "keep_all": 2, "unknown": 3},
    "Reliability": {"system_default": 0, "reliable": 1, "best_effort": 2, "unknown": 3,
                    "best_available": 4},
    "Durability": {"system_default": 0, "transient_local": 1, "volatile": 2, "unknown": 3,
                   "best_available": 4},
    "Liveliness": {"system_default": 0, "automatic": 1, "manual_by_topic": 3, "unknown": 4,
                   "best_available": 5},
}


@dataclass(frozen=True)
class QosDuration:
    sec: int
    nsec: int

    def __post_init__(self) -> None:
        for name in ("sec", "nsec"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise RecordingInputError(f"qos duration {name}", value, "an integer >= 0")

    @classmethod
    def from_ns(cls, ns: int) -> "QosDuration":
        return cls(ns // 1_000_000_000, ns % 1_000_000_000)

    @property
    def is_infinite(self) -> bool:
        return self == INFINITE

    def to_dict(self) -> dict[str, int]:
        return {"sec": self.sec, "nsec": self.nsec}

    @property
    def ns(self) -> int:
        return self.sec * 1_000_000_000 + self.nsec


INFINITE = QosDuration(9223372036, 854775807)
UNSPECIFIED = QosDuration(0, 0)
"""RMW_DURATION_UNSPECIFIED: the rmw's default (what an rclpy QoSProfile holds unless set)."""


@dataclass(frozen=True)
class QosProfile:
    history: History = History.KEEP_LAST
    depth: int = 10
    reliability: Reliability = Reliability.RELIABLE
    durability: Durability = Durability.VOLATILE
    deadline: QosDuration = INFINITE
    lifespan: QosDuration = INFINITE
    liveliness: Liveliness = Liveliness.AUTOMATIC
    liveliness_lease_duration: QosDuration = INFINITE
    avoid_ros_namespace_conventions: bool = False

    def __post_init__(self) -> None:
        if isinstance(self.depth, bool) or not isinstance(self.depth, int) or self.depth < 0:
            raise RecordingInputError("qos depth", self.depth, "an integer >= 0")

    def to_dict(self) -> dict[str, Any]:
        return {
            "history": self.history.value,
            "depth": self.depth,
            "reliability": self.reliability.value,
            "durability": self.durability.value,
            "deadline": self.deadline.to_dict(),
            "lifespan": self.lifespan.to_dict(),
            "liveliness": self.liveliness.value,
            "liveliness_lease_duration": self.liveliness_lease_duration.to_dict(),
            "avoid_ros_namespace_conventions": self.avoid_ros_namespace_conventions,
        }

    @classmethod
    def from_dict(cls, item: Mapping[str, Any]) -> "QosProfile":
        if not isinstance(item, Mapping):
            raise RecordingInputError("offered_qos_profiles[i]", item, "a mapping")

        def duration(key: str) -> QosDuration:
            value = item.get(key, INFINITE.to_dict())
            if not isinstance(value, Mapping) or set(value) != {"sec", "nsec"}:
                raise RecordingInputError(f"qos {key}", value, "a mapping {sec: int, nsec: int}")
            return QosDuration(value["sec"], value["nsec"])

        unknown = set(item) - set(cls().to_dict())
        if unknown:
            raise RecordingInputError("offered_qos_profiles keys", sorted(unknown),
                                      "keys among " + ", ".join(cls().to_dict()))
        avoid = item.get("avoid_ros_namespace_conventions", False)
        if not isinstance(avoid, bool):
            raise RecordingInputError("qos avoid_ros_namespace_conventions", avoid, "true or false")
        return cls(
            history=History.parse(item.get("history", "keep_last"), "qos history"),
            depth=item.get("depth", 10),
            reliability=Reliability.parse(item.get("reliability", "reliable"), "qos reliability"),
            durability=Durability.parse(item.get("durability", "volatile"), "qos durability"),
            deadline=duration("deadline"),
            lifespan=duration("lifespan"),
            liveliness=Liveliness.parse(item.get("liveliness", "automatic"), "qos liveliness"),
            liveliness_lease_duration=duration("liveliness_lease_duration"),
            avoid_ros_namespace_conventions=avoid,
        )


DEFAULT_QOS = QosProfile()


def keep_last(reliability: Reliability, depth: int, durability: Durability = Durability.VOLATILE) -> QosProfile:
    """KEEP_LAST ``depth`` with the given reliability and durability, every other policy the rmw
    default (unspecified durations, system-default liveliness: what ``rclpy.qos.QoSProfile(depth=...)``
    leaves them)."""
    return QosProfile(history=History.KEEP_LAST, depth=depth, reliability=reliability, durability=durability,
                      deadline=UNSPECIFIED, lifespan=UNSPECIFIED, liveliness=Liveliness.SYSTEM_DEFAULT,
                      liveliness_lease_duration=UNSPECIFIED)


def qos_to_dicts(profiles: Iterable[QosProfile]) -> list[dict[str, Any]]:
    return [p.to_dict() for p in profiles]


def dump_qos_yaml(profiles: Iterable[QosProfile]) -> str:
    """The YAML text rosbag2 stores in the ``offered_qos_profiles`` channel metadata
    (``[]`` for no publishers, as yaml-cpp dumps an empty sequence)."""
    dicts = qos_to_dicts(profiles)
    if not dicts:
        return "[]"
    return yaml.safe_dump(dicts, sort_keys=False, default_flow_style=False).rstrip("\n")


def parse_qos(value: "str | QosProfile | Mapping[str, Any] | Sequence[QosProfile] | Sequence[Mapping[str, Any]] | None"
              ) -> tuple[QosProfile, ...]:
    """Profiles from YAML text, one mapping, a list of mappings, QosProfile objects, or None
    (the default profile: reliable, volatile, keep_last 10)."""
    if value is None:
        return (DEFAULT_QOS,)
    if isinstance(value, QosProfile):
        return (value,)
    if isinstance(value, Mapping):  # one profile; missing keys take the defaults
        return (QosProfile.from_dict(value),)
    if isinstance(value, str):
        if not value.strip():
            return ()
        try:
            loaded = yaml.safe_load(value)
        except yaml.YAMLError as exc:
            raise RecordingInputError("offered_qos_profiles", value[:80],
                                      f"a YAML list of QoS mappings ({exc})") from None
        if not isinstance(loaded, list):
            raise RecordingInputError("offered_qos_profiles", value[:80], "a YAML list of QoS mappings")
        value = loaded
    out: list[QosProfile] = []
    for item in value:
        out.append(item if isinstance(item, QosProfile) else QosProfile.from_dict(item))
    return tuple(out)
