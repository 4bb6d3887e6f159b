"""The launch plan (pure) and ``muscle-ros launch`` (real processes)."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

from muscle_ros.ros.errors import LaunchError
from muscle_ros.ros.launcher import plan_launch
from repo_paths import REPO

ROOT = REPO
ARM = ROOT / "config" / "arm_muscles.yaml"


def test_arm_config_plan():
    plan = plan_launch(ARM)
    assert plan.names() == ("/arm/biceps", "/arm/triceps", "/arm/brachialis", "/arm/deltoid")
    by = {n.name: n for n in plan.nodes}
    assert by["biceps"].parameters["form"] == "M1_I_A1"
    assert by["brachialis"].parameters["solver"] == "ide"
    assert by["triceps"].parameters["max_internal_force"] == 30.0
    assert all(n.parameters["rate_hz"] == 1000.0 for n in plan.nodes)       # from /**
    assert len({n.parameters["form"] for n in plan.nodes}) == 4
    assert len({n.parameters["solver"] for n in plan.nodes}) == 2
    argv = by["biceps"].argv("python")
    assert argv[:3] == ["python", "-m", "muscle_ros.node"]
    assert argv[3:] == ["--ros-args", "-r", "__node:=biceps", "-r", "__ns:=/arm", "--params-file", str(ARM)]
    assert by["biceps"].topic_base == "/arm/biceps"


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "m.yaml"
    p.write_text(text)
    return p


@pytest.mark.parametrize("text,match", [
    ("/**:\n  ros__parameters:\n    rate_hz: 100\n", "no node sections"),
    ("a:\n  ros__parameters:\n    solver: rk4\n", "section 'a'.*'solver'.*des, ide"),
    ("a:\n  ros__parameters:\n    rate_hz: -1\n", "'rate_hz'"),
    ("a:\n  ros__parameters:\n    colour: red\n", "unknown parameter 'colour'"),
    ("a:\n  ros__parameters:\n    sovler: ide\n", "unknown parameter 'sovler'; did you mean 'solver'"),
    ("a:\n  params: {}\n", "ros__parameters"),
    ("/x/*:\n  ros__parameters: {}\n", "wildcard"),
    ("a b:\n  ros__parameters: {}\n", "valid ROS name"),
    ("a:\n  ros__parameters: {}\nb:\n  ros__parameters: {}\n", "would both use /external_force"),
    (": [\n", "not valid YAML"),
])
def test_bad_plans_are_refused(tmp_path, text, match):
    with pytest.raises(LaunchError, match=match):
        plan_launch(_write(tmp_path, text))


def test_missing_file():
    with pytest.raises(LaunchError, match="not found"):
        plan_launch("/nonexistent/muscles.yaml")


def test_private_scope_lets_muscles_share_a_namespace(tmp_path):
    p = _write(tmp_path, "/**:\n  ros__parameters:\n    topic_scope: private\n"
                         "a:\n  ros__parameters: {}\nb:\n  ros__parameters: {}\n")
    plan = plan_launch(p)
    assert [n.topic_base for n in plan.nodes] == ["/a", "/b"]


# -- real processes --------------------------------------------------------------------------
pytest.importorskip("rclpy")

_TWO = """/**:
  ros__parameters:
    rate_hz: 200.0
    topic_scope: private
/l/alpha:
  ros__parameters:
    form: M2_I_A1
/l/beta:
  ros__parameters:
    form: M1_I_B2
    solver: ide
"""


def _launch(ros, tmp_path: Path, domain: int) -> tuple[subprocess.Popen, Path]:
    """``muscle-ros launch`` of two muscles, through the conftest harness (always stopped)."""
    log = tmp_path / "launch.log"
    launcher = ros.node(domain, module="muscle_ros", extra_args=["launch", str(_write(tmp_path, _TWO))],
                        log_path=str(log))
    return launcher.proc, log


def _children(pid: int) -> list[int]:
    out = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True).stdout
    return [int(x) for x in out.split()]


@pytest.mark.slow
@pytest.mark.ros
def test_launch_runs_one_process_per_muscle_and_stops_all_on_sigint(ros, domain_id, tmp_path):
    proc, log = _launch(ros, tmp_path, domain_id)
    probe = ros.probe(domain_id, bases=("/l/alpha", "/l/beta"), listen=("applied_input",), name="launch_probe")
    probe.wait_connected(timeout=30.0)
    kids = _children(proc.pid)
    assert len(kids) == 2
    end = time.monotonic() + 20
    while not (probe.diagnostics("/l/alpha") and probe.diagnostics("/l/beta")) and time.monotonic() < end:
        time.sleep(0.2)                      # 1 Hz, and late on a loaded machine
    assert {d["form"] for d in probe.diagnostics("/l/alpha")} == {"M2_I_A1"}
    assert {d["solver"] for d in probe.diagnostics("/l/beta")} == {"ide"}
    (rc,) = ros.close(timeout=20.0)
    text = log.read_text()
    assert rc == 0, text
    assert "[/l/alpha] " in text and "[/l/beta] " in text      # prefixed logs
    assert "stopped all nodes" in text
    for pid in kids:
        assert not Path(f"/proc/{pid}").exists() or "zombie" in Path(f"/proc/{pid}/status").read_text().lower()


@pytest.mark.slow
@pytest.mark.ros
def test_launch_exits_non_zero_naming_the_node_that_died(ros, domain_id, tmp_path):
    proc, log = _launch(ros, tmp_path, domain_id)
    end = time.monotonic() + 30
    while "started 2 node(s)" not in log.read_text() or "loop thread" not in log.read_text():
        assert time.monotonic() < end, log.read_text()
        time.sleep(0.1)
    time.sleep(1.0)
    kids = _children(proc.pid)
    assert len(kids) == 2
    # kill the beta node (find it by its command line among the launcher's children)
    beta = next(k for k in kids if "__node:=beta" in Path(f"/proc/{k}/cmdline").read_text().replace("\0", " "))
    os.kill(beta, signal.SIGKILL)
    rc = proc.wait(timeout=20)
    text = log.read_text()
    assert rc == 1, text
    assert "node /l/beta died (exit code -9)" in text


BODY = ROOT / "config" / "body_groups.yaml"


def test_a_section_with_muscles_is_a_group_node_with_its_own_aggregated_topics():
    plan = plan_launch(BODY, pin=True)
    assert plan.names() == ("/body/arm/muscles", "/body/leg/muscles") and plan.pin
    arm, leg = plan.nodes
    assert arm.module == leg.module == "muscle_ros.group" and arm.executable == "muscle_group"
    assert arm.parameters["muscles"] == ["biceps", "triceps", "brachialis", "deltoid"]
    assert arm.parameters["triceps.max_internal_force"] == 30.0        # nested keys, flattened as rclpy does
    assert leg.parameters["soleus.drive"] == "displacement"
    assert arm.argv("python")[3:] == ["--ros-args", "-r", "__node:=muscles", "-r", "__ns:=/body/arm",
                                      "--params-file", str(BODY)]


def test_two_groups_in_one_namespace_collide_and_a_bad_group_key_names_its_section(tmp_path):
    two = ("/g/a:\n  ros__parameters:\n    muscles: [x]\n"
           "/g/b:\n  ros__parameters:\n    muscles: [y]\n")
    with pytest.raises(LaunchError, match=r"/g/a and /g/b would both use /g/muscles/"):
        plan_launch(_write(tmp_path, two))
    bad = "/g/a:\n  ros__parameters:\n    muscles: [x]\n    x: {form: M9_I_A1}\n"
    with pytest.raises(LaunchError, match=r"section '/g/a' \(a group\): .*x\.form"):
        plan_launch(_write(tmp_path, bad))
    with pytest.raises(LaunchError, match="is a group"):
        plan_launch(_write(tmp_path, bad.replace("M9", "M1")), one_process=True)


@pytest.mark.slow
@pytest.mark.ros
def test_launch_pins_each_group_process_to_its_own_cpu_and_both_publish(ros, domain_id, tmp_path):
    if len(os.sched_getaffinity(0)) < 2:
        pytest.skip("needs two CPUs")
    log = tmp_path / "launch.log"
    launcher = ros.node(domain_id, module="muscle_ros", extra_args=["launch", str(BODY), "--pin"], log_path=str(log))
    probe = ros.group_probe(domain_id, "/body/arm", listen=("state",), name="arm_probe")
    leg = ros.group_probe(domain_id, "/body/leg", listen=("state",), name="leg_probe")
    probe.wait_connected(timeout=60.0)
    leg.wait_connected(timeout=60.0)
    end = time.monotonic() + 20
    while not (probe.messages("state") and leg.messages("state")) and time.monotonic() < end:
        time.sleep(0.1)
    assert len(probe.messages("state")[-1][1].name) == 4 and len(leg.messages("state")[-1][1].name) == 3
    kids = _children(launcher.proc.pid)
    assert sorted(len(os.sched_getaffinity(k)) for k in kids) == [1, 1]
    assert {next(iter(os.sched_getaffinity(k))) for k in kids} == set(sorted(os.sched_getaffinity(0))[:2])
    (rc,) = ros.close(timeout=20.0)
    text = log.read_text()
    assert rc == 0, text
    assert "/body/arm/muscles: pinned to CPU" in text and "/body/leg/muscles: pinned to CPU" in text
