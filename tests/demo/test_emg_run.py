"""muscle-ros demo --emg end to end: node + synthetic EMG amplifier over DDS + bag + compare + figure."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import pytest

pytest.importorskip("rclpy")

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def test_emg_demo_runs_compares_exactly_and_plots(domain_id, tmp_path):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id))
    out = tmp_path / "emg"
    proc = subprocess.run([sys.executable, "-m", "muscle_ros", "demo", "--emg", "--out", str(out)],
                          capture_output=True, text=True, timeout=180, env=env)
    log = (out / "node.log").read_text() if (out / "node.log").exists() else ""
    assert proc.returncode == 0, proc.stdout + proc.stderr + log
    assert f"plot:       {out / 'emg_run.png'}" in proc.stdout
    r = json.loads((out / "comparison.json").read_text())
    assert r["steps"] >= 4000 and r["activation"]["activation_dynamics"] == "first_order"
    assert r["activation"]["activation_vs_excitation"]["max_abs"] == 0.0
    assert r["des_vs_recorded"]["p_kurcz"]["max_abs"] == 0.0 and r["des_vs_recorded"]["lengths"]["max_abs"] == 0.0
    keep = os.environ.get("MUSCLE_ROS_KEEP_DEMO")
    if keep:                                     # to look at the figure
        shutil.copy(out / "emg_run.png", keep)
    assert (out / "emg_run.png").stat().st_size > 50_000
    # isometric: the full-level burst pulls close to the isometric force at a = 1, never beyond it
    from muscle_ros.model import form
    from muscle_ros.model.geometry import isometric_force
    from muscle_ros.resim.single import load_comparison

    pk = load_comparison(out / "bag").recorded["p_kurcz"]
    full = isometric_force(form("M1_I_A1"), 1.0)
    assert 0.8 * full > pk.min() >= 1.01 * full, (pk.min(), full)      # (a transient overshoot of < 1 %)
