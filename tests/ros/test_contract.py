"""docs/contract.md, msgs_spec/ and a running node agree on the topic contract."""

from __future__ import annotations

import re
import time

import pytest

from muscle_ros.ros.contract import Direction, Reliability, contract_from_dict, load_contract, load_group_contract
from muscle_ros.ros.errors import ContractError
from muscle_ros.ros.engine.params import DEFAULTS
from repo_paths import REPO

ROOT = REPO
CONTRACT_DOC = ROOT / "docs" / "contract.md"      # the project's own contract documentation


def _doc_section(title: str) -> str:
    text = CONTRACT_DOC.read_text()
    assert f"\n## {title}" in text, f"no section '## {title}' in {CONTRACT_DOC}"
    return text.split(f"\n## {title}", 1)[1].split("\n## ", 1)[0]


def _doc_table(title: str) -> set[tuple[str, str, str]]:
    rows = set()
    for line in _doc_section(title).splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) >= 3 and cells[1] in ("in", "out"):
            rows.add((cells[0], cells[1], cells[2]))
    assert rows, f"no topic table under '## {title}' in {CONTRACT_DOC}"
    return rows


def test_contract_doc_tables_equal_msgs_spec():
    single = {(t.name, t.direction.value, t.type) for t in load_contract().topics}
    group = {(t.name, t.direction.value, t.type) for t in load_group_contract().topics}
    assert _doc_table("Single muscle node") == single
    assert _doc_table("Muscle group node") == group


def test_contract_doc_parameters_are_node_parameters():
    section = _doc_section("Single muscle node")
    para = next(p for p in section.split("\n\n") if p.startswith("Parameters:"))
    body = re.sub(r"\([^)]*\)", "", para.replace("\n", " ")).split("Parameters:", 1)[1].split(" — ", 1)[0]
    names = {item.strip().removeprefix("plus ").strip() for item in body.split(",")}
    assert {"form", "solver", "drive", "rate_hz", "max_internal_force", "record"} <= names
    assert names == set(DEFAULTS.as_ros()) - {"use_sim_time"}, names ^ set(DEFAULTS.as_ros())


def test_msgs_spec_fields_exist_on_the_message_types():
    pytest.importorskip("rclpy")
    from ros_support import assert_fields_exist

    for t in load_contract().topics:
        assert_fields_exist(t)
        for f in t.fields.values():
            assert f.get("meaning"), f"{t.name}: every field has a meaning"


def test_contract_shape_and_qos():
    c = load_contract().for_node()
    assert [t.name for t in c.inputs()] == ["external_force", "activation", "insertion_displacement",
                                            "insertion_displacement_stamped", "excitation", "emg"]
    joint = load_contract().for_node(joint_space=True)
    assert {t.name for t in joint.topics} - {t.name for t in c.topics} == {"/joint_states", "joint_torques"}
    bare = load_contract().for_node(geometry=False)       # a chain without geometry metadata
    assert {t.name for t in c.topics} - {t.name for t in bare.topics} == {"lengths"}
    group = load_group_contract()
    assert ({t.name for t in group.for_node().topics} - {t.name for t in group.for_node(geometry=False).topics}
            == {"muscles/lengths"})
    assert all(t.qos.reliability is Reliability.BEST_EFFORT for t in c.inputs())
    assert all(t.qos.reliability is Reliability.RELIABLE for t in c.outputs())
    assert c.topic("applied_input").joint_names == ("external_force", "activation", "insertion_displacement",
                                                     "drive", "step", "excitation")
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
def test_running_node_graph_matches_msgs_spec(ros, domain_id):
    pytest.importorskip("rclpy")
    node = ros.node(domain_id, ["-r", "__ns:=/c", "-r", "__node:=calf"])
    probe = ros.probe(domain_id, bases=("/c",), name="contract_probe")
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
    contract = {t.resolved("/c", "calf") for t in load_contract().for_node().outputs()}
    extra = set(pubs) - contract - {"/rosout", "/parameter_events"}
    assert not extra, extra
    (rc,) = ros.close()
    assert rc == 0, node.output
