"""Across hosts: the muscle node in one network namespace, its controller in another,
joined only by a veth pair; DDS over UDPv4 only (FASTDDS_BUILTIN_TRANSPORTS=UDPv4: no
shared memory, which would otherwise work across namespaces of one machine).  Checks
rate and statics as the single-host tests do, and that the traffic really crossed the
veth link.  Needs root and `ip netns`; the namespaces and the link are always removed.

Discovery: Fast DDS's default multicast discovery (239.255.0.1) works on the veth pair as
it is (the link has the MULTICAST flag; Fast DDS sends from a socket per interface, so no
multicast route is needed); no initial peers list.  Measured here, see
docs/controller_guide.md "Across hosts".
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
from typing import Any
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

from muscle_ros.model import form

pytestmark = [pytest.mark.ros, pytest.mark.slow]

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
PID = os.getpid()
NS_NODE, NS_CTRL = f"mr{PID}n", f"mr{PID}c"
VETH_NODE, VETH_CTRL = f"mrv{PID % 100000}n", f"mrv{PID % 100000}c"
SUBNET = f"10.99.{PID % 250}"
P_ZEW = 10.0


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True, timeout=30)


def _netns_available() -> str:
    if os.geteuid() != 0:
        return "needs root to create network namespaces (CI runs as root)"
    if shutil.which("ip") is None:
        return "the `ip` tool (iproute2) is not installed"
    r = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True)
    if r.returncode != 0:
        return f"`ip netns` is not available: {r.stderr.strip()}"
    return ""


@pytest.fixture()
def two_hosts():
    why = _netns_available()
    if why:
        pytest.skip(why)
    made: list[str] = []
    try:
        for ns in (NS_NODE, NS_CTRL):
            _ip("netns", "add", ns)
            made.append(ns)
        _ip("link", "add", VETH_NODE, "type", "veth", "peer", "name", VETH_CTRL)
        for ns, dev, host in ((NS_NODE, VETH_NODE, 1), (NS_CTRL, VETH_CTRL, 2)):
            _ip("link", "set", dev, "netns", ns)
            _ip("-n", ns, "addr", "add", f"{SUBNET}.{host}/24", "dev", dev)
            _ip("-n", ns, "link", "set", dev, "up")
            _ip("-n", ns, "link", "set", "lo", "up")
        yield
    finally:
        for ns in made:   # deleting a namespace deletes its end of the veth pair, and so both
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)
        subprocess.run(["ip", "link", "del", VETH_NODE], capture_output=True)



def stop_logged(node: subprocess.Popen, log: Any) -> tuple[int, str]:
    """SIGINT a node process started with ``stdout=log`` (a file opened w+), wait for it (kill
    after 20 s), close the log: (return code, what it wrote)."""
    node.send_signal(signal.SIGINT)
    try:
        rc = node.wait(timeout=20)
    except subprocess.TimeoutExpired:
        node.kill()
        rc = node.wait()
    log.seek(0)
    output = log.read()
    log.close()
    return rc, output

def _env(domain: int) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("ROS_LOCALHOST_ONLY", "ROS_STATIC_PEERS")}
    env.update({"ROS_DOMAIN_ID": str(domain), "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4",
                "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "PYTHONUNBUFFERED": "1",
                "PYTHONPATH": os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")])})
    return env


def _rx_bytes(ns: str, dev: str) -> int:
    r = subprocess.run(["ip", "-n", ns, "-j", "-s", "link", "show", dev], check=True, capture_output=True, text=True)
    return int(json.loads(r.stdout)[0]["stats64"]["rx"]["bytes"])


def test_node_and_controller_on_two_hosts(two_hosts, domain_id, tmp_path):
    log = open(tmp_path / "node.log", "w+")
    node = subprocess.Popen(["ip", "netns", "exec", NS_NODE, sys.executable, "-m", "muscle_ros.node",
                             "--ros-args", "-r", "__ns:=/h", "-p", "form:=M1_I_A1"],
                            env=_env(domain_id), stdout=log, stderr=subprocess.STDOUT, text=True)
    try:
        rx0 = _rx_bytes(NS_CTRL, VETH_CTRL)
        ctrl = subprocess.run(["ip", "netns", "exec", NS_CTRL, sys.executable, str(HERE / "hosts" / "controller.py"),
                               str(domain_id), "/h", str(P_ZEW), "3.0"],
                              env=_env(domain_id), capture_output=True, text=True, timeout=240)
        rx = _rx_bytes(NS_CTRL, VETH_CTRL) - rx0
    finally:
        rc, output = stop_logged(node, log)
    assert ctrl.returncode == 0, ctrl.stdout + ctrl.stderr + output
    assert rc == 0, output
    got = json.loads(ctrl.stdout.strip().splitlines()[-1])
    print("across hosts:", got | {"rx_bytes": rx})
    chain = form("M1_I_A1")
    compliance = sum(1.0 / k for k in chain.stiffness)
    # statics, as on one host (tests/test_ros_node.py): force drive, a = 0
    assert got["p_kurcz"] == pytest.approx(-P_ZEW, rel=1e-3)
    assert got["x"][0] == pytest.approx(-P_ZEW * compliance, rel=1e-3)
    # rate: ~1 kHz of outputs arrive on the other host, and the node says it holds its rate
    assert got["received_last_s"] >= 900, got
    assert got["rate_hz_achieved"] is not None and got["rate_hz_achieved"] > 900.0, got
    # everything came over the veth link: 4 outputs x ~1 kHz x >= 100 bytes for >= 3 s
    assert rx > 1_000_000, rx
