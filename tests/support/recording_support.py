"""Shared helpers for the recording tests (no tests in this module; rclpy only through the
conftest harness that `record_live_node` is given)."""

from __future__ import annotations

import struct
from pathlib import Path

from rosbags.typesys import Stores, get_typestore

TS = get_typestore(Stores.ROS2_JAZZY)


def float64_cdr(value: float) -> bytes:
    return b"\x00\x01\x00\x00" + struct.pack("<d", value)


def joint_state_cdr(i: int, n: int = 5) -> bytes:
    import numpy as np

    cls = TS.types["sensor_msgs/msg/JointState"]
    hdr = TS.types["std_msgs/msg/Header"](stamp=TS.types["builtin_interfaces/msg/Time"](sec=i, nanosec=7),
                                          frame_id="muscle")
    msg = cls(header=hdr, name=[f"x{j}" for j in range(n)], position=np.arange(n, dtype=np.float64) * i,
              velocity=np.zeros(n), effort=np.ones(n))
    return bytes(TS.serialize_cdr(msg, "sensor_msgs/msg/JointState"))


def stamped_joint_state_cdr(stamp: int, names, pos, vel=(), eff=()) -> bytes:
    """A sensor_msgs/msg/JointState stamped ``stamp`` [ns], as the node publishes its JointState outputs."""
    import numpy as np

    hdr = TS.types["std_msgs/msg/Header"](
        stamp=TS.types["builtin_interfaces/msg/Time"](sec=stamp // 10**9, nanosec=stamp % 10**9), frame_id="")
    msg = TS.types["sensor_msgs/msg/JointState"](header=hdr, name=list(names), position=np.asarray(pos, float),
                                                 velocity=np.asarray(vel, float), effort=np.asarray(eff, float))
    return bytes(TS.serialize_cdr(msg, "sensor_msgs/msg/JointState"))


def wrench_cdr(i: int, force_x: float) -> bytes:
    """A geometry_msgs/msg/WrenchStamped as the node publishes contractile/origin force."""
    cls = TS.types["geometry_msgs/msg/WrenchStamped"]
    hdr = TS.types["std_msgs/msg/Header"](stamp=TS.types["builtin_interfaces/msg/Time"](sec=i, nanosec=7),
                                          frame_id="muscle")
    v3 = TS.types["geometry_msgs/msg/Vector3"]
    msg = cls(header=hdr, wrench=TS.types["geometry_msgs/msg/Wrench"](force=v3(x=force_x, y=0.0, z=0.0),
                                                                      torque=v3(x=0.0, y=0.0, z=0.0)))
    return bytes(TS.serialize_cdr(msg, "geometry_msgs/msg/WrenchStamped"))


def read_all_rosbags(bag: Path) -> list[tuple[str, int, object]]:
    from rosbags.highlevel import AnyReader

    out = []
    with AnyReader([bag], default_typestore=TS) as reader:
        for conn, t, raw in reader.messages():
            out.append((conn.topic, t, reader.deserialize(raw, conn.msgtype)))
    return out


def rosbag2_mcap_metadata(mcap_path: Path) -> dict:
    """The ``rosbag2`` record as rosbag2_storage_mcap (Jazzy) reads it back: a port of
    MCAPStorage::read_metadata (rosbag2_storage_mcap/src/mcap_storage.cpp) and
    YAML::convert<BagMetadata>::decode (rosbag2_storage/include/rosbag2_storage/yaml.hpp) as
    of ros2/rosbag2 jazzy 64717ee802a29b15acdcecd36f3f8ef286ad18b8.  Raises KeyError/TypeError
    where yaml-cpp's ``node[key].as<T>()`` would throw (a missing key, e.g. because the text is
    wrapped in ``rosbag2_bagfile_information:``)."""
    import yaml
    from mcap.reader import make_reader

    with open(mcap_path, "rb") as f:
        records = [m for m in make_reader(f).iter_metadata() if m.name == "rosbag2"]
    assert len(records) == 1, f"{len(records)} rosbag2 metadata records"
    node = yaml.safe_load(records[0].metadata["serialized_metadata"])
    version = int(node["version"])
    out = {
        "version": version,
        "storage_identifier": str(node["storage_identifier"]),
        "duration_ns": int(node["duration"]["nanoseconds"]),
        "starting_time_ns": int(node["starting_time"]["nanoseconds_since_epoch"]),
        "message_count": int(node["message_count"]),
        "relative_file_paths": [str(p) for p in node["relative_file_paths"]],
        "topics": {},
    }
    for info in node["topics_with_message_count"]:
        tm = info["topic_metadata"]
        profiles = tm["offered_qos_profiles"]
        if version >= 9:   # a YAML sequence of mappings with string enums
            assert isinstance(profiles, list), profiles
            for p in profiles:
                for key in ("history", "reliability", "durability", "liveliness"):
                    assert isinstance(p[key], str), (key, p[key])
                for key in ("deadline", "lifespan", "liveliness_lease_duration"):
                    int(p[key]["sec"]), int(p[key]["nsec"])
                int(p["depth"]), bool(p["avoid_ros_namespace_conventions"])
        out["topics"][str(tm["name"])] = {"type": str(tm["type"]), "serialization_format":
                                          str(tm["serialization_format"]), "qos": profiles,
                                          "type_description_hash": str(tm["type_description_hash"]),
                                          "message_count": int(info["message_count"])}
    if version >= 3:
        str(node["compression_format"]), str(node["compression_mode"])
    if version >= 5:
        out["files"] = [{"path": str(f["path"]), "message_count": int(f["message_count"])} for f in node["files"]]
    if version >= 6:
        assert isinstance(node["custom_data"], dict), node["custom_data"]
        out["custom_data"] = dict(node["custom_data"])
    if version >= 8:
        out["ros_distro"] = str(node["ros_distro"])
    return out


def record_live_node(ros, bag: Path, ns: str, steps, params: tuple[str, ...] = (), settle_s: float = 1.2,
                     name: str = "rec_probe", timeout: float = 20.0):
    """A muscle node in namespace ``ns`` recording to ``bag``, driven by a probe: each of ``steps``
    (a sequence of (input topic, value)) published, 10 ms apart; ``settle_s`` more, then the
    probe closed and the node stopped (SIGINT, exit 0).  ``ros`` is the conftest harness; the
    stopped NodeProcess is returned."""
    import time

    domain = ros.domain()
    node = ros.node(domain, ["-r", f"__ns:={ns}", "-p", f"record:={bag}", *params])
    probe = ros.probe(domain, bases=(ns,), listen=("applied_input",), name=name)
    probe.wait_connected(timeout=timeout)
    for values in steps:
        for topic, value in values:
            probe.publish(f"{ns}/{topic}", value)
        time.sleep(0.01)
    time.sleep(settle_s)
    assert ros.close() == [0], node.output
    return node
