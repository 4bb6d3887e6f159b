"""The ``muscle_ros`` metadata record a muscle node or group writes into its bags, defined once.

An MCAP metadata record is a string -> string map; structured values are JSON text.  The
writers (the muscle node and the group node, through their record sink) build a
``NodeRecord`` / ``GroupRecord`` and store ``to_record()``; the readers (re-simulation,
replay) use ``METADATA_NAME`` and ``MetaKey`` or ``read_node_record``.  A single node's
record has no ``kind``; a group's has ``kind: group``.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

from .errors import RecordingError

__all__ = ["METADATA_NAME", "GROUP_KIND", "GROUP_SECTION", "MetaKey", "NodeRecord", "GroupRecord",
           "json_value", "read_node_record"]

METADATA_NAME = "muscle_ros"
GROUP_KIND = "group"
GROUP_SECTION = "group"           # the msgs_spec section a group's topics come from


class MetaKey(StrEnum):
    NODE = "node"                                  # the node's fully qualified name
    KIND = "kind"                                  # "group" for a group node; absent for a single node
    PARAMETERS = "parameters"                      # JSON: the node's parameters (as ROS values)
    CHAIN = "chain"                                # JSON: the chain (single node)
    MODEL = "model"                                # JSON: the stepper's description (single node)
    MUSCLES = "muscles"                            # JSON: per muscle name, chain, solver, drive, parameters
    APPLIED_INPUT_LAYOUT = "applied_input_layout"  # JSON: {rows: muscle names, columns: applied_input names}
    RATE_HZ = "rate_hz"                            # JSON number (group)
    CONTRACT_SECTION = "contract_section"          # the msgs_spec section (group)
    CONTRACT_VERSION = "contract_version"          # msgs_spec version
    SOURCE = "source"                              # who wrote the record when not the node (muscle-ros record)


def _plain(record: Mapping[MetaKey, str]) -> dict[str, str]:
    return {k.value: v for k, v in record.items()}


def json_value(record: Mapping[str, str], key: "MetaKey | str") -> Any:
    """The JSON value of ``key`` in a muscle_ros record; RecordingError naming the key if absent or not JSON."""
    key = MetaKey(key)
    if key not in record:
        raise RecordingError(f"metadata {METADATA_NAME!r} has no {key.value!r} (keys: {sorted(record)})")
    try:
        return json.loads(record[key])
    except ValueError as exc:
        raise RecordingError(f"metadata {METADATA_NAME}.{key.value} is not JSON ({exc})") from None


def _text(record: Mapping[str, str], key: MetaKey) -> str:
    if key not in record:
        raise RecordingError(f"metadata {METADATA_NAME!r} has no {key.value!r} (keys: {sorted(record)})")
    return str(record[key])


@dataclass(frozen=True)
class NodeRecord:
    """A single muscle node's record: enough to re-simulate it from its applied_input."""

    node: str
    parameters: Mapping[str, Any]
    chain: Mapping[str, Any]
    model: Mapping[str, Any]
    contract_version: int

    def to_record(self) -> dict[str, str]:
        return _plain({MetaKey.NODE: self.node,
                MetaKey.PARAMETERS: json.dumps(dict(self.parameters)),
                MetaKey.CHAIN: json.dumps(dict(self.chain)),
                MetaKey.MODEL: json.dumps(dict(self.model), default=str),
                MetaKey.CONTRACT_VERSION: str(self.contract_version)})

    @classmethod
    def from_record(cls, record: Mapping[str, str]) -> NodeRecord:
        if record.get(MetaKey.KIND) == GROUP_KIND:
            raise RecordingError(f"metadata {METADATA_NAME}: a group record (kind {GROUP_KIND!r}), not a single node's")
        return cls(_text(record, MetaKey.NODE), json_value(record, MetaKey.PARAMETERS),
                   json_value(record, MetaKey.CHAIN), json_value(record, MetaKey.MODEL),
                   int(_text(record, MetaKey.CONTRACT_VERSION)))


@dataclass(frozen=True)
class GroupRecord:
    """A group node's record: every muscle's chain, solver, drive, parameters, and the layout of
    ``muscles/applied_input`` (rows = muscles, columns = applied_input names)."""

    node: str
    parameters: Mapping[str, Any]
    muscles: Sequence[Mapping[str, Any]]
    applied_columns: Sequence[str]
    rate_hz: float
    contract_version: int
    contract_section: str = field(default=GROUP_SECTION)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(str(m["name"]) for m in self.muscles)

    def to_record(self) -> dict[str, str]:
        return _plain({MetaKey.NODE: self.node, MetaKey.KIND: GROUP_KIND,
                MetaKey.PARAMETERS: json.dumps(dict(self.parameters)),
                MetaKey.MUSCLES: json.dumps([dict(m) for m in self.muscles]),
                MetaKey.APPLIED_INPUT_LAYOUT: json.dumps({"rows": list(self.names),
                                                          "columns": list(self.applied_columns)}),
                MetaKey.RATE_HZ: json.dumps(self.rate_hz),
                MetaKey.CONTRACT_SECTION: self.contract_section,
                MetaKey.CONTRACT_VERSION: str(self.contract_version)})

    @classmethod
    def from_record(cls, record: Mapping[str, str]) -> GroupRecord:
        if record.get(MetaKey.KIND) != GROUP_KIND:
            raise RecordingError(f"metadata {METADATA_NAME}.{MetaKey.KIND.value} is "
                                 f"{record.get(MetaKey.KIND)!r}, expected {GROUP_KIND!r}")
        muscles = json_value(record, MetaKey.MUSCLES)
        layout = json_value(record, MetaKey.APPLIED_INPUT_LAYOUT)
        out = cls(_text(record, MetaKey.NODE), json_value(record, MetaKey.PARAMETERS), muscles,
                  tuple(layout.get("columns", ())), float(json_value(record, MetaKey.RATE_HZ)),
                  int(_text(record, MetaKey.CONTRACT_VERSION)), _text(record, MetaKey.CONTRACT_SECTION))
        if list(layout.get("rows", ())) != list(out.names):
            raise RecordingError(f"metadata {METADATA_NAME}.{MetaKey.APPLIED_INPUT_LAYOUT.value} rows "
                                 f"{layout.get('rows')} are not the muscles {list(out.names)}")
        return out


def read_node_record(metadata: Mapping[str, Mapping[str, str]]) -> NodeRecord | GroupRecord | None:
    """The muscle_ros record of a bag's metadata (``BagReader.metadata``); None if it has none."""
    record = metadata.get(METADATA_NAME)
    if record is None:
        return None
    return GroupRecord.from_record(record) if record.get(MetaKey.KIND) == GROUP_KIND else NodeRecord.from_record(record)
