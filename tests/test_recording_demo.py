"""muscle-ros demo end to end: node process + controller over DDS + bag + comparison + plot."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

pytest.importorskip("rclpy")

from muscle_ros.recording import BagReader
from test_recording_support import read_all_rosbags

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def test_demo_step_scenario(domain_id, tmp_path):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id))
    out = tmp_path / "demo"
    proc = subprocess.run([sys.executable, "-m", "muscle_ros", "demo", "--out", str(out), "--form", "M2_I_A1",
                           "--scenario", "step"], capture_output=True, text=True, timeout=120, env=env)
    assert proc.returncode == 0, proc.stdout + proc.stderr + (out / "node.log").read_text()
    assert f"plot:       {out / 'comparison.png'}" in proc.stdout
    result = json.loads((out / "comparison.json").read_text())
    assert result["form"] == "M2_I_A1" and result["steps"] >= 1000
    assert result["missing_steps"] == 0 and result["resets"] >= 1
    assert result["des_vs_recorded"]["p_kurcz"]["max_abs"] == 0.0   # the live DES node, reproduced exactly
    assert result["des_vs_ide"]["x"]["max_rel"] < 1e-6
    # the step: a = 1 at x_0 = 0 -> the contractile force settles at -(internal force) for M2_I
    # (one contractile element)
    last = result["static_states"][-1]
    assert last["inputs"]["activation"] == 1.0 and last["inputs"]["drive"] == "displacement"
    assert last["des"]["p_kurcz"] < -1.0
    assert (out / "comparison.png").stat().st_size > 20_000
    reader = BagReader(out / "bag")
    assert reader.complete and "muscle_ros" in reader.metadata
    msgs = read_all_rosbags(out / "bag")  # every message deserialises with rosbags
    topics = {t for t, _, _ in msgs}
    assert {"/muscle_demo/activation", "/muscle_demo/applied_input", "/muscle_demo/surface_points",
            "/diagnostics"} <= topics
