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
import subprocess
import sys

import pytest

pytest.importorskip("rclpy")

from hosts_support import NS_CTRL, NS_NODE, VETH_CTRL, host_env, stop_logged, two_hosts  # noqa: F401
from muscle_ros.model import form
from repo_paths import HOSTS

pytestmark = [pytest.mark.ros, pytest.mark.slow]

P_ZEW = 10.0


def _rx_bytes(ns: str, dev: str) -> int:
    r = subprocess.run(["ip", "-n", ns, "-j", "-s", "link", "show", dev], check=True, capture_output=True, text=True)
    return int(json.loads(r.stdout)[0]["stats64"]["rx"]["bytes"])


@pytest.mark.usefixtures("two_hosts")
def test_node_and_controller_on_two_hosts(domain_id, tmp_path):
    log = open(tmp_path / "node.log", "w+")
    node = subprocess.Popen(["ip", "netns", "exec", NS_NODE, sys.executable, "-m", "muscle_ros.node",
                             "--ros-args", "-r", "__ns:=/h", "-p", "form:=M1_I_A1"],
                            env=host_env(domain_id), stdout=log, stderr=subprocess.STDOUT, text=True)
    try:
        rx0 = _rx_bytes(NS_CTRL, VETH_CTRL)
        ctrl = subprocess.run(["ip", "netns", "exec", NS_CTRL, sys.executable, str(HOSTS / "controller.py"),
                               str(domain_id), "/h", str(P_ZEW), "3.0"],
                              env=host_env(domain_id), capture_output=True, text=True, timeout=240)
        rx = _rx_bytes(NS_CTRL, VETH_CTRL) - rx0
    finally:
        rc, output = stop_logged(node, log)
    assert ctrl.returncode == 0, ctrl.stdout + ctrl.stderr + output
    assert rc == 0, output
    got = json.loads(ctrl.stdout.strip().splitlines()[-1])
    print("across hosts:", got | {"rx_bytes": rx})
    chain = form("M1_I_A1")
    compliance = sum(1.0 / k for k in chain.stiffness)
    # statics, as on one host (tests/ros/nodes/test_single_node.py): force drive, a = 0
    assert got["p_kurcz"] == pytest.approx(-P_ZEW, rel=1e-3)
    assert got["x"][0] == pytest.approx(-P_ZEW * compliance, rel=1e-3)
    # rate: ~1 kHz of outputs arrive on the other host, and the node says it holds its rate
    assert got["received_last_s"] >= 900, got
    assert got["rate_hz_achieved"] is not None and got["rate_hz_achieved"] > 900.0, got
    # everything came over the veth link: 4 outputs x ~1 kHz x >= 100 bytes for >= 3 s
    assert rx > 1_000_000, rx
