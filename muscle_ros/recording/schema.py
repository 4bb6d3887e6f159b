"""Message definitions from ``sys.prefix/share/<pkg>/msg/<Type>.msg``.

``definition_text`` builds the ``ros2msg`` schema text the way rosbag2's
LocalMessageDefinitionSource does (rosbag2_cpp/src/rosbag2_cpp/message_definitions/
local_message_definition_source.cpp, Jazzy): the type's .msg file verbatim, then every
dependency once (depth first; the dependencies of each file as a sorted set of the type
names *as written in the field*, a bare ``Type`` prefixed with the file's package), each
preceded by a line of 80 ``=`` and a line ``MSG: <name as written>`` — ``MSG:
std_msgs/Header`` for ``std_msgs/Header header``.  Foxglove's parser
(@foxglove/rosmsg) matches that name exactly and drops a topic whose schema says
``MSG: std_msgs/msg/Header``.

``parse_fields`` gives the field layout used by the CDR code (cdr.py).
"""

from __future__ import annotations

import json
import re
import sys
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from .errors import SchemaError

__all__ = [
    "PRIMITIVE_SIZES",
    "Field",
    "share_dir",
    "normalize_type",
    "msg_path",
    "msg_text",
    "parse_fields",
    "definition_text",
    "type_hash",
]

DELIMITER = "=" * 80

# CDR size (= alignment) of each primitive; strings are handled separately.
PRIMITIVE_SIZES: dict[str, int] = {
    "bool": 1, "byte": 1, "char": 1, "int8": 1, "uint8": 1,
    "int16": 2, "uint16": 2,
    "int32": 4, "uint32": 4, "float32": 4,
    "int64": 8, "uint64": 8, "float64": 8,
}
STRING_TYPES = ("string", "wstring")
_NAME = r"[A-Za-z][A-Za-z0-9_]*"
_TYPE_RE = re.compile(rf"^({_NAME})(?:/(?:msg/)?({_NAME}))?$")
_FIELD_RE = re.compile(
    r"^(?P<type>[A-Za-z0-9_/]+)(?P<strbound><=\d+)?(?P<array>\[(?P<bound><=)?(?P<len>\d*)\])?"
    r"\s+(?P<name>[A-Za-z][A-Za-z0-9_]*)(?P<rest>.*)$")
# rosbag2's MSG_FIELD_TYPE_REGEX: the first word of a line, optionally followed by [..].
_DEP_RE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
# rosbag2's PRIMITIVE_TYPES (no wstring: rosbag2 would take it for a message type).
_DEP_PRIMITIVES = frozenset(("bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16",
                             "uint16", "int32", "uint32", "int64", "uint64", "string"))


@dataclass(frozen=True)
class Field:
    name: str
    type: str            # primitive name, "string"/"wstring", or normalized "pkg/msg/Type"
    is_array: bool       # sequence or fixed array
    fixed_len: int | None  # N for T[N]; None for sequences T[] / T[<=N] and scalars

    @property
    def is_primitive(self) -> bool:
        return self.type in PRIMITIVE_SIZES

    @property
    def is_string(self) -> bool:
        return self.type in STRING_TYPES


def share_dir() -> Path:
    return Path(sys.prefix) / "share"


def normalize_type(name: str, package: str | None = None) -> str:
    """``pkg/Type``, ``pkg/msg/Type`` or (with ``package``) ``Type`` -> ``pkg/msg/Type``."""
    m = _TYPE_RE.match(name.strip())
    if not m:
        raise SchemaError(f"message type {name!r} is invalid: expected pkg/msg/Type")
    if m.group(2) is None:
        if package is None:
            raise SchemaError(f"message type {name!r} is invalid: expected pkg/msg/Type")
        return f"{package}/msg/{m.group(1)}"
    return f"{m.group(1)}/msg/{m.group(2)}"


def msg_path(msgtype: str) -> Path:
    pkg, _, name = normalize_type(msgtype).split("/")
    return share_dir() / pkg / "msg" / f"{name}.msg"


@lru_cache(maxsize=None)
def msg_text(msgtype: str) -> str:
    path = msg_path(msgtype)
    try:
        return path.read_text(encoding="utf-8")
    except OSError as exc:
        raise SchemaError(f"no definition for message type {msgtype!r}: cannot read {path} ({exc.strerror})") from None


def _strip_comment(line: str) -> str:
    # '#' inside a string default value is rare in message files; the common interfaces have none.
    return line.split("#", 1)[0].strip()


@lru_cache(maxsize=None)
def parse_fields(msgtype: str) -> tuple[Field, ...]:
    msgtype = normalize_type(msgtype)
    package = msgtype.split("/")[0]
    fields: list[Field] = []
    for lineno, raw in enumerate(msg_text(msgtype).splitlines(), 1):
        line = _strip_comment(raw)
        if not line:
            continue
        m = _FIELD_RE.match(line)
        if not m:
            raise SchemaError(f"{msg_path(msgtype)}:{lineno}: cannot parse {raw!r}")
        rest = m.group("rest").strip()
        if rest.startswith("="):
            continue  # constant
        ftype = m.group("type")
        if ftype not in PRIMITIVE_SIZES and ftype not in STRING_TYPES:
            if ftype == "Header":
                ftype = "std_msgs/msg/Header"
            else:
                ftype = normalize_type(ftype, package)
        is_array = m.group("array") is not None
        fixed: int | None = None
        if is_array and not m.group("bound") and m.group("len"):
            fixed = int(m.group("len"))
        fields.append(Field(m.group("name"), ftype, is_array, fixed))
    return tuple(fields)


def _dependencies(name: str) -> list[str]:
    """The dependency names of one .msg file as rosbag2 spells them (sorted, as written)."""
    package = normalize_type(name).split("/")[0]
    deps: set[str] = set()
    for word in _DEP_RE.findall(msg_text(name)):
        if word in _DEP_PRIMITIVES:
            continue
        deps.add(word if "/" in word else f"{package}/{word}")
    return sorted(deps)


@lru_cache(maxsize=None)
def definition_text(msgtype: str) -> str:
    """The complete ``ros2msg`` definition of ``msgtype`` with its dependencies."""
    root = normalize_type(msgtype)
    seen: set[str] = set()

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise SchemaError(f"recursion too deep resolving the definition of {root}")
        out = msg_text(name)
        for dep in _dependencies(name):
            if dep not in seen:
                seen.add(dep)
                out += f"\n{DELIMITER}\nMSG: {dep}\n" + append(dep, depth - 1)
        return out

    return append(root, 50)


@lru_cache(maxsize=None)
def type_hash(msgtype: str) -> str:
    """RIHS01 type description hash from the .json rosidl installs beside the .msg ('' if absent)."""
    path = msg_path(msgtype).with_suffix(".json")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return ""
    root = normalize_type(msgtype)
    for item in data.get("type_hashes", []):
        if item.get("type_name") == root:
            return str(item.get("hash_string", ""))
    return ""
