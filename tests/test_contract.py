"""SPEC §6, msgs_spec/ and a running node agree on the topic contract."""

from __future__ import annotations

import os
import re
import time
from pathlib import Path

import pytest

from muscle_ros.ros.contract import Direction, Reliability, contract_from_dict, load_contract
from muscle_ros.ros.errors import ContractError
from muscle_ros.ros.params import DEFAULTS

ROOT = Path(__file__).resolve().parents[1]
# CI clones the repo with a copy of shared/ beside it
_SPEC_CANDIDATES = (ROOT.parent / "shared" / "SPEC.md", ROOT / "docs" / "SPEC.md", Path("/work/shared/SPEC.md"))


def _spec_table() -> list[tuple[str, str, str]]:
    spec = next((p for p in _SPEC_CANDIDATES if p.is_file()), None)
    if spec is None:
        pytest.skip("SPEC.md not found (looked in " + ", ".join(map(str, _SPEC_CANDIDATES)) + ")")
    text = spec.read_text()
    section = text.split("## 6.", 1)[1].split("\n## ", 1)[0]
    rows = []
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) >= 3 and cells[1] in ("in", "out"):
            rows.append((cells[0], cells[1], cells[2]))
    assert rows, f"no topic table in §6 of {spec}"
    return rows


def test_spec_table_equals_msgs_spec():
    contract = load_contract()
    spec = {(t, d, ty) for t, d, ty in _spec_table()}
    ours = {(t.name, t.direction.value, t.type) for t in contract.topics}
    assert spec <= ours
    # SPEC §6: groups, joint space and timed inputs add the topics their issues name (§6b)
    extra = {name for name, _d, _t in ours - spec}
    assert extra <= {"insertion_displacement_stamped", "/joint_states", "joint_torques"}, extra


def test_spec_parameters_are_node_parameters():
    spec = next((p for p in _SPEC_CANDIDATES if p.is_file()), None)
    if spec is None:
        pytest.skip("SPEC.md not found")
    section = spec.read_text().split("## 6.", 1)[1].split("\n## ", 1)[0]
    line = next(ln for ln in section.split("\n\n") if ln.startswith("Parameters:"))
    names = set(re.findall(r"\b([a-z_]+)\b(?: \(|,)", line.replace("\n", " ")))
    names &= {"form", "solver", "drive", "rate_hz", "max_internal_force", "record"}
    assert names == {"form", "solver", "drive", "rate_hz", "max_internal_force", "record"}
    assert names <= set(DEFAULTS.as_ros())


def test_msgs_spec_fields_exist_on_the_message_types():
    from muscle_ros.ros.contract import message_class

    pytest.importorskip("rclpy")
    for t in load_contract().topics:
        msg = message_class(t.type)()
        for path in t.fields:
            obj = msg
            for part in path.split("."):
                assert hasattr(obj, part), f"{t.name}: {t.type} has no field {path}"
                obj = getattr(obj, part)
        for f in t.fields.values():
            assert f.get("meaning"), f"{t.name}: every field has a meaning"


def test_contract_shape_and_qos():
    c = load_contract().for_node()
    assert [t.name for t in c.inputs()] == ["external_force", "activation", "insertion_displacement",
                                            "insertion_displacement_stamped"]
    joint = load_contract().for_node(joint_space=True)
    assert {t.name for t in joint.topics} - {t.name for t in c.topics} == {"/joint_states", "joint_torques"}
    assert all(t.qos.reliability is Reliability.BEST_EFFORT for t in c.inputs())
    assert all(t.qos.reliability is Reliability.RELIABLE for t in c.outputs())
    assert c.topic("applied_input").joint_names == ("external_force", "activation", "insertion_displacement",
                                                     "drive", "step")
    assert c.topic("/diagnostics").rate_hz == 1.0
    assert [s.name for s in c.services] == ["~/reset"]


@pytest.mark.parametrize("bad,match", [
    ({"topics": [{"name": "x", "direction": "sideways", "type": "a/msg/B", "qos": "q"}],
      "qos": {"q": {"reliability": "reliable", "depth": 1}}}, "direction"),
    ({"topics": [{"name": "x", "direction": "in", "type": "nonsense", "qos": "q"}],
      "qos": {"q": {"reliability": "reliable", "depth": 1}}}, "pkg/msg/Type"),
    ({"topics": [{"name": "x", "direction": "in", "type": "a/msg/B", "qos": "zz"}], "qos": {}}, "qos"),
    ({"topics": [{"name": "x", "direction": "in", "type": "a/msg/B", "qos": "q", "when": "sometimes"}],
      "qos": {"q": {"reliability": "reliable", "depth": 1}}}, "always, joint_space"),
    ({"topics": [{"name": "x", "direction": "in", "type": "a/msg/B", "qos": "q"}],
      "qos": {"q": {"reliability": "sometimes", "depth": 1}}}, "reliability"),
])
def test_malformed_contract_is_refused(bad, match):
    with pytest.raises(ContractError, match=match):
        contract_from_dict(bad)


@pytest.mark.ros
def test_running_node_graph_matches_msgs_spec():
    pytest.importorskip("rclpy")
    from muscle_ros.ros.probe import NodeProcess, Probe

    domain = os.getpid() % 200 + 20 + 7
    node = NodeProcess(domain, ["-r", "__ns:=/c", "-r", "__node:=calf"])
    probe = Probe(domain, bases=("/c",), name="contract_probe")
    try:
        probe.wait_connected(timeout=20.0)
        g = probe.node
        end = time.monotonic() + 10
        while ("calf", "/c") not in g.get_node_names_and_namespaces():
            assert time.monotonic() < end, g.get_node_names_and_namespaces()
            time.sleep(0.05)
        pubs = dict(g.get_publisher_names_and_types_by_node("calf", "/c"))
        subs = dict(g.get_subscriber_names_and_types_by_node("calf", "/c"))
        srvs = dict(g.get_service_names_and_types_by_node("calf", "/c"))
        for t in load_contract().for_node().topics:
            full = t.resolved("/c", "calf")
            table = subs if t.direction is Direction.IN else pubs
            assert table.get(full) == [t.type], (full, table)
            infos = (g.get_subscriptions_info_by_topic(full) if t.direction is Direction.IN
                     else g.get_publishers_info_by_topic(full))
            mine = [i for i in infos if i.node_name == "calf"]
            assert mine, full
            assert mine[0].qos_profile.reliability.name.lower() == t.qos.reliability.value
            assert mine[0].qos_profile.durability.name.lower() == "volatile"   # (depth is not discoverable)
        assert srvs.get("/c/calf/reset") == ["std_srvs/srv/Trigger"]
        # nothing beyond the contract (and the standard ROS endpoints)
        extra = set(pubs) - {t.resolved("/c", "calf") for t in load_contract().for_node().outputs()} - {"/rosout", "/parameter_events"}
        assert not extra, extra
    finally:
        probe.close()
        rc = node.stop()
    assert rc == 0, node.output
