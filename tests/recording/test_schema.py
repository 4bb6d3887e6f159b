"""Schema text byte for byte as rosbag2 writes it, for every type the recorder can meet.

``rosbag2_full_text`` below is an independent port of rosbag2's
LocalMessageDefinitionSource::get_full_text for .msg files, read from
ros2/rosbag2 branch jazzy, commit 64717ee802a29b15acdcecd36f3f8ef286ad18b8,
rosbag2_cpp/src/rosbag2_cpp/message_definitions/local_message_definition_source.cpp:
MSG_FIELD_TYPE_REGEX, PRIMITIVE_TYPES, parse_msg_dependencies (a std::set of the field types
as written, a bare type prefixed with the file's package), delimiter() (80 '=' + "\\n" +
"MSG: " + the dependency name + "\\n") and append_recursive (the file text, then for each
new dependency "\\n" + delimiter + its text).
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest
import yaml

from muscle_ros.recording import definition_text
from repo_paths import REPO


# rosbag2_cpp, verbatim regexes and set
PACKAGE_TYPENAME_REGEX = re.compile(r"^([a-zA-Z0-9_]+)/(?:msg/|srv/)?([a-zA-Z0-9_]+)$")
MSG_FIELD_TYPE_REGEX = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
PRIMITIVE_TYPES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8",
                   "int16", "uint16", "int32", "uint32", "int64", "uint64", "string"}


def _delimiter(topic_type: str) -> str:
    return "=" * 80 + "\n" + "MSG: " + topic_type + "\n"


def _load(topic_type: str) -> tuple[str, list[str]]:
    m = PACKAGE_TYPENAME_REGEX.fullmatch(topic_type)
    assert m, topic_type
    package, name = m.group(1), m.group(2)
    # ament_index share dir: in these wheels sys.prefix/share
    text = (Path(sys.prefix) / "share" / package / "msg" / f"{name}.msg").read_bytes().decode("utf-8")
    deps = set()
    for t in MSG_FIELD_TYPE_REGEX.findall(text):
        if t in PRIMITIVE_TYPES:
            continue
        deps.add(t if "/" in t else package + "/" + t)
    return text, sorted(deps)          # std::set<std::string>: byte order


def rosbag2_full_text(root_type: str) -> str:
    seen: set[str] = set()

    def append_recursive(topic_type: str, depth: int) -> str:
        assert depth > 0, "Reached max recursion depth"
        text, deps = _load(topic_type)
        result = text
        for dep in deps:
            if dep not in seen:
                seen.add(dep)
                result += "\n" + _delimiter(dep) + append_recursive(dep, depth - 1)
        return result

    return append_recursive(root_type, 50)


def _contract_types() -> set[str]:
    out = set()
    for path in (REPO / "msgs_spec").glob("*.yaml"):
        data = yaml.safe_load(path.read_text())
        data = data or {}
        for t in data.get("topics", []) + (data.get("group") or {}).get("topics", []):
            out.add(t["type"])
    return out


# What the node, a group node, timed inputs and `muscle-ros record` of a muscle system meet
RECORDED = sorted({
    "geometry_msgs/msg/WrenchStamped", "sensor_msgs/msg/JointState", "std_msgs/msg/Float64",
    "std_msgs/msg/Float64MultiArray", "diagnostic_msgs/msg/DiagnosticArray",
    "geometry_msgs/msg/PointStamped", "rosgraph_msgs/msg/Clock",
} | _contract_types())


@pytest.mark.parametrize("msgtype", RECORDED)
def test_schema_text_is_byte_for_byte_rosbag2s(msgtype):
    ours = definition_text(msgtype)
    assert ours.encode("utf-8") == rosbag2_full_text(msgtype).encode("utf-8")


def test_dependency_headers_name_the_type_as_written():
    text = definition_text("std_msgs/msg/Float64MultiArray")
    heads = [line for line in text.splitlines() if line.startswith("MSG: ")]
    # std_msgs/MultiArrayLayout layout -> MultiArrayDimension[] dim (bare, same package)
    assert heads == ["MSG: std_msgs/MultiArrayLayout", "MSG: std_msgs/MultiArrayDimension"]
    assert "MSG: std_msgs/Header" in definition_text("geometry_msgs/msg/PointStamped")
    assert "/msg/" not in "".join(h for h in definition_text("sensor_msgs/msg/JointState").splitlines()
                                  if h.startswith("MSG: "))


def test_the_port_tells_the_old_spelling_apart():
    """The check can fail: the earlier spelling `MSG: pkg/msg/Type` differs from rosbag2's."""
    old = rosbag2_full_text("geometry_msgs/msg/WrenchStamped").replace(
        "MSG: std_msgs/Header", "MSG: std_msgs/msg/Header")
    assert old != definition_text("geometry_msgs/msg/WrenchStamped")
