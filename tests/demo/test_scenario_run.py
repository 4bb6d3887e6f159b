"""muscle-ros demo end to end: node process + controller over DDS + bag + comparison + plot."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

pytest.importorskip("rclpy")

import numpy as np

from joint_support import isometric_p_kurcz
from muscle_ros.recording import BagReader
from muscle_ros.resim.single import load_comparison
from recording_support import read_all_rosbags

pytestmark = [pytest.mark.ros, pytest.mark.slow]


@pytest.fixture(scope="module")
def demo(module_domain_id, tmp_path_factory):
    """A run of ``muscle-ros demo --scenario complex`` (M2_I_A1): (output dir, process).  A run
    whose node reported in its diagnostics that it could not hold its rate (a starved process:
    its receive times, and so its held inputs, come late) is run once more; a second such run is
    the result."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(module_domain_id))
    for attempt in range(2):
        out = tmp_path_factory.mktemp("demo") / "demo"
        proc = subprocess.run([sys.executable, "-m", "muscle_ros", "demo", "--out", str(out), "--form", "M2_I_A1",
                               "--scenario", "complex"], capture_output=True, text=True, timeout=180, env=env)
        overloaded = proc.returncode == 1 and ("the machine could not hold the node's rate" in proc.stdout
                                               or "some ticks ran late" in proc.stdout)
        if not overloaded or attempt:
            return out, proc
        print(f"first demo run on an overloaded machine, once more:\n{proc.stdout}")
    raise AssertionError("unreachable")


def test_demo_complex_scenario_is_the_scenario(demo):
    """The README's main job with the scenario whose part changes (release, reset, drive switch)
    are where a node can invent inputs: exit 0 only when the live run is the scenario, checked here
    against the offline simulation independently of the demo's own check."""
    out, proc = demo
    assert proc.returncode == 0, proc.stdout + proc.stderr + (out / "node.log").read_text()
    assert f"plot:       {out / 'comparison.png'}" in proc.stdout
    result = json.loads((out / "comparison.json").read_text())
    assert result["form"] == "M2_I_A1" and result["steps"] >= 5000
    assert result["missing_steps"] == 0 and result["resets"] >= 3
    assert result["des_vs_recorded"]["p_kurcz"]["max_abs"] == 0.0   # the live DES node, reproduced exactly
    assert result["des_vs_ide"]["x"]["max_rel"] < 1e-6
    # the last part (step: a = 1 at x_0 = 0): the contractile force settles at the isometric force
    last = result["static_states"][-1]
    assert last["inputs"]["activation"] == 1.0 and last["inputs"]["drive"] == "displacement"
    iso = isometric_p_kurcz("M2_I_A1", 0.0)
    assert last["des"]["p_kurcz"] == pytest.approx(iso, rel=1e-4)    # ~1.2 s into the step: slowest mode e^-12
    # sane: every part found, as long as the scenario's, compared on nearly all its ticks (not a
    # vacuous check), within the force bound of the offline run, no input outside the scenario's range
    sanity = result["sanity"]
    assert sanity["ok"], sanity["problems"]
    assert [p["name"] for p in sanity["parts"]] == ["eccentric", "isokinetic", "step"]
    for part in sanity["parts"]:
        assert part["compared"] >= 0.9 * part["ticks_expected"], part
        assert part["max_force_dev_n"] <= sanity["force_bound_n"], part
        assert part["ticks_live"] >= part["ticks_expected"] - 5, part
    assert sanity["inputs_in_range"]
    # independently of the check: the largest force within 5x the isometric force, the applied
    # x_0 within the scenario's [-10 mm, 0] (plus a steady ramp's bounded continuation)
    cmp = load_comparison(out / "bag")
    assert np.nanmax(np.abs(cmp.recorded["p_kurcz"])) <= 5 * abs(iso)
    assert cmp.applied[:, 2].min() >= -0.010 - 1e-6 and cmp.applied[:, 2].max() <= 0.0
    assert cmp.applied[:, 0].max() <= 10.0 and cmp.applied[:, 0].min() >= 0.0
    assert (out / "comparison.png").stat().st_size > 20_000
    reader = BagReader(out / "bag")
    assert reader.complete and "muscle_ros" in reader.metadata
    msgs = read_all_rosbags(out / "bag")  # every message deserialises with rosbags
    topics = {t for t, _, _ in msgs}
    assert {"/muscle_demo/activation", "/muscle_demo/applied_input", "/muscle_demo/surface_points",
            "/muscle_demo/insertion_displacement_stamped", "/diagnostics"} <= topics


def _events(bag):
    """The node's events in a bag: (kind, message) of its '<fqn>: event' statuses, in order."""
    out = []
    for topic, _t, msg in read_all_rosbags(bag):
        if topic == "/diagnostics":
            out += [(st.hardware_id, st.message) for st in msg.status if st.name.endswith(": event")]
    return out


def test_a_replay_of_the_demo_bag_reproduces_its_events_and_inputs(demo, domain_id, tmp_path):
    """The demo's bag replayed into a fresh recording node (another namespace): the same resets and
    drive changes in the same order, and the same applied inputs tick by tick (aligned at the first
    reset) on >= 99 % of the ticks."""
    out, proc = demo
    assert proc.returncode == 0, proc.stdout + proc.stderr
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id))
    bag2 = tmp_path / "replayed"
    node = subprocess.Popen([sys.executable, "-m", "muscle_ros.node", "--ros-args", "-r", "__ns:=/again",
                             "-r", "__node:=muscle", "-p", "form:=M2_I_A1", "-p", "input_delay:=0.02",
                             "-p", "dejitter:=false", "-p", f"record:={bag2}"],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        rep = subprocess.run([sys.executable, "-m", "muscle_ros", "replay", str(out / "bag"), "--namespace", "/again",
                              "--wait", "60"], capture_output=True, text=True, timeout=180, env=env)
        assert rep.returncode == 0, rep.stdout + rep.stderr
        stats = json.loads(rep.stdout.strip().splitlines()[-1])
        assert stats["events"]["reset"] == 3 and stats["events"]["parameters"] >= 3, stats
        time.sleep(0.5)
    finally:
        node.send_signal(signal.SIGINT)
        log = node.communicate(timeout=30)[0]
    assert node.returncode == 0, log
    first, again = _events(out / "bag"), _events(bag2)
    assert [k for k, _ in first] == [k for k, _ in again] and len(first) >= 6
    assert [m for k, m in first if k == "parameters"] == [m for k, m in again if k == "parameters"]
    # tick by tick from the first reset (by stamp: a skipped tick is a gap, not a shift)
    rows = []
    for cmp in (load_comparison(out / "bag"), load_comparison(bag2)):
        tick = np.round(cmp.t * 1000.0).astype(np.int64)
        r = int(np.flatnonzero(cmp.applied[:, 4] == 1)[1])
        rows.append(dict(zip((tick[r:] - tick[r]).tolist(), cmp.applied[r:], strict=True)))
    # aligned at the first reset, give or take the ticks by which a service call's latency can move
    # it (the stamped x_0 path is placed by its stamps, the reset by when the call arrives): 3, and
    # as many more as the replayer was late (a reset called 4.6 ms late landed 4 ticks off, once in CI)
    reach = 3 + int(np.ceil(stats["max_lateness_ms"]))
    best = None
    for shift in range(-reach, reach + 1):
        common = sorted(set(rows[0]) & {k - shift for k in rows[1]} & set(range(5000)))
        # equal, x_0 to rounding (the same line through other knots when a sample came late)
        same = np.array([np.array_equal(rows[0][k][[0, 1, 3]], rows[1][k + shift][[0, 1, 3]])
                         and abs(rows[0][k][2] - rows[1][k + shift][2]) <= 1e-12 for k in common])
        if best is None or same.mean() > best[1].mean():
            best = (shift, same, common)
    shift, same, common = best
    # every tick both nodes ran is compared: only ticks a node skipped under load (gaps in its
    # stamps, counted in its diagnostics) are missing, and at most 10 % of them
    span = set(range(5000))
    lost = len(span - set(rows[0])) + len(span - {k - shift for k in rows[1]})
    assert lost <= 500 and len(common) >= 4900 - lost, (len(common), lost)
    # a replayer that was itself starved (late by more than 2 ms) sends some samples late, which the
    # node then applies late: only then is less than 99 % (but still 95 %) identical accepted
    floor = 0.99 if stats["max_lateness_ms"] <= 2.0 else 0.95
    assert same.mean() >= floor, (shift, same.mean(), stats["max_lateness_ms"],
                                  [k for k, ok in zip(common, same, strict=True) if not ok][:20])
