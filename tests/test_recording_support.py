"""Shared helpers for the recording tests (no rclpy; no tests in this module)."""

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


def read_all_rosbags(bag: Path) -> list[tuple[str, int, object]]:
    from rosbags.highlevel import AnyReader

    out = []
    with AnyReader([bag], default_typestore=TS) as reader:
        for conn, t, raw in reader.messages():
            out.append((conn.topic, t, reader.deserialize(raw, conn.msgtype)))
    return out
