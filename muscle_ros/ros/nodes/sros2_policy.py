"""The SROS 2 access-control policy a muscle node needs, from the topic contract (pure, no rclpy).

What a node publishes, subscribes to and serves: the contract's outputs and inputs
(msgs_spec/topics.yaml, ``for_node`` as the node builds them), its services, and what every
rclpy (Jazzy) node has — /rosout, /parameter_events, the parameter services and
~/get_type_description — plus, for a managed node, the lifecycle services and
~/transition_event.  Written in the policy format of ``ros2 security create_permission``
(sros2 policy version 0.2.0: names relative to the profile's ``ns``, ``~name`` private).
docs/security.md shows the output of ``policy_xml`` for the default nodes; a test checks
that the page and this function agree and that a running node uses exactly these names.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum

from ..contract import Contract, load_contract, load_group_contract

__all__ = ["NodeKind", "Permissions", "node_permissions", "policy_xml", "RCLPY_SERVICES", "LIFECYCLE_SERVICES"]

RCLPY_PUBLISH = ("/parameter_events", "/rosout")
RCLPY_SERVICES = ("~describe_parameters", "~get_parameter_types", "~get_parameters", "~get_type_description",
                  "~list_parameters", "~set_parameters", "~set_parameters_atomically")
LIFECYCLE_SERVICES = ("~change_state", "~get_available_states", "~get_available_transitions", "~get_state",
                      "~get_transition_graph")
LIFECYCLE_PUBLISH = ("~transition_event",)


class NodeKind(str, Enum):
    SINGLE = "node"           # muscle-ros node
    GROUP = "group"           # muscle-ros group


@dataclass(frozen=True)
class Permissions:
    """Names as an sros2 policy writes them (relative to the node's namespace, ``~`` = private)."""

    publish: tuple[str, ...]
    subscribe: tuple[str, ...]
    reply: tuple[str, ...]            # services the node serves

    def resolved(self, namespace: str, node: str) -> "Permissions":
        """The fully qualified names for node ``node`` in ``namespace`` (as the ROS graph lists them)."""
        ns = namespace.rstrip("/")

        def fq(name: str) -> str:
            if name.startswith("/"):
                return name
            if name.startswith("~"):
                return f"{ns}/{node}/{name[1:].lstrip('/')}"
            return f"{ns}/{name}"

        return Permissions(*(tuple(sorted(fq(n) for n in names)) for names in (self.publish, self.subscribe,
                                                                               self.reply)))


def _name(name: str, private: bool) -> str:
    if name.startswith("~"):
        return "~" + name[1:].lstrip("/")
    return f"~{name}" if private and not name.startswith("/") else name


def node_permissions(kind: NodeKind = NodeKind.SINGLE, *, joint_space: bool = False, private: bool = False,
                     managed: bool = False, sim_time: bool = False, per_muscle: Sequence[str] = ()) -> Permissions:
    """The topics and services of a configured muscle node (``per_muscle``: the group's muscle names
    when per_muscle_topics is true)."""
    contract: Contract = (load_contract() if kind is NodeKind.SINGLE else load_group_contract()).for_node(joint_space)
    pub = {_name(t.name, private) for t in contract.outputs()} | set(RCLPY_PUBLISH)
    sub = {_name(t.name, private) for t in contract.inputs()}
    srv = {_name(s.name, private) for s in contract.services} | set(RCLPY_SERVICES)
    if per_muscle:
        single = load_contract().for_node()
        for m in per_muscle:
            base = f"~{m}" if private else m
            pub |= {f"{base}/{t.name}" for t in single.outputs() if t.relative}
            sub |= {f"{base}/{t.name}" for t in single.inputs() if t.relative}
    if managed:
        pub |= set(LIFECYCLE_PUBLISH)
        srv |= set(LIFECYCLE_SERVICES)
    if sim_time:
        sub.add("/clock")
    return Permissions(tuple(sorted(pub)), tuple(sorted(sub)), tuple(sorted(srv)))


def policy_xml(namespace: str = "/", node: str = "muscle", enclave: str = "", perms: Permissions | None = None) -> str:
    """An sros2 policy file (``ros2 security create_permission <keystore> <enclave> <this file>``)
    with one enclave (default ``/<namespace>/<node>``) holding the node's profile."""
    p = perms if perms is not None else node_permissions()
    ns = "/" + namespace.strip("/") if namespace.strip("/") else "/"
    path = enclave or f"{ns.rstrip('/')}/{node}"

    def block(tag: str, attr: str, item: str, names: Sequence[str]) -> list[str]:
        return ([f'          <{tag} {attr}="ALLOW">'] + [f"            <{item}>{n}</{item}>" for n in names]
                + [f"          </{tag}>"]) if names else []

    lines = ['<?xml version="1.0" encoding="UTF-8"?>', '<policy version="0.2.0">', "  <enclaves>",
             f'    <enclave path="{path}">', "      <profiles>", f'        <profile ns="{ns}" node="{node}">',
             *block("topics", "publish", "topic", p.publish), *block("topics", "subscribe", "topic", p.subscribe),
             *block("services", "reply", "service", p.reply),
             "        </profile>", "      </profiles>", "    </enclave>", "  </enclaves>", "</policy>"]
    return "\n".join(lines) + "\n"

