"""`record` on the node: the bag opens with rosbags' AnyReader and re-simulates exactly;
an unwritable path stops start-up; an I/O error mid-run is reported while publishing goes on."""

from __future__ import annotations

import os
import resource
import signal
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")
pytest.importorskip("rosbags")

from muscle_ros.model import Drive, form, make_stepper
from recording_support import read_all_rosbags, record_live_node

pytestmark = [pytest.mark.ros]


@pytest.mark.slow
def test_recorded_bag_opens_with_anyreader_and_matches_offline(ros, tmp_path):
    from rosbags.highlevel import AnyReader

    bag = tmp_path / "run"
    # activation NaN: rejected, still recorded as received
    record_live_node(ros, bag, "/rec", [(("external_force", 5.0 + 0.1 * k), ("activation", 0.5),
                                         ("activation", float("nan"))) for k in range(60)],
                     params=("-p", "form:=M2_I_A1"))
    with AnyReader([bag]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert counts["/rec/external_force"] >= 55 and counts["/rec/activation"] >= 110
        assert counts["/rec/applied_input"] == counts["/rec/surface_points"] == counts["/rec/contractile_force"]
        assert counts["/rec/lengths"] == counts["/rec/applied_input"]
        assert counts["/rec/applied_input"] > 1000 and counts["/diagnostics"] >= 1
        applied, points = {}, {}
        acts = []
        for conn, t, raw in reader.messages():
            m = reader.deserialize(raw, conn.msgtype)
            if conn.topic == "/rec/applied_input":
                applied[m.header.stamp.sec * 10**9 + m.header.stamp.nanosec] = np.array(m.position)
            elif conn.topic == "/rec/surface_points":
                points[m.header.stamp.sec * 10**9 + m.header.stamp.nanosec] = np.array(m.position)
            elif conn.topic == "/rec/activation":
                acts.append(m.data)
            assert t > 0
    assert any(np.isnan(a) for a in acts)          # inputs are recorded as received
    st = make_stepper(form("M2_I_A1"), "des", 1000.0)
    stamps = sorted(applied)
    assert applied[stamps[0]][4] == 1.0 and all(np.diff([applied[s][4] for s in stamps]) == 1)
    for s in stamps:
        pz, a, x, drv, _ = applied[s][:5]
        st.step(pz, a, x, Drive.FORCE if drv == 0.0 else Drive.DISPLACEMENT)
        assert np.array_equal(points[s], st.x)
    # compare re-simulates the lengths too: the recording's bits
    from muscle_ros.resim import compare_bag

    r = compare_bag(bag).to_json()
    assert r["recorded_outputs"]["lengths"] == len(stamps)
    assert r["des_vs_recorded"]["lengths"]["max_abs"] == 0.0


def test_unwritable_record_path_stops_start_up(ros, domain_id, tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    (ro / "bag").mkdir()
    (ro / "bag" / "something").write_text("x")          # existing, non-empty: never overwritten
    node = ros.node(domain_id, ["-p", f"record:={ro / 'bag'}"])
    end = time.monotonic() + 30
    while node.alive() and time.monotonic() < end:
        time.sleep(0.05)
    rc = node.stop()
    assert rc == 2, node.output
    assert "parameter 'record'" in node.output and str(ro / "bag") in node.output


def _small_files() -> None:
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)         # writes beyond the limit fail with EFBIG
    resource.setrlimit(resource.RLIMIT_FSIZE, (200_000, 200_000))


@pytest.mark.slow
def test_io_error_mid_run_is_reported_and_publishing_goes_on(ros, domain_id, tmp_path):
    bag = tmp_path / "full"
    node = ros.node(domain_id, ["-r", "__ns:=/full", "-p", f"record:={bag}"], preexec_fn=_small_files)
    probe = ros.probe(domain_id, bases=("/full",), listen=("applied_input",), name="full_probe")
    probe.wait_connected(timeout=20.0)
    end = time.monotonic() + 25
    while time.monotonic() < end:
        d = probe.diagnostics("/full/muscle")
        if d and d[-1]["recording_error"]:
            break
        probe.publish("/full/activation", 0.5)
        time.sleep(0.05)
    d = probe.diagnostics("/full/muscle")[-1]
    assert d["recording_error"], "the file size limit never hit the recording"
    assert d["_level"] == "2" and "recording failed" in d["_message"]
    n0 = probe.count("/full/applied_input")
    time.sleep(1.0)
    assert probe.count("/full/applied_input") - n0 > 800      # still publishing at ~1 kHz
    assert node.alive()
    (rc,) = ros.close()
    assert rc == 0, node.output
    assert "recording" in node.output and "failed" in node.output
    assert Path(bag).is_dir()


QOS_PUBLISHER = """
import sys, time, rclpy
from rclpy.duration import Duration
from rclpy.qos import QoSProfile, ReliabilityPolicy, DurabilityPolicy, LivelinessPolicy
from std_msgs.msg import Float64
rclpy.init()
node = rclpy.create_node("qos_controller")
qos = QoSProfile(depth=3, reliability=ReliabilityPolicy.BEST_EFFORT,
                 durability=DurabilityPolicy.TRANSIENT_LOCAL, deadline=Duration(seconds=0.1),
                 lifespan=Duration(seconds=2), liveliness=LivelinessPolicy.MANUAL_BY_TOPIC,
                 liveliness_lease_duration=Duration(seconds=1))
pub = node.create_publisher(Float64, "/qos/activation", qos)
wait = time.monotonic() + 60
while pub.get_subscription_count() == 0 and time.monotonic() < wait:   # the node is up
    time.sleep(0.05)
assert pub.get_subscription_count() > 0, "the muscle node never subscribed"
end = time.monotonic() + float(sys.argv[1])
while time.monotonic() < end:
    pub.publish(Float64(data=0.5))
    time.sleep(0.02)
rclpy.shutdown()
"""


@pytest.mark.slow
def test_offered_qos_are_the_real_publishers(ros, domain_id, tmp_path):
    """Inputs: the QoS a controller in another process really offers (from the graph, as
    rosbag2's recorder stores it); outputs: the node's own publishers'; no publisher: []."""
    import subprocess
    import sys

    import yaml
    from mcap.reader import make_reader

    from recording_support import rosbag2_mcap_metadata

    bag = tmp_path / "qos"
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain_id)}
    node = ros.node(domain_id, ["-r", "__ns:=/qos", "-p", f"record:={bag}"])
    pub = subprocess.Popen([sys.executable, "-c", QOS_PUBLISHER, "3"], env=env)
    try:
        assert pub.wait(timeout=90) == 0
    finally:
        if pub.poll() is None:
            pub.kill()
    rc = node.stop(signal.SIGINT)
    assert rc == 0, node.output
    inf = {"sec": 9223372036, "nsec": 854775807}
    controller = {"history": "unknown", "depth": 0, "reliability": "best_effort", "durability": "transient_local",
                  "deadline": {"sec": 0, "nsec": 100_000_000}, "lifespan": {"sec": 2, "nsec": 0},
                  "liveliness": "manual_by_topic", "liveliness_lease_duration": {"sec": 1, "nsec": 0},
                  "avoid_ros_namespace_conventions": False}
    own = {"history": "unknown", "depth": 0, "reliability": "reliable", "durability": "volatile",
           "deadline": inf, "lifespan": inf, "liveliness": "automatic", "liveliness_lease_duration": inf,
           "avoid_ros_namespace_conventions": False}
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    meta = {t["topic_metadata"]["name"]: (t["topic_metadata"]["offered_qos_profiles"], t["message_count"])
            for t in info["topics_with_message_count"]}
    with open(bag / "qos_0.mcap", "rb") as f:
        channels = {c.topic: yaml.safe_load(c.metadata["offered_qos_profiles"])
                    for c in make_reader(f).get_summary().channels.values()}
    record = {k: v["qos"] for k, v in rosbag2_mcap_metadata(bag / "qos_0.mcap")["topics"].items()}
    expected = {"/qos/activation": [controller], "/qos/external_force": [],
                "/qos/insertion_displacement": [], "/qos/insertion_displacement_stamped": [],
                "/qos/excitation": [], "/qos/emg": [],
                **{f"/qos/{n}": [own] for n in ("contractile_force", "origin_force", "surface_points",
                                                "lengths", "applied_input")}, "/diagnostics": [own]}
    assert meta["/qos/activation"][1] >= 10
    assert {k: v[0] for k, v in meta.items()} == expected
    assert channels == expected and record == expected


@pytest.mark.slow
def test_node_splits_its_recording_and_split_bag_compares(ros, tmp_path):
    """record_max_duration_s: the node's bag is split into <dir>_0.mcap, _1, …; every file is
    read (ours, rosbags) and compare re-simulates across the files."""
    from muscle_ros.recording import BagReader
    from muscle_ros.resim import compare_bag

    bag = tmp_path / "split"
    record_live_node(ros, bag, "/spl", [(("activation", 0.5 if k < 100 else 1.0),) for k in range(200)],
                     params=("-p", "form:=M2_I_A1", "-p", "record_max_duration_s:=0.5"), settle_s=0.5,
                     name="split_probe")
    r = BagReader(bag)
    assert r.complete and len(r.mcap_paths) >= 3, r.mcap_paths
    assert [p.name for p in r.mcap_paths] == [f"split_{k}.mcap" for k in range(len(r.mcap_paths))]
    msgs = read_all_rosbags(bag)
    assert len(msgs) == r.message_count
    stamps = [t for topic, t, _ in msgs if topic == "/spl/applied_input"]
    assert stamps == sorted(stamps) and len(stamps) == r.topics["/spl/applied_input"].message_count
    summary = compare_bag(bag).to_json()
    assert summary["steps"] == len(stamps) and summary["missing_steps"] == 0
    assert summary["des_vs_recorded"]["p_kurcz"]["max_rel"] < 1e-9
