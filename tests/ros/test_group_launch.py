"""``muscle-ros launch FILE --one-process`` (pure plan) and the group section of msgs_spec."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from muscle_ros.ros.contract import CONTRACT_FILE, Direction, Reliability, contract_from_dict, load_group_contract, role
from muscle_ros.ros.errors import ContractError, LaunchError
from muscle_ros.ros.engine.group_params import parse_group
from muscle_ros.ros.launcher import GROUP_MODULE, plan_launch
from repo_paths import REPO

ROOT = REPO
ARM = ROOT / "config" / "arm_muscles.yaml"


def _params_of(args: tuple[str, ...]) -> dict:
    out = {}
    for flag, kv in zip(args[::2], args[1::2], strict=False):
        assert flag == "-p"
        k, v = kv.split(":=", 1)
        out[k] = yaml.safe_load(v)
    return out


def test_arm_config_as_one_group():
    plan = plan_launch(ARM, one_process=True)
    assert plan.names() == ("/arm/muscles",)
    node = plan.nodes[0]
    argv = node.argv("python")
    assert argv[:3] == ["python", "-m", GROUP_MODULE] and "--params-file" not in argv
    flat = _params_of(node.param_args)
    g = parse_group(flat)                          # what the group node will parse
    assert g.names == ("biceps", "triceps", "brachialis", "deltoid") and g.per_muscle_topics
    by = {s.name: s.params for s in g.muscles}
    per = {n.name: n for n in plan_launch(ARM).nodes}
    for name, p in by.items():                     # each muscle as its own node would have it
        q = per[name].parameters
        assert (p.form, p.solver.value, p.drive.value, p.max_internal_force) == \
               (q["form"], q["solver"], q["drive"], q.get("max_internal_force", 20.0))
    assert g.node.rate_hz == 1000.0


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "m.yaml"
    p.write_text(text)
    return p


@pytest.mark.parametrize("text,match", [
    ("/**:\n  ros__parameters: {topic_scope: private}\n/a/x:\n  ros__parameters: {}\n/b/y:\n  ros__parameters: {}\n",
     "one namespace"),
    ("/a/x:\n  ros__parameters: {}\n", "topic_scope: private"),
    ("/**:\n  ros__parameters: {topic_scope: private}\n/a/x:\n  ros__parameters: {rate_hz: 500.0}\n"
     "/a/y:\n  ros__parameters: {rate_hz: 1000.0}\n", "'rate_hz' differs"),
    ("/**:\n  ros__parameters: {topic_scope: private}\n/a/rate_hz:\n  ros__parameters: {}\n", "muscles"),
])
def test_one_process_refusals(tmp_path, text, match):
    with pytest.raises(LaunchError, match=match):
        plan_launch(_write(tmp_path, text), one_process=True)


def test_group_section_of_msgs_spec():
    full = load_group_contract()
    assert {role(t) for t in full.topics} - {role(t) for t in full.for_node().topics} == \
        {"joint_states", "joint_torques", "moment"}                    # when: joint_space
    c = full.for_node()
    assert [role(t) for t in c.inputs()] == ["external_force", "activation", "insertion_displacement", "excitation",
                                             "emg"]
    assert {role(t) for t in c.outputs()} == {"state", "origin_force", "surface_points", "lengths", "applied_input",
                                             "diagnostics"}
    assert all(t.type == "std_msgs/msg/Float64MultiArray" and t.qos.reliability is Reliability.BEST_EFFORT
               for t in c.inputs())
    assert all(t.qos.reliability is Reliability.RELIABLE for t in c.outputs())
    assert all(t.direction is Direction.OUT for t in c.outputs())
    assert [s.name for s in c.services] == ["~/reset"]
    data = yaml.safe_load(CONTRACT_FILE.read_text())
    with pytest.raises(ContractError, match="no 'nosuch' section"):
        contract_from_dict(data, "nosuch")
    bad = {**data, "group": {"topics": [{**data["group"]["topics"][0], "qos": "zz"}]}}
    with pytest.raises(ContractError, match="qos"):
        contract_from_dict(bad, "group")
