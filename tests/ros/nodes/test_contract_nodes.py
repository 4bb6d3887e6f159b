"""The topic contract drives the nodes every msgs_spec output of the single node and
of the group node is published on every tick (and /diagnostics on its timer), every msgs_spec
input is subscribed and nothing else is, and a contract with an output or input the node has no
code for is refused at start-up with a ContractError naming it.

In-process: a private rclpy Context, the node under test not started (no loop thread), its ticks
driven by calling ``_tick`` directly; a listener node in the same context counts the messages.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import yaml

pytest.importorskip("rclpy")

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from muscle_ros.ros.contract import (
    CONTRACT_FILE,
    Contract,
    load_contract,
    load_group_contract,
    message_class,
)
from muscle_ros.ros.errors import ContractError

pytestmark = [pytest.mark.ros]

N_TICKS = 5
_LISTEN = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)
_WAIT_S = 15.0          # only a guard against hanging: the assertions are on counts, never on time

JOINT = [Parameter("drive", value="displacement"), Parameter("joint", value="elbow"),
         Parameter("moment_arm", value=0.03)]
GROUP = [Parameter("muscles", value=["a", "b"]), Parameter("a.form", value="M3_II_B2"),
         Parameter("b.form", value="M1_I_A1")]
GROUP_JOINT = [*GROUP, Parameter("b.drive", value="displacement"), Parameter("b.joint", value="elbow"),
               Parameter("b.moment_arm", value=0.03)]


@pytest.fixture
def ctx(domain_id: int) -> Iterator[Any]:
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id)
    try:
        yield context
    finally:
        context.try_shutdown()


def _make(kind: str, ctx: Any, params: list[Parameter], contract: Contract | None = None) -> Any:
    if kind == "single":
        from muscle_ros.ros.nodes.single_node import MuscleNode

        return MuscleNode("calf", namespace="/cn", context=ctx, parameter_overrides=params, contract=contract)
    from muscle_ros.ros.nodes.group_node import MuscleGroupNode

    return MuscleGroupNode("muscles", namespace="/cn", context=ctx, parameter_overrides=params, contract=contract)


def _expected(node: Any, kind: str, per_muscle: bool) -> tuple[dict[str, str], dict[str, str], set[str]]:
    """(per-tick output fqn -> type, periodic output fqn -> type, input fqns) the contract asks for."""
    base = load_contract() if kind == "single" else load_group_contract()
    joint = (node.core.joint if kind == "single" else node.core.joints) is not None
    c = base.for_node(joint_space=joint)
    ns = node.get_namespace()
    tick = {t.resolved(ns, node.get_name()): t.type for t in c.per_tick_outputs()}
    periodic = {t.resolved(ns, node.get_name()): t.type for t in c.periodic_outputs()}
    inputs = {t.resolved(ns, node.get_name()) for t in c.inputs()}
    if per_muscle:                  # the single-muscle contract under <muscle>/
        single = load_contract().for_node()
        for m in node.gparams.names:
            tick.update({f"{ns}/{m}/{t.name}": t.type for t in single.per_tick_outputs()})
            inputs |= {f"{ns}/{m}/{t.name}" for t in single.inputs()}
    return tick, periodic, inputs


def _spin_until(ex: SingleThreadedExecutor, done: Any) -> bool:
    end = time.monotonic() + _WAIT_S
    while not done():
        if time.monotonic() > end:
            return False
        ex.spin_once(timeout_sec=0.05)
    return True


CASES = [
    ("single", [], False),
    ("single", JOINT, False),
    ("group", GROUP, False),
    ("group", [*GROUP, Parameter("per_muscle_topics", value=True)], True),
    ("group", GROUP_JOINT, False),
]


@pytest.mark.parametrize(("kind", "params", "per_muscle"), CASES,
                         ids=["single", "single-joint", "group", "group-per-muscle", "group-joint"])
def test_every_output_published_each_tick_and_every_input_subscribed(ctx, kind, params, per_muscle):
    node = _make(kind, ctx, params)
    listener = rclpy.create_node("contract_listener", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(listener)                 # the muscle node itself is never spun: its timer stays idle
    try:
        node.diag_timer.cancel()
        tick, periodic, inputs = _expected(node, kind, per_muscle)
        counts = dict.fromkeys([*tick, *periodic], 0)

        def count(topic: str) -> Any:
            def cb(_msg: Any) -> None:
                counts[topic] += 1
            return cb

        subs = [listener.create_subscription(message_class(typ), topic, count(topic), _LISTEN)
                for topic, typ in {**tick, **periodic}.items()]
        # (b) the node subscribes exactly the contract's inputs (its own list and the ROS graph)
        assert {node.resolve_topic_name(s.topic_name) for s in node.subscriptions} == inputs
        graph: set[str] = set()

        def graph_ready() -> bool:
            graph.clear()
            graph.update(t for t, _ in listener.get_subscriber_names_and_types_by_node(
                node.get_name(), node.get_namespace()))
            return graph == inputs

        assert _spin_until(ex, graph_ready), f"graph subscriptions {sorted(graph)} != contract {sorted(inputs)}"
        # every output has a publisher matched with our listener before the first tick
        assert _spin_until(ex, lambda: all(listener.count_publishers(t) >= 1 for t in counts) and
                           all(s.get_publisher_count() >= 1 for s in subs)), \
            f"no publisher for {[t for t in counts if listener.count_publishers(t) < 1]}"
        time.sleep(0.2)        # let the writers see the readers match too (reliable: nothing is dropped after)
        # (a) N ticks: N messages on every per-tick output; one diagnostics round: one on each periodic one
        for k in range(N_TICKS):
            node._tick((k + 1) * 1_000_000)
        node._publish_diagnostics()
        want = {**dict.fromkeys(tick, N_TICKS), **dict.fromkeys(periodic, 1)}
        _spin_until(ex, lambda: all(counts[t] >= want[t] for t in want))
        for _ in range(10):                          # and nothing more arrives
            ex.spin_once(timeout_sec=0.02)
        assert counts == want
    finally:
        ex.shutdown()
        listener.destroy_node()
        node.destroy_node()


def _modified(tmp_path: Path, edit: Any) -> Path:
    data = yaml.safe_load(CONTRACT_FILE.read_text())
    edit(data)
    out = tmp_path / "topics.yaml"
    out.write_text(yaml.safe_dump(data, sort_keys=False))
    return out


_EXTRA_OUT = {"name": "extra_out", "direction": "out", "type": "std_msgs/msg/Float64", "qos": "output",
              "fields": {"data": {"meaning": "a topic the node has no code for"}}}
_EXTRA_IN = {"name": "extra_in", "direction": "in", "type": "std_msgs/msg/Float64", "qos": "input",
             "fields": {"data": {"meaning": "a topic the node has no code for"}}}


def _drop(section: list[dict[str, Any]], name: str) -> None:
    section[:] = [t for t in section if t["name"] != name]


@pytest.mark.parametrize(("edit", "named"), [
    (lambda d: d["topics"].append(_EXTRA_OUT), "extra_out"),
    (lambda d: d["topics"].append({**_EXTRA_OUT, "name": "extra_periodic", "rate_hz": 1.0}), "extra_periodic"),
    (lambda d: d["topics"].append(_EXTRA_IN), "extra_in"),
    (lambda d: _drop(d["topics"], "origin_force"), "origin_force"),
    (lambda d: next(t for t in d["topics"] if t["name"] == "surface_points").update(
        type="sensor_msgs/msg/Imu"), "surface_points"),
], ids=["extra-output", "extra-periodic-output", "extra-input", "missing-output", "wrong-type"])
def test_single_node_refuses_a_contract_it_cannot_serve(ctx, tmp_path, edit, named):
    contract = load_contract(_modified(tmp_path, edit))
    with pytest.raises(ContractError, match=named):
        _make("single", ctx, [], contract)


def test_single_node_joint_space_refuses_an_extra_joint_output(ctx, tmp_path):
    contract = load_contract(_modified(tmp_path, lambda d: d["topics"].append({**_EXTRA_OUT, "when": "joint_space"})))
    node = _make("single", ctx, [], contract)          # not a joint-space node: the topic is not its
    node.destroy_node()
    with pytest.raises(ContractError, match="extra_out"):
        _make("single", ctx, JOINT, contract)


@pytest.mark.parametrize(("edit", "named"), [
    (lambda d: d["group"]["topics"].append({**_EXTRA_OUT, "name": "muscles/extra_out"}), "muscles/extra_out"),
    (lambda d: d["group"]["topics"].append({**_EXTRA_IN, "name": "muscles/extra_in",
                                            "type": "std_msgs/msg/Float64MultiArray"}), "extra_in"),
    (lambda d: _drop(d["group"]["topics"], "muscles/origin_force"), "origin_force"),
], ids=["extra-output", "extra-input", "missing-output"])
def test_group_node_refuses_a_contract_it_cannot_serve(ctx, tmp_path, edit, named):
    contract = load_group_contract(_modified(tmp_path, edit))
    with pytest.raises(ContractError, match=named):
        _make("group", ctx, GROUP, contract)


def test_per_muscle_topics_refuse_an_extra_single_output(ctx, tmp_path, monkeypatch):
    import muscle_ros.ros.nodes.group_node as group_node

    contract = load_contract(_modified(tmp_path, lambda d: d["topics"].append(_EXTRA_OUT)))
    monkeypatch.setattr(group_node, "load_contract", lambda: contract)
    with pytest.raises(ContractError, match="extra_out"):
        _make("group", ctx, [*GROUP, Parameter("per_muscle_topics", value=True)])


def test_a_chain_without_geometry_has_no_lengths_and_a_group_lists_only_the_muscles_with_it(ctx, tmp_path):
    bare = tmp_path / "bare.yaml"
    bare.write_text("name: bare\nmasses: [0.001, 0.1, 0.001]\nstiffness: [30000, 900, 30000]\n")
    single = _make("single", ctx, [Parameter("form", value=str(bare))])
    group = _make("group", ctx, [Parameter("muscles", value=["a", "b"]), Parameter("a.form", value=str(bare)),
                                 Parameter("b.form", value="M1_I_A1")])
    try:
        assert single.lengths is None and "lengths" not in single.pubs
        assert {t.name for t in single.contract.topics} == {t.name for t in load_contract().for_node(
            geometry=False).topics}
        single._tick(1_000_000)                       # and it still ticks
        assert group.lengths is not None and group.lengths.muscles == (1,)
        assert group.lengths.names(["a", "b"]) == ["b/musculotendon", "b/belly", "b/tendon"]
        turn = len(group.outputs.outputs)             # ticks until each output's readers are counted again
        for k in range(turn):                         # nobody reads muscles/lengths: not computed
            group._tick((k + 1) * 1_000_000)
        assert group.lengths.position[0] == 0.0
        group.create_subscription(JointState, group.pubs["lengths"].topic_name, lambda _m: None, 10)
        end = time.monotonic() + 10.0
        while group.pubs["lengths"].get_subscription_count() == 0 and time.monotonic() < end:
            time.sleep(0.01)
        for k in range(turn):                         # a reader: from its turn on
            group._tick((turn + k + 1) * 1_000_000)
        assert group.lengths.position[0] == 0.328 - float(group.core.batch.x0[1])
    finally:
        single.destroy_node()
        group.destroy_node()
