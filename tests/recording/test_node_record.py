"""The ``muscle_ros`` bag metadata record (its keys defined once): written by the
writers, read back equal; the readers (re-simulation, replay) find the keys the nodes write."""

from __future__ import annotations

from pathlib import Path

import pytest

from muscle_ros.recording import (
    GROUP_KIND,
    METADATA_NAME,
    BagReader,
    BagWriter,
    GroupRecord,
    MetaKey,
    NodeRecord,
    RecordingError,
    read_node_record,
)

NODE = NodeRecord(node="/arm/biceps", parameters={"rate_hz": 500.0, "form": "M3_II_B2", "solver": "des"},
                  chain={"name": "M3_II_B2", "stiffness": [1.0, 2.5]}, model={"solver": "des", "n": 2},
                  contract_version=1)
GROUP = GroupRecord(node="/arm/muscles", parameters={"muscles": ["a", "b"], "rate_hz": 1000.0},
                    muscles=[{"name": "a", "chain": {"name": "M1_I_A1"}, "solver": "des", "drive": "force",
                              "parameters": {"form": "M1_I_A1"}},
                             {"name": "b", "chain": {"name": "M2_I_C3"}, "solver": "ide", "drive": "displacement",
                              "parameters": {"form": "M2_I_C3"}}],
                    applied_columns=("external_force", "activation", "insertion_displacement", "drive", "step"),
                    rate_hz=1000.0, contract_version=1)


def _write(tmp_path: Path, record: NodeRecord | GroupRecord) -> Path:
    bag = tmp_path / "bag"
    w = BagWriter(str(bag))
    w.add_topic("/arm/activation", "std_msgs/msg/Float64")
    w.add_topic("/arm/contractile_force", "geometry_msgs/msg/WrenchStamped")
    w.add_metadata(METADATA_NAME, record.to_record())
    w.close()
    return bag


@pytest.mark.parametrize("record", [NODE, GROUP], ids=["node", "group"])
def test_record_round_trips_through_a_bag(tmp_path, record):
    reader = BagReader(_write(tmp_path, record))
    raw = reader.metadata[METADATA_NAME]
    assert all(type(k) is str and type(v) is str for k, v in raw.items())     # an MCAP metadata map
    assert read_node_record(reader.metadata) == record
    assert set(raw) <= {k.value for k in MetaKey}
    assert (raw.get(MetaKey.KIND) == GROUP_KIND) is isinstance(record, GroupRecord)


def test_readers_use_the_same_keys(tmp_path):
    from muscle_ros.resim.core import json_field
    from muscle_ros.resim.group import is_group_bag
    from muscle_ros.ros.bag.replay import default_topics, target_names

    node_bag, group_bag = _write(tmp_path / "n", NODE), _write(tmp_path / "g", GROUP)
    meta = BagReader(node_bag).metadata[METADATA_NAME]
    assert json_field(meta, MetaKey.CHAIN, node_bag) == NODE.chain
    assert json_field(meta, MetaKey.PARAMETERS, node_bag) == NODE.parameters
    assert not is_group_bag(node_bag) and is_group_bag(group_bag)
    reader = BagReader(node_bag)
    assert default_topics(reader) == ["/arm/activation"]                     # a node recording: its inputs
    assert target_names(reader, ["/arm/activation"], "/leg") == {"/arm/activation": "/leg/activation"}


def test_missing_or_bad_keys_are_named():
    rec = NODE.to_record()
    for key in (MetaKey.CHAIN, MetaKey.NODE, MetaKey.CONTRACT_VERSION):
        with pytest.raises(RecordingError, match=f"no '{key.value}'"):
            NodeRecord.from_record({k: v for k, v in rec.items() if k != key})
    with pytest.raises(RecordingError, match="chain is not JSON"):
        NodeRecord.from_record({**rec, MetaKey.CHAIN.value: "{not json"})
    with pytest.raises(RecordingError, match="a group record"):
        NodeRecord.from_record(GROUP.to_record())
    with pytest.raises(RecordingError, match="expected 'group'"):
        GroupRecord.from_record(rec)
    bad = {**GROUP.to_record(), MetaKey.APPLIED_INPUT_LAYOUT.value: '{"rows": ["b", "a"], "columns": []}'}
    with pytest.raises(RecordingError, match="rows"):
        GroupRecord.from_record(bad)
    assert read_node_record({"other": {}}) is None


@pytest.mark.ros
@pytest.mark.parametrize("kind", ["single", "group"])
def test_a_node_writes_the_record_the_readers_read(domain_id, tmp_path, kind):
    """The nodes' own recordings: the record read back names the node, its chain(s) and layout."""
    pytest.importorskip("rclpy")
    import rclpy
    from rclpy.parameter import Parameter

    from muscle_ros.model import chain_from_dict
    from muscle_ros.ros.contract import APPLIED_NAMES

    bag = tmp_path / "rec"
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    try:
        if kind == "single":
            from muscle_ros.ros.nodes.single_node import MuscleNode

            node = MuscleNode("calf", namespace="/nr", context=ctx,
                              parameter_overrides=[Parameter("record", value=str(bag))])
        else:
            from muscle_ros.ros.nodes.group_node import MuscleGroupNode

            node = MuscleGroupNode("muscles", namespace="/nr", context=ctx, parameter_overrides=[
                Parameter("muscles", value=["a", "b"]), Parameter("b.form", value="M1_I_A1"),
                Parameter("record", value=str(bag))])
        for k in range(3):
            node._tick((k + 1) * 1_000_000)
        node.stop()
        node.destroy_node()
    finally:
        ctx.try_shutdown()
    rec = read_node_record(BagReader(bag).metadata)
    if kind == "single":
        assert isinstance(rec, NodeRecord)
        assert rec.node == "/nr/calf"
        assert chain_from_dict(rec.chain).to_dict() == rec.chain
        assert rec.parameters["record"] == str(bag)
    else:
        assert isinstance(rec, GroupRecord)
        assert rec.node == "/nr/muscles" and rec.names == ("a", "b")
        assert tuple(rec.applied_columns) == APPLIED_NAMES
        assert [chain_from_dict(m["chain"]).name for m in rec.muscles][1] == "M1_I_A1"
