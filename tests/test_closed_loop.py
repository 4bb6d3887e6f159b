"""The closed-loop demo over real DDS: plant + biceps/triceps joint-space nodes, one bag, a plot."""

from __future__ import annotations

import os
from dataclasses import replace

import numpy as np
import pytest

pytest.importorskip("rclpy")

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def test_closed_loop_demo_records_and_plots(tmp_path):
    from muscle_ros.recording import BagReader
    from muscle_ros.recording.cdr_decode import decode_cdr
    from muscle_ros.tools.elbow import load_config, plot_closed_loop, run_closed_loop

    cfg = replace(load_config(), duration_s=2.0, targets=((0.0, 0.0), (0.5, 0.05)))
    bag = run_closed_loop(tmp_path, cfg, domain_id=os.getpid() % 200 + 20 + 13)
    r = BagReader(bag)
    counts = {t: info.message_count for t, info in r.topics.items()}
    # (a loaded machine makes the plant pause: skipped plant ticks are not published)
    for m in ("biceps", "triceps"):
        assert counts[f"/elbow/{m}/joint_torques"] > 200, counts
        assert counts[f"/elbow/{m}/activation"] > 20, counts
    assert counts["/joint_states"] > 200
    q = np.array([decode_cdr(m.data, "sensor_msgs/msg/JointState")["position"][0]
                  for m in r.messages(["/joint_states"])])
    assert np.all(np.isfinite(q)) and np.all(np.abs(q) < 0.5)
    assert q[-1] > q[len(q) // 4]          # it moves towards the raised target
    png = plot_closed_loop(bag, tmp_path / "closed_loop.png")
    assert png.stat().st_size > 10_000
