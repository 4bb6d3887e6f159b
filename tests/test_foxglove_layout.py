"""The Foxglove layouts in config/foxglove/ against Foxglove's layout format and our contract.

Format as Foxglove Studio's source defines it (foxglove/studio, packages/studio-base/src):
context/CurrentLayoutContext/actions.ts `LayoutData` {configById, layout (a react-mosaic
tree: {direction: row|column, first, second, splitPercentage?} with panel ids
"<PanelType>!<id>" as leaves), globalVariables, userNodes}; panels/Plot/types.ts
`PlotConfig` {title?, paths, showLegend, isSynced, showTooltips, xAxisVal:
timestamp|index|custom|currentCustom, minYValue?, maxYValue?}; panels/Plot/internalTypes.ts
`PlotPath` {value, enabled, label?, color?, timestampMethod: receiveTime|headerStamp};
DiagnosticSummary's {minLevel, pinnedIds, topicToRender, hardwareIdFilter, sortByLevel?}.
Every plotted message path must name a topic of msgs_spec/topics.yaml (the single node's
topics in the root namespace; the group's under /arm/muscles as config/arm_group.yaml runs
it) and a field chain that exists in that topic's message type.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
import yaml

from muscle_ros.recording.schema import parse_fields

REPO = Path(__file__).resolve().parents[1]
LAYOUTS = REPO / "config" / "foxglove"
TOP_KEYS = {"configById", "layout", "globalVariables", "userNodes"}
PLOT_KEYS = {"title", "paths", "minYValue", "maxYValue", "showLegend", "isSynced", "showTooltips",
             "xAxisVal", "xAxisPath", "followingViewWidth"}
PLOT_REQUIRED = {"paths", "showLegend", "isSynced", "showTooltips", "xAxisVal"}
PATH_KEYS = {"value", "enabled", "color", "label", "timestampMethod", "showLine"}
DIAG_KEYS = {"minLevel", "pinnedIds", "topicToRender", "hardwareIdFilter", "sortByLevel", "secondsUntilStale"}
# /topic.field.field[3] or [:]  (Foxglove message path syntax, without filters)
MESSAGE_PATH = re.compile(r"^(?P<topic>/[A-Za-z0-9_/]+?)(?P<fields>(?:\.[A-Za-z_][A-Za-z0-9_]*(?:\[(?:\d+|:)\])?)+)$")

# The group's aggregated outputs, used until msgs_spec/ has its `group:` section
GROUP_FALLBACK = {f"muscles/{n}": "sensor_msgs/msg/JointState"
                  for n in ("state", "origin_force", "surface_points", "applied_input")}
ARM_MUSCLES = 4   # config/arm_group.yaml: biceps, triceps, brachialis, deltoid


def _contract() -> tuple[dict[str, str], dict[str, str], dict[str, int]]:
    data = yaml.safe_load((REPO / "msgs_spec" / "topics.yaml").read_text())
    single = {t["name"]: t["type"] for t in data["topics"]}
    group_topics = (data.get("group") or {}).get("topics")
    group = {t["name"]: t["type"] for t in group_topics} if group_topics else dict(GROUP_FALLBACK)
    joints = {t["name"]: len(t["joint_names"]) for t in data["topics"] if "joint_names" in t}
    return single, group, joints


def _topics(layout: str) -> tuple[dict[str, str], int | None]:
    """Topic -> type for a layout, and the length of applied_input.position (None: unknown)."""
    single, group, joints = _contract()
    if layout == "muscle_node":
        return {("/" + n).replace("//", "/"): t for n, t in single.items()}, joints["applied_input"]
    names = {f"/arm/{n}": t for n, t in group.items()}
    names["/diagnostics"] = single["/diagnostics"]
    return names, joints["applied_input"] * ARM_MUSCLES


def _check_fields(msgtype: str, fields: str) -> None:
    """Walk `.a.b[3]` through the message definitions (the installed .msg files)."""
    current = msgtype
    parts = re.findall(r"\.([A-Za-z_][A-Za-z0-9_]*)(\[(?:\d+|:)\])?", fields)
    for i, (name, index) in enumerate(parts):
        by_name = {f.name: f for f in parse_fields(current)}
        assert name in by_name, f"{msgtype}: no field {name!r} in {current} (has {sorted(by_name)})"
        f = by_name[name]
        assert bool(index) == f.is_array, f"{msgtype}{fields}: {name} is {'an' if f.is_array else 'no'} array"
        last = i == len(parts) - 1
        if last:
            assert f.is_primitive, f"{msgtype}{fields}: ends on {f.type}, not a number Foxglove can plot"
        else:
            assert not f.is_primitive and not f.is_string, f"{msgtype}{fields}: {name} has no fields"
            current = f.type


def _leaves(node) -> list[str]:
    if isinstance(node, str):
        return [node]
    assert isinstance(node, dict) and node["direction"] in ("row", "column"), node
    assert set(node) <= {"direction", "first", "second", "splitPercentage"}, node
    if "splitPercentage" in node:
        assert 0 < node["splitPercentage"] < 100
    return _leaves(node["first"]) + _leaves(node["second"])


@pytest.mark.parametrize("layout", ["muscle_node", "muscle_group_arm"])
def test_layout_is_foxglove_layout_data_plotting_contract_topics(layout):
    data = json.loads((LAYOUTS / f"{layout}.json").read_text())
    assert set(data) == TOP_KEYS
    assert data["globalVariables"] == {} and data["userNodes"] == {}
    panels = data["configById"]
    leaves = _leaves(data["layout"])
    assert sorted(leaves) == sorted(panels), "every panel placed once, every placed panel configured"
    topics, applied_len = _topics(layout)
    plotted: set[str] = set()
    for pid, cfg in panels.items():
        kind = pid.split("!", 1)[0]
        assert "!" in pid and kind in ("Plot", "DiagnosticSummary"), pid
        if kind == "DiagnosticSummary":
            assert set(cfg) <= DIAG_KEYS and {"minLevel", "pinnedIds", "topicToRender", "hardwareIdFilter"} <= set(cfg)
            assert topics[cfg["topicToRender"]] == "diagnostic_msgs/msg/DiagnosticArray"
            continue
        assert PLOT_REQUIRED <= set(cfg) <= PLOT_KEYS, pid
        assert cfg["xAxisVal"] in ("timestamp", "index", "custom", "currentCustom")
        assert cfg["paths"], pid
        for p in cfg["paths"]:
            assert {"value", "enabled", "timestampMethod"} <= set(p) <= PATH_KEYS, p
            assert p["timestampMethod"] in ("receiveTime", "headerStamp")
            m = MESSAGE_PATH.match(p["value"])
            assert m, p["value"]
            topic = m.group("topic")
            assert topic in topics, f"{layout}: {topic} is not a topic of msgs_spec/topics.yaml ({sorted(topics)})"
            _check_fields(topics[topic], m.group("fields"))
            if p["timestampMethod"] == "headerStamp":
                assert parse_fields(topics[topic])[0].name == "header", f"{topic} has no header stamp"
            idx = re.search(r"applied_input\.position\[(\d+)\]", p["value"])
            if idx:
                assert int(idx.group(1)) < applied_len, p["value"]
            plotted.add(topic)
    # the outputs a user plots first: every per-tick output of the node
    if layout == "muscle_node":
        assert {"/contractile_force", "/origin_force", "/surface_points", "/applied_input"} <= plotted
    else:
        assert {f"/arm/muscles/{n}" for n in ("state", "origin_force", "surface_points", "applied_input")} <= plotted


def test_the_check_can_fail():
    with pytest.raises(AssertionError, match="no field"):
        _check_fields("geometry_msgs/msg/WrenchStamped", ".wrench.forces.x")
    with pytest.raises(AssertionError, match="array"):
        _check_fields("sensor_msgs/msg/JointState", ".position")
    assert MESSAGE_PATH.match("/contractile_force.wrench.force.x")


def test_layouts_plot_activation_at_its_applied_input_column_and_the_lengths():
    """applied_input is muscle-major in the group (<muscle>/<joint_name>): an activation plot must pick
    the activation column of each muscle; both layouts plot the lengths."""
    data = yaml.safe_load((REPO / "msgs_spec" / "topics.yaml").read_text())
    names = next(t["joint_names"] for t in data["topics"] if t["name"] == "applied_input")
    for layout, prefix in (("muscle_node", "/"), ("muscle_group_arm", "/arm/muscles/")):
        cfg = json.loads((LAYOUTS / f"{layout}.json").read_text())["configById"]
        values = [p["value"] for c in cfg.values() for p in c.get("paths", [])]
        assert any(v.startswith(f"{prefix}lengths.position[") for v in values), layout
        act = next(c for k, c in cfg.items() if k.startswith("Plot!act"))
        idx = [int(m.group(1)) for p in act["paths"]
               if (m := re.search(r"applied_input\.position\[(\d+)\]", p["value"]))]
        assert idx and idx[0] % len(names) == names.index("activation"), (layout, idx)
        if layout == "muscle_group_arm":
            assert [i // len(names) for i in idx] == list(range(ARM_MUSCLES))
            assert all(i % len(names) == names.index("activation") for i in idx), idx
