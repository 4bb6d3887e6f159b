"""Two "hosts" on one machine for the across-hosts tests (no tests here): two Linux network
namespaces joined by a veth pair (``two_hosts``, a fixture: needs root and ``ip netns``; the
namespaces and the link are always removed), the environment of a process in one of them, and
the stop of a node process started there."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
from typing import Any

import pytest

from repo_paths import REPO

PID = os.getpid()
NS_NODE, NS_CTRL = f"mr{PID}n", f"mr{PID}c"
VETH_NODE, VETH_CTRL = f"mrv{PID % 100000}n", f"mrv{PID % 100000}c"
SUBNET = f"10.99.{PID % 250}"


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

def host_env(domain: int) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("ROS_LOCALHOST_ONLY", "ROS_STATIC_PEERS")}
    env.update({"ROS_DOMAIN_ID": str(domain), "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4",
                "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "PYTHONUNBUFFERED": "1",
                "PYTHONPATH": os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")])})
    return env
