"""muscle-ros record over real DDS: a publisher process, the recorder process, SIGINT, read back."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest
import yaml

pytest.importorskip("rclpy")

from muscle_ros.recording import BagReader
from muscle_ros.recording.qos import Reliability
from test_recording_support import read_all_rosbags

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


def test_record_cli_sigint(tmp_path):
    env = dict(os.environ, ROS_DOMAIN_ID=str(os.getpid() % 200 + 20))
    bag = tmp_path / "recorded"
    pub = subprocess.Popen([sys.executable, "-c", PUBLISHER, "120"], stdout=subprocess.PIPE, text=True, env=env)
    rec = subprocess.Popen([sys.executable, "-m", "muscle_ros", "record", "-o", str(bag),
                            "/rec_test/activation", "/rec_test/surface_points", "/rec_test/absent"],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        assert rec.stdout is not None
        first = rec.stdout.readline()          # printed once the bag is open (start-up is slow under load)
        assert first.startswith("recording 3 topic(s)"), first
        time.sleep(3.0)
        rec.send_signal(signal.SIGINT)
        out, err = rec.communicate(timeout=60)
    finally:
        pub.kill()
        pub.wait(20)
        if rec.poll() is None:
            rec.kill()
    assert rec.returncode == 0, err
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


def test_record_follows_a_late_best_effort_publisher(tmp_path):
    env = dict(os.environ, ROS_DOMAIN_ID=str(os.getpid() % 200 + 20))
    bag = tmp_path / "late"
    reliable = subprocess.Popen([sys.executable, "-c", LATE_PUBLISHER, "reliable", "0", "12"], env=env)
    rec = subprocess.Popen([sys.executable, "-m", "muscle_ros", "record", "-o", str(bag), "/rec_test/late"],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        time.sleep(2.0)
        # participant discovery of the late process took 2.3 s under load: give it time
        late = subprocess.Popen([sys.executable, "-c", LATE_PUBLISHER, "best_effort", "100000", "5"], env=env)
        late.wait(30)
        rec.send_signal(signal.SIGINT)
        out, err = rec.communicate(timeout=20)
    finally:
        reliable.kill()
        reliable.wait(10)
        if rec.poll() is None:
            rec.kill()
    assert rec.returncode == 0, err
    assert "now subscribed best effort" in err
    values = [m.data for _, _, m in read_all_rosbags(bag)]
    assert any(v < 100000 for v in values) and sum(v >= 100000 for v in values) > 50
