"""The security posture of docs/security.md, checked: the SROS 2 policy the page lists is the
contract's and a running node's, the Fast DDS of the wheels has no DDS-Security, and
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST keeps a publisher on another host (network namespace)
from seeing or commanding a node, where the default range lets it."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from muscle_ros.ros.nodes.sros2_policy import NodeKind, node_permissions, policy_xml
from repo_paths import HOSTS, REPO

DOC = REPO / "docs" / "security.md"
P_ZEW = 10.0


def _doc_block(marker: str) -> str:
    text = DOC.read_text()
    m = re.search(rf"<!-- {re.escape(marker)} -->\n```xml\n(.*?)```", text, re.S)
    assert m, f"no ```xml block after <!-- {marker} --> in {DOC}"
    return m.group(1)


def test_doc_policies_are_the_contracts():
    """The policies shown on docs/security.md are what policy_xml makes from msgs_spec today."""
    assert _doc_block("policy: muscle-ros node") == policy_xml("/", "muscle")
    group = node_permissions(NodeKind.GROUP)
    assert _doc_block("policy: muscle-ros group") == policy_xml("/", "muscles", perms=group)


def test_permissions_follow_the_contract():
    p = node_permissions()
    assert {"contractile_force", "origin_force", "surface_points", "applied_input", "/diagnostics"} <= set(p.publish)
    assert "external_force" in p.subscribe and "/joint_states" not in p.subscribe
    assert "/joint_states" in node_permissions(joint_space=True).subscribe
    assert "~reset" in p.reply and "~change_state" not in p.reply
    assert "~change_state" in node_permissions(managed=True).reply
    assert "~external_force" in node_permissions(private=True).subscribe
    assert "a/external_force" in node_permissions(NodeKind.GROUP, per_muscle=["a"]).subscribe
    r = p.resolved("/arm", "biceps")
    assert "/arm/external_force" in r.subscribe and "/arm/biceps/reset" in r.reply and "/rosout" in r.publish


def _graph_of(probe, fqn: str):
    ns, name = fqn.rsplit("/", 1)
    ns = ns or "/"
    n = probe.node
    return (tuple(sorted(t for t, _ in n.get_publisher_names_and_types_by_node(name, ns))),
            tuple(sorted(t for t, _ in n.get_subscriber_names_and_types_by_node(name, ns))),
            tuple(sorted(t for t, _ in n.get_service_names_and_types_by_node(name, ns))))


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.parametrize("kind,args,fqn,perms", [
    ("node", ["-r", "__ns:=/arm", "-r", "__node:=biceps"], "/arm/biceps", node_permissions()),
    ("node", ["-r", "__node:=tri", "-p", "topic_scope:=private", "-p", "joint:=elbow", "-p", "moment_arm:=0.02",
              "-p", "drive:=displacement"], "/tri", node_permissions(private=True, joint_space=True)),
    ("group", ["-r", "__ns:=/g", "-r", "__node:=muscles", "-p", "muscles:=[a,b]", "-p", "per_muscle_topics:=true"],
     "/g/muscles", node_permissions(NodeKind.GROUP, per_muscle=["a", "b"])),
])
def test_a_running_node_uses_exactly_the_policys_names(ros, kind, args, fqn, perms):
    import time

    domain = ros.domain()
    ros.node(domain, args, module="muscle_ros.node" if kind == "node" else "muscle_ros.group")
    probe = ros.probe(domain, bases=(), listen=[], diagnostics=False, name="introspect")
    ns, name = fqn.rsplit("/", 1)
    want = perms.resolved(ns or "/", name)
    end = time.monotonic() + 90
    got = None
    while time.monotonic() < end:
        got = _graph_of(probe, fqn) if fqn in probe.node.get_fully_qualified_node_names() else None
        if got == (want.publish, want.subscribe, want.reply):
            return
        time.sleep(0.2)
    assert got == (want.publish, want.subscribe, want.reply)


def _fastrtps() -> Path | None:
    libs = sorted(Path(sys.prefix, "lib").glob("libfastrtps.so.*"))
    return libs[-1] if libs else None


def test_the_wheels_fast_dds_has_no_security_plugins():
    """docs/security.md: the libfastrtps of the Jazzy wheels is built without DDS-Security: none of
    the plugin property names a SECURITY=ON build matches (dds.sec.auth.plugin = builtin.PKI-DH ...),
    while property names of features it has (dds.persistence.*) are there."""
    lib = _fastrtps()
    if lib is None:
        pytest.skip("no libfastrtps in sys.prefix/lib: not the wheel install (a system ROS 2 may have security)")
    data = lib.read_bytes()
    assert b"dds.persistence.guid" in data                      # the method finds compiled-in property names
    for s in (b"builtin.PKI-DH", b"dds.sec.auth.plugin", b"builtin.Access-Permissions", b"builtin.AES-GCM-GMAC"):
        assert s not in data, s
    assert lib.name in DOC.read_text()


@pytest.mark.ros
def test_security_enabled_node_refuses_to_start_with_the_wheels(tmp_path, domain_id):
    """ROS_SECURITY_ENABLE with a keystore holding the node's enclave: rmw_fastrtps of the wheels
    (built without HAVE_SECURITY) refuses to create the participant, so the node does not start."""
    if _fastrtps() is None:
        pytest.skip("not the wheel install")
    (tmp_path / "ks" / "enclaves" / "muscle").mkdir(parents=True)
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain_id), "ROS_SECURITY_ENABLE": "true",
           "ROS_SECURITY_STRATEGY": "Enforce", "ROS_SECURITY_KEYSTORE": str(tmp_path / "ks"),
           "ROS_SECURITY_ENCLAVE_OVERRIDE": "/muscle"}
    r = subprocess.run([sys.executable, "-m", "muscle_ros.node"], env=env, capture_output=True, text=True,
                       timeout=120)
    assert r.returncode != 0
    assert "doesn't have the security libraries" in r.stdout + r.stderr, r.stdout + r.stderr


# -- discovery range across hosts (the veth set-up of support/hosts_support.py) -------------------
from hosts_support import NS_CTRL, NS_NODE, SUBNET, host_env, stop_logged, two_hosts  # noqa: E402,F401


def _across(domain: int, tmp_path: Path, node_range: str | None, peers: str = "") -> tuple[dict, list[float]]:
    """The node in NS_NODE (discovery range ``node_range``, None = unset = the default), recording;
    tests/hosts/stranger.py in NS_CTRL (default range, ROS_STATIC_PEERS ``peers``) publishing P_ZEW.
    (what the stranger saw, the P_zew of every tick the node recorded)."""
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    from muscle_ros.recording import BagReader

    env_node = host_env(domain)
    env_node.pop("ROS_AUTOMATIC_DISCOVERY_RANGE")
    if node_range is not None:
        env_node["ROS_AUTOMATIC_DISCOVERY_RANGE"] = node_range
    env_ctrl = host_env(domain)
    env_ctrl.pop("ROS_AUTOMATIC_DISCOVERY_RANGE")
    if peers:
        env_ctrl["ROS_STATIC_PEERS"] = peers
    bag = tmp_path / f"bag_{node_range}_{bool(peers)}"
    log = open(tmp_path / f"node_{node_range}.log", "w+")
    node = subprocess.Popen(["ip", "netns", "exec", NS_NODE, sys.executable, "-m", "muscle_ros.node",
                             "--ros-args", "-r", "__ns:=/h", "-p", f"record:={bag}"],
                            env=env_node, stdout=log, stderr=subprocess.STDOUT, text=True)
    try:
        ctrl = subprocess.run(["ip", "netns", "exec", NS_CTRL, sys.executable, str(HOSTS / "stranger.py"),
                               str(domain), "/h", str(P_ZEW), "15.0"],
                              env=env_ctrl, capture_output=True, text=True, timeout=240)
    finally:
        rc, output = stop_logged(node, log)
    assert ctrl.returncode == 0 and rc == 0, ctrl.stdout + ctrl.stderr + output
    got = json.loads(ctrl.stdout.strip().splitlines()[-1])
    r = BagReader(bag)
    applied = [deserialize_message(m.data, JointState).position[0] for m in r.messages(["/h/applied_input"])]
    assert applied, output
    return got, applied


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.usefixtures("two_hosts")
def test_localhost_range_hides_the_node_from_another_host(domain_id, tmp_path):
    got, applied = _across(domain_id, tmp_path, "LOCALHOST")
    print("LOCALHOST:", got)
    assert got["saw_node_after_s"] is None and got["outputs_received"] == 0, got
    assert P_ZEW not in applied and set(applied) == {0.0}
    assert len(applied) > 5000, len(applied)       # the node ran through the stranger's 15 s


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.usefixtures("two_hosts")
def test_default_range_lets_another_host_see_and_command_the_node(domain_id, tmp_path):
    got, applied = _across(domain_id, tmp_path, None)
    print("default range:", got)
    assert got["saw_node_after_s"] is not None and got["applied_messages"] >= 20, got
    assert P_ZEW in applied


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.usefixtures("two_hosts")
def test_localhost_range_is_no_firewall_for_a_peer_that_knows_the_address(domain_id, tmp_path):
    """A remote participant with the node host's address in ROS_STATIC_PEERS: LOCALHOST only stops
    the node announcing itself (no multicast, initial peer 127.0.0.1); it still listens on every
    interface, so a peer that announces itself to it is discovered, and can command it."""
    got, applied = _across(domain_id, tmp_path, "LOCALHOST", peers=f"{SUBNET}.1")
    print("LOCALHOST, remote with static peer:", got)
    assert got["outputs_received"] > 0 and got["applied_messages"] >= 20 and P_ZEW in applied, got
