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
