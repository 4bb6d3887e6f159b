"""A signal at any moment of a node's start-up - while Python is still importing rclpy and the
model, while the node is built, or once it ticks - is an ordered stop: exit 0, no traceback."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

from ros_support import thread_scheduling  # noqa: E402

pytestmark = [pytest.mark.ros]

def _signal_after(domain: int, module: str, delay_s: float, sig: signal.Signals) -> tuple[int, str]:
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain), "PYTHONUNBUFFERED": "1"}
    with tempfile.TemporaryFile("w+") as log:
        proc = subprocess.Popen([sys.executable, "-m", module, "--ros-args", "-r", "__ns:=/sig"],
                                env=env, stdout=log, stderr=subprocess.STDOUT, text=True)
        time.sleep(delay_s)
        proc.send_signal(sig)
        try:
            rc = proc.wait(timeout=60)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        log.seek(0)
        return rc, log.read()


@pytest.mark.parametrize(("module", "delay_s", "sig"), [
    ("muscle_ros.node", 0.3, signal.SIGINT),        # inside the imports (rclpy alone takes > 0.5 s)
    ("muscle_ros.node", 0.3, signal.SIGTERM),
    ("muscle_ros.group", 0.3, signal.SIGINT),
    ("muscle_ros.node", 0.8, signal.SIGINT),        # the imports, or building the node
    ("muscle_ros.node", 4.0, signal.SIGTERM),       # ticking (or still starting on a loaded machine)
])
def test_a_signal_during_start_up_is_an_ordered_stop(domain_id, module, delay_s, sig):
    rc, out = _signal_after(domain_id, module, delay_s, sig)
    if rc == 0:
        assert "Traceback" not in out and "KeyboardInterrupt" not in out, out
    else:
        # a machine so loaded that the interpreter had not reached our first line yet (its own
        # start-up and site imports take ~0.1 s, more under load): Python's default handling
        # (killed by the signal; for SIGINT, a KeyboardInterrupt out of site/importlib), never
        # from inside muscle_ros
        assert rc == -sig, (rc, out)
        import muscle_ros

        assert str(Path(muscle_ros.__file__).parent) not in out, out


def test_entry_points_run_the_nodes():
    """The console scripts (``ros2 run muscle_ros muscle_node``) start through muscle_ros.entry."""
    from importlib.metadata import entry_points

    eps = {ep.name: ep.value for ep in entry_points(group="console_scripts") if ep.name.startswith("muscle_")}
    assert eps == {"muscle_node": "muscle_ros.entry:node", "muscle_group": "muscle_ros.entry:group"}


@pytest.mark.parametrize("value", ["233", "-1", "abc"])
def test_an_unusable_domain_id_is_a_clear_error(value):
    """Fast DDS ends the process with exit code 1 on a domain id over 232 (the test suite itself
    once died silently that way): the node refuses it first, naming the variable and the range."""
    env = {**os.environ, "ROS_DOMAIN_ID": value}
    proc = subprocess.run([sys.executable, "-m", "muscle_ros.node"], env=env, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert f"ROS_DOMAIN_ID='{value}' is invalid: expected an integer 0..232" in proc.stderr
    from muscle_ros.clients.probe import Probe

    with pytest.raises(ValueError, match="expected an integer 0..232"):
        Probe(int(value) if value.lstrip("-").isdigit() else 999)


def _loop_thread_runs(pid: int) -> bool:
    """The loop thread runs: it has set its own real-time priority, one above every other thread
    of the process (20 against 19)."""
    prios = [prio for _policy, prio in thread_scheduling(pid).values()]
    return bool(prios) and max(prios) > 0 and prios.count(max(prios)) == 1


def test_sigusr1_prints_every_threads_stack_and_the_node_runs_on(domain_id, tmp_path):
    """``kill -USR1`` on a node (one that hangs, say): its threads' Python stacks on stderr; it
    keeps running and still stops in order on SIGINT."""
    from muscle_ros.clients.process import NodeProcess

    log = tmp_path / "node.log"
    node = NodeProcess(domain_id, ["-r", "__ns:=/usr1"], module="muscle_ros.node", log_path=log)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and "loop thread" not in log.read_text():
            time.sleep(0.2)
        # "loop thread" is logged just before the thread starts, and faulthandler's dump of every
        # thread reads the interpreter's thread list unlocked: a signal while a thread is being
        # created found only the main thread once in CI, and a node died under one once. So wait
        # until the loop thread runs (it takes its SCHED_FIFO priority where permitted: 10 s at most
        # otherwise) and ask again until its stack is there.
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and not _loop_thread_runs(node.proc.pid):
            time.sleep(0.1)
        time.sleep(0.5)
        for _ in range(20):
            node.proc.send_signal(signal.SIGUSR1)
            time.sleep(0.5)
            assert node.alive(), (node.proc.returncode, node.output)
            if "loop.py" in log.read_text():
                break
        time.sleep(0.5)
        assert node.alive(), (node.proc.returncode, node.output)
    finally:
        rc = node.stop()
    assert rc == 0, node.output
    assert "Thread 0x" in node.output and "most recent call first" in node.output, node.output
    assert "loop.py" in node.output, node.output          # the tick loop's thread among them
