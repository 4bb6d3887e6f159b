"""Mistakes are named: unknown parameters (with the closest names), params files without a section
for the node, group muscles without entries, two nodes of one name, replay into nothing, a
publisher of the wrong type.  Pure rules first, then real node processes."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from muscle_ros.ros.errors import ParameterError, UnknownParameter
from muscle_ros.ros.engine.group_params import muscles_without_section, parse_group
from muscle_ros.ros.engine.param_hints import (
    closest,
    params_file_note,
    params_files,
    section_matches,
    unknown_parameter,
)
from muscle_ros.ros.engine.params import DEFAULTS


def test_an_unknown_name_is_named_with_the_closest_known_ones():
    known = DEFAULTS.as_ros()
    exc = unknown_parameter({"sovler": "ide", "form": "M1_I_A1", "use_sim_time": True,
                             "qos_overrides./x.publisher.depth": 5}, known)
    assert isinstance(exc, UnknownParameter) and isinstance(exc, ParameterError)
    assert exc.name == "sovler" and exc.suggestions[0] == "solver"
    assert "'sovler'" in str(exc) and "did you mean 'solver'" in str(exc)
    assert closest("rate", known) == ("rate_hz",)
    assert unknown_parameter({"form": "M2_I_A1", "use_sim_time": False}, known) is None
    far = unknown_parameter({"zzzz": 1}, known)
    assert far is not None and far.suggestions == () and "did you mean" not in str(far)


@pytest.mark.parametrize("key,suggested", [
    ("sovler", "solver"), ("bicep.form", "biceps.form"), ("biceps.sovler", "biceps.solver"),
    ("triceps.max_internal_forse", "triceps.max_internal_force"),
])
def test_group_unknown_keys_suggest_the_closest(key, suggested):
    with pytest.raises(UnknownParameter) as exc:
        parse_group({"muscles": ["biceps", "triceps"], key: "x"})
    assert exc.value.name == key and suggested in exc.value.suggestions, str(exc.value)
    assert f"did you mean '{suggested}'" in str(exc.value)


def test_muscles_without_entries_are_found():
    raw = {"muscles": ["a", "b", "c"], "solver": "ide", "b.form": "M2_I_A1", "use_sim_time": False}
    assert muscles_without_section(raw, ("a", "b", "c")) == ("a", "c")


@pytest.mark.parametrize("section,fqn,match", [
    ("/muscle", "/muscle", True), ("muscle", "/muscle", True), ("/**", "/arm/biceps", True),
    ("/arm/*", "/arm/biceps", True), ("/*", "/arm/biceps", False), ("/arm/**", "/arm/biceps", True),
    ("/arm/biceps", "/arm/triceps", False), ("/**/biceps", "/arm/biceps", True),
    ("/**/biceps", "/biceps", True), ("/arm/biceps", "/arm/biceps/x", False),
])
def test_params_file_sections_match_as_rcl_matches_node_names(section, fqn, match):
    assert section_matches(section, fqn) is match


def test_params_file_note_lists_the_sections(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text("/arm/biceps:\n  ros__parameters: {form: M1_I_A1}\n/arm/triceps:\n  ros__parameters: {}\n")
    argv = ["node", "--ros-args", "-r", "__node:=x", "--params-file", str(f), "--", "--other"]
    assert params_files(argv) == (str(f),)
    assert params_files(["node", "--params-file", "not_ros.yaml"]) == ()
    note = params_file_note([str(f)], "/muscle")
    assert "/muscle" in note and "/arm/biceps, /arm/triceps" in note and str(f) in note
    assert params_file_note([str(f)], "/arm/triceps") == ""
    assert params_file_note([], "/muscle") == ""


# -- real processes -------------------------------------------------------------------------
rclpy = pytest.importorskip("rclpy")


def _wait(node, timeout: float = 40.0) -> int:
    end = time.monotonic() + timeout
    while node.alive() and time.monotonic() < end:
        time.sleep(0.05)
    return node.stop(timeout=5)


def _wait_for(node, log: Path, text: str, timeout: float = 30.0) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end and node.alive():
        if log.exists() and text in log.read_text(errors="replace"):
            return True
        time.sleep(0.1)
    return log.exists() and text in log.read_text(errors="replace")


@pytest.mark.slow
@pytest.mark.ros
def test_unknown_parameters_and_missing_sections_stop_start_up_with_exit_2(ros, domain_id, tmp_path):
    typo = tmp_path / "typo.yaml"
    typo.write_text("/muscle:\n  ros__parameters:\n    sovler: ide\n")
    arm = tmp_path / "arm.yaml"
    arm.write_text("/arm/biceps:\n  ros__parameters:\n    solver: ide\n/arm/triceps:\n  ros__parameters: {}\n")
    group = "muscle_ros.group"
    cases = {
        "node -p": (["-p", "sovler:=ide"], "muscle_ros.node", ("'sovler'", "did you mean 'solver'")),
        "node file": (["--params-file", str(typo)], "muscle_ros.node", ("'sovler'", "did you mean 'solver'")),
        "managed": (["-p", "rate:=500"], "muscle_ros.node", ("'rate'", "did you mean 'rate_hz'")),
        "group key": (["-p", "muscles:=[a,b]", "-p", "a.sovler:=ide"], group, ("'a.sovler'", "'a.solver'")),
        "group top": (["-p", "muscles:=[a,b]", "-p", "sovler:=ide"], group, ("'sovler'", "'solver'")),
        "group file": (["--params-file", str(arm)], group, ("/muscles", "/arm/biceps, /arm/triceps")),
    }
    procs = {k: ros.node(domain_id, args, module=module, extra_args=["--managed"] if k == "managed" else [])
             for k, (args, module, _n) in cases.items()}              # in parallel: ~1 s each
    for k, (_a, _m, needles) in cases.items():
        rc = _wait(procs[k])
        assert rc == 2, (k, procs[k].output)
        for needle in needles:
            assert needle in procs[k].output, (k, procs[k].output)
        assert "Traceback" not in procs[k].output


@pytest.mark.slow
@pytest.mark.ros
def test_what_runs_on_defaults_is_said_and_two_nodes_of_one_name_are_warned_about(ros, domain_id, tmp_path):
    arm = tmp_path / "arm.yaml"
    arm.write_text("/arm/biceps:\n  ros__parameters:\n    solver: ide\n")
    logs = [tmp_path / f"n{i}.log" for i in range(4)]
    # a params file without a section for /muscle: a warning naming its sections, then the node runs
    single = ros.node(domain_id, ["--params-file", str(arm)], log_path=logs[0])
    # a group muscle without entries of its own: one line with the values it runs on
    grp = ros.node(domain_id, ["-r", "__ns:=/g", "-p", "muscles:=[a,b,c]", "-p", "a.form:=M2_I_A1",
                               "-p", "solver:=ide"], module="muscle_ros.group", log_path=logs[1])
    # two nodes named /dup/muscle: each warns once it sees the other in the graph
    dup = [ros.node(domain_id, ["-r", "__ns:=/dup", "-p", "rate_hz:=100"], log_path=logs[i]) for i in (2, 3)]
    assert _wait_for(single, logs[0], "no section of the params file for this node /muscle")
    assert "/arm/biceps" in logs[0].read_text()
    assert _wait_for(grp, logs[1], "muscles b, c (2 of 3) have no <muscle>.<key> entries")
    assert "solver ide" in logs[1].read_text() and "form M1_I_A1" in logs[1].read_text()
    for node, log in zip(dup, logs[2:], strict=True):
        assert _wait_for(node, log, "2 nodes named /dup/muscle in the graph", timeout=40.0), log.read_text()
    assert single.alive() and grp.alive()
    assert "2 nodes named" not in logs[0].read_text() + logs[1].read_text()    # distinct names: no warning
    codes = ros.close()
    assert codes == [0, 0, 0, 0], ros.output()


@pytest.mark.slow
@pytest.mark.ros
def test_a_wrong_type_publisher_is_logged_once_and_counted(ros, domain_id, tmp_path):
    from rclpy.context import Context
    from rclpy.node import Node
    from std_msgs.msg import String

    log = tmp_path / "node.log"
    node = ros.node(domain_id, ["-r", "__ns:=/wt", "-p", "rate_hz:=200"], log_path=log)
    probe = ros.probe(domain_id, bases=("/wt",), name="wt_probe")
    probe.wait_connected(timeout=30.0)
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    wrong = Node("wrong_sender", namespace="/lab", context=ctx)
    try:
        pub = wrong.create_publisher(String, "/wt/activation", 10)
        assert _wait_for(node, log, "publisher of the wrong type on an input topic"), log.read_text()
        time.sleep(3.5)                      # three more diagnostics periods with the same publisher
        text = log.read_text()
        assert "/wt/activation: /lab/wrong_sender publishes std_msgs/msg/String, this node takes " \
               "std_msgs/msg/Float64" in text, text
        assert text.count("publisher of the wrong type") == 1, text
        d = probe.diagnostics("/wt/muscle")[-1]
        assert int(d["wrong_type_publishers"]) == 1
        wrong.destroy_publisher(pub)
    finally:
        wrong.destroy_node()
        rclpy.shutdown(context=ctx)
    (rc,) = ros.close()
    assert rc == 0, node.output


@pytest.mark.slow
@pytest.mark.ros
def test_replay_into_nothing_warns_and_can_refuse(domain_id, tmp_path):
    from muscle_ros.recording import BagWriter
    from recording_support import float64_cdr

    bag = tmp_path / "run"
    w = BagWriter(bag)
    w.add_topic("/nobody/activation", "std_msgs/msg/Float64")
    w.add_metadata("muscle_ros", {"form": "M1_I_A1"})
    for i in range(3):
        w.write("/nobody/activation", float64_cdr(float(i)), 10**18 + i * 10**7, 10**18 + i * 10**7)
    w.close()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id))
    argv = [sys.executable, "-m", "muscle_ros", "replay", str(bag), "--wait", "1"]
    procs = [subprocess.Popen(argv + extra, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
             for extra in ([], ["--require-subscribers"])]
    (out, err), (out_r, err_r) = [p.communicate(timeout=60) for p in procs]
    assert procs[0].returncode == 0, err
    assert "WARNING: no subscriber on /nobody/activation after waiting 1 s" in err and '"unmatched": ' \
        '["/nobody/activation"]' in out
    assert procs[1].returncode == 2, err_r
    assert "no subscriber on /nobody/activation" in err_r and "Nothing replayed" in err_r
    assert "replaying" not in out_r
