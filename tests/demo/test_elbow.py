"""The closed-loop demo over real DDS: plant + one biceps/triceps joint-space group node, one bag, a plot."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

pytest.importorskip("rclpy")

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def test_closed_loop_demo_records_and_plots(domain_id, tmp_path):
    from muscle_ros.recording import BagReader
    from muscle_ros.recording.cdr_decode import decode_cdr
    from muscle_ros.demo.elbow import load_config, plot_closed_loop, run_closed_loop

    cfg = replace(load_config(), duration_s=2.0, targets=((0.0, 0.0), (0.5, 0.05)))
    bag = run_closed_loop(tmp_path, cfg, domain_id=domain_id)
    r = BagReader(bag)
    counts = {t: info.message_count for t, info in r.topics.items()}
    # (a loaded machine makes the plant pause: skipped plant ticks are not published)
    for topic in ("/elbow/joint_torques", "/elbow/muscles/moment", "/elbow/muscles/state"):
        assert counts[topic] > 200, counts
    assert counts["/elbow/muscles/activation"] > 20, counts
    tq = [decode_cdr(m.data, "sensor_msgs/msg/JointState") for m in r.messages(["/elbow/joint_torques"])]
    assert list(tq[-1]["name"]) == ["elbow"]
    last = decode_cdr(list(r.messages(["/elbow/muscles/moment"]))[-1].data, "sensor_msgs/msg/JointState")
    assert list(last["name"]) == ["biceps", "triceps"] and last["position"][0] > 0 > last["position"][1]
    assert counts["/joint_states"] > 200
    q = np.array([decode_cdr(m.data, "sensor_msgs/msg/JointState")["position"][0]
                  for m in r.messages(["/joint_states"])])
    assert np.all(np.isfinite(q)) and np.all(np.abs(q) < 0.5)
    assert q[-1] > q[len(q) // 4]          # it moves towards the raised target
    png = plot_closed_loop(bag, tmp_path / "closed_loop.png")
    assert png.stat().st_size > 10_000
