"""muscle-ros record over real DDS: a publisher process, the recorder process, SIGINT, read back."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
import yaml

pytest.importorskip("rclpy")

from muscle_ros.recording import BagReader
from muscle_ros.recording.qos import Reliability
from recording_support import read_all_rosbags

pytestmark = [pytest.mark.ros, pytest.mark.slow]

PUBLISHER = textwrap.dedent("""
    import sys, time, rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64
    from sensor_msgs.msg import JointState
    rclpy.init()
    node = rclpy.create_node("test_publisher")
    a = node.create_publisher(Float64, "/rec_test/activation", 10)
    js = node.create_publisher(JointState, "/rec_test/surface_points",
                               QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT))
    i = 0
    t_end = time.monotonic() + float(sys.argv[1])
    while time.monotonic() < t_end:
        a.publish(Float64(data=float(i)))
        m = JointState()
        m.name = ["x0", "x1", "x2"]
        m.position = [float(i), 0.5, 0.25]
        js.publish(m)
        i += 1
        time.sleep(0.005)
    print(i, flush=True)
""")


def _wait_for(log: Path, texts: tuple[str, ...], timeout: float = 90.0) -> None:
    """Until every one of ``texts`` is in the file ``log`` (start-up and discovery take seconds
    on a loaded machine: a fixed sleep is not enough)."""
    end = time.monotonic() + timeout
    while not all(t in log.read_text() for t in texts):
        assert time.monotonic() < end, f"{texts} not all in:\n{log.read_text()}"
        time.sleep(0.05)


def test_record_cli_sigint(domain_id, tmp_path):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id))
    bag = tmp_path / "recorded"
    log = tmp_path / "record.err"
    pub = subprocess.Popen([sys.executable, "-c", PUBLISHER, "120"], stdout=subprocess.PIPE, text=True, env=env)
    rec = subprocess.Popen([sys.executable, "-m", "muscle_ros", "record", "-o", str(bag),
                            "/rec_test/activation", "/rec_test/surface_points", "/rec_test/absent"],
                           stdout=subprocess.PIPE, stderr=log.open("w"), text=True, env=env)
    try:
        _wait_for(log, ("recording /rec_test/activation", "recording /rec_test/surface_points"))
        time.sleep(3.0)                         # ~200 Hz from the publisher
        rec.send_signal(signal.SIGINT)
        out, _ = rec.communicate(timeout=60)
    finally:
        pub.kill()
        pub.wait(20)
        if rec.poll() is None:
            rec.kill()
    assert rec.returncode == 0, log.read_text()
    assert "never appeared" in out and "/rec_test/absent" in out

    r = BagReader(bag)
    assert r.complete
    assert r.types == {"/rec_test/activation": "std_msgs/msg/Float64",
                       "/rec_test/surface_points": "sensor_msgs/msg/JointState"}
    assert r.topics["/rec_test/surface_points"].qos[0].reliability is Reliability.BEST_EFFORT
    assert r.topics["/rec_test/activation"].qos[0].reliability is Reliability.RELIABLE

    msgs = read_all_rosbags(bag)
    values = [m.data for t, _, m in msgs if t == "/rec_test/activation"]
    assert len(values) > 200
    assert values == [values[0] + k for k in range(len(values))]  # reliable: no gap once matched
    sp = [m for t, _, m in msgs if t == "/rec_test/surface_points"]
    assert len(sp) > 200 and sp[0].name == ["x0", "x1", "x2"]
    times = [t for _, t, _ in msgs]
    assert times == sorted(times) and abs(times[-1] / 1e9 - time.time()) < 60
    for m in BagReader(bag).messages(["/rec_test/activation"]):
        assert 0 < m.publish_time <= m.log_time + 1_000_000  # source stamp before reception (same clock)
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]}
    assert counts["/rec_test/activation"] == len(values)


def test_record_unwritable_output():
    proc = subprocess.run([sys.executable, "-m", "muscle_ros", "record", "-o", "/proc/nope_bag", "/x"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "cannot create bag directory /proc/nope_bag" in proc.stderr


LATE_PUBLISHER = textwrap.dedent("""
    import sys, time, rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64
    rclpy.init()
    node = rclpy.create_node("late_publisher_" + sys.argv[1])
    rel = ReliabilityPolicy.BEST_EFFORT if sys.argv[1] == "best_effort" else ReliabilityPolicy.RELIABLE
    pub = node.create_publisher(Float64, "/rec_test/late", QoSProfile(depth=10, reliability=rel))
    base = float(sys.argv[2])
    t_end = time.monotonic() + float(sys.argv[3])
    i = 0
    while time.monotonic() < t_end:
        pub.publish(Float64(data=base + i))
        i += 1
        time.sleep(0.01)
""")


def test_record_follows_a_late_best_effort_publisher(domain_id, tmp_path):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id))
    bag = tmp_path / "late"
    log = tmp_path / "record.err"
    reliable = subprocess.Popen([sys.executable, "-c", LATE_PUBLISHER, "reliable", "0", "120"], env=env)
    rec = subprocess.Popen([sys.executable, "-m", "muscle_ros", "record", "-o", str(bag), "/rec_test/late"],
                           stdout=subprocess.PIPE, stderr=log.open("w"), text=True, env=env)
    late = None
    try:
        _wait_for(log, ("recording /rec_test/late",))           # subscribed to the reliable one
        late = subprocess.Popen([sys.executable, "-c", LATE_PUBLISHER, "best_effort", "100000", "120"], env=env)
        _wait_for(log, ("now subscribed best effort",))         # (discovery of a late process: seconds)
        time.sleep(2.0)                                         # ~100 Hz from the late publisher
        rec.send_signal(signal.SIGINT)
        rec.communicate(timeout=20)
    finally:
        for p in (reliable, late):
            if p is not None:
                p.kill()
                p.wait(10)
        if rec.poll() is None:
            rec.kill()
    assert rec.returncode == 0, log.read_text()
    values = [m.data for _, _, m in read_all_rosbags(bag)]
    assert any(v < 100000 for v in values) and sum(v >= 100000 for v in values) > 50
