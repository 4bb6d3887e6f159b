"""README's sequence on a live node: ``muscle-ros record -o BAG <topics>`` then ``muscle-ros compare BAG``.

``record`` fetches the parameters of the muscle node behind the recorded topics over its
parameter services and writes the ``muscle_ros`` metadata record; with the node's
applied_input recorded, compare re-simulates the bag (exactly: the node is exact); without
it, compare exits 2 naming the missing topic and the record command that works."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

from muscle_ros.recording import BagReader  # noqa: E402
from ros_support import hold  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def _muscle_ros(domain: int, *args: str, timeout: float = 300.0) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    return subprocess.run([sys.executable, "-m", "muscle_ros", *args], capture_output=True, text=True,
                          timeout=timeout, env=env)


def test_record_then_compare_on_a_live_node_and_group(ros, domain_id, tmp_path):
    single = ros.node(domain_id, ["-r", "__ns:=/rc", "-p", "drive:=displacement", "-p", "solver:=ide",
                                  "-p", "rate_hz:=500", "-p", "stale_timeout_s:=0.0"])
    group = ros.node(domain_id, ["-r", "__ns:=/rg", "-p", "muscles:=[a,b]", "-p", "b.form:=M2_I_A1",
                                 "-p", "b.solver:=ide", "-p", "rate_hz:=500"], module="muscle_ros.group")
    probe = ros.probe(domain_id, bases=("/rc",), name="rc_probe")
    probe.wait_connected(timeout=30.0)
    bags = {"no_applied": tmp_path / "mybag", "single": tmp_path / "single", "group": tmp_path / "group"}
    topics = {"no_applied": ["/rc/contractile_force", "/rc/activation"],
              "single": ["/rc/contractile_force", "/rc/activation", "/rc/applied_input"],
              "group": ["/rg/muscles/state", "/rg/muscles/applied_input"]}
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id))
    logs = {k: tmp_path / f"record_{k}.log" for k in bags}
    procs = {k: subprocess.Popen([sys.executable, "-m", "muscle_ros", "record", "-o", str(bags[k]), *topics[k]],
                                 stdout=logs[k].open("w"), stderr=subprocess.STDOUT, text=True, env=env)
             for k in bags}
    ready = {"no_applied": "recording /rc/contractile_force", "single": "recording /rc/applied_input",
             "group": "recording /rg/muscles/applied_input"}
    end = time.monotonic() + 60
    while time.monotonic() < end and not all(ready[k] in logs[k].read_text() and "metadata" in logs[k].read_text()
                                             for k in bags):
        time.sleep(0.1)
    hold(probe, {"/rc/activation": 0.0}, 1.0)
    hold(probe, {"/rc/activation": 1.0}, 2.0)              # the muscle pulls against x_0 = 0: P_kurcz moves
    results = {}
    for proc in procs.values():
        proc.send_signal(signal.SIGINT)
    for k, proc in procs.items():
        proc.wait(60)
        results[k] = subprocess.CompletedProcess(proc.args, proc.returncode, logs[k].read_text(), "")
    for key, proc in results.items():
        assert proc.returncode == 0, (key, proc.stdout)
    assert "muscle node /rc/muscle: its parameters are in the bag's muscle_ros metadata" in results["single"].stdout
    assert "muscle group /rg/muscles: its parameters are in the bag's muscle_ros metadata" in results["group"].stdout
    assert "compare: ready" in results["single"].stdout and "compare: ready" in results["group"].stdout
    assert "needs /rc/applied_input" in results["no_applied"].stdout, results["no_applied"].stdout
    assert "note: `muscle-ros compare` also needs /rc/applied_input" in results["no_applied"].stdout
    assert "note:" not in results["single"].stdout and "note:" not in results["group"].stdout
    meta = BagReader(bags["single"]).metadata["muscle_ros"]
    assert json.loads(meta["parameters"])["solver"] == "ide" and json.loads(meta["chain"])["name"] == "M1_I_A1"
    assert meta["node"] == "/rc/muscle" and "muscle-ros record" in meta["source"]

    # compare: the README sequence without applied_input says what is missing and how to record it
    bad = _muscle_ros(domain_id, "compare", str(bags["no_applied"]))
    assert bad.returncode == 2, bad.stdout + bad.stderr
    assert "no /rc/applied_input topic" in bad.stderr
    assert "muscle-ros record -o BAG /rc/activation /rc/applied_input /rc/contractile_force" in bad.stderr

    ok = _muscle_ros(domain_id, "compare", str(bags["single"]), "--json", "--plot", str(tmp_path / "cmp.png"))
    assert ok.returncode == 0, ok.stderr
    out = json.loads(ok.stdout[ok.stdout.index("{"):])
    assert out["node"] == "/rc/muscle" and out["recorded_solver"] == "ide" and out["steps"] > 500, out
    assert out["recorded_outputs"]["p_kurcz"] > 500, out       # outputs matched to ticks by header stamp
    if out["missing_steps"] == 0:                               # every applied_input arrived: the node is exact
        assert float(out["ide_vs_recorded"]["p_kurcz"]["max_abs"]) < 1e-9, out
    assert float(out["des_vs_ide"]["p_kurcz"]["max_abs"]) > 0.0              # and it did move
    assert (tmp_path / "cmp.png").stat().st_size > 0

    grp = _muscle_ros(domain_id, "compare", str(bags["group"]), "--json")
    assert grp.returncode == 0, grp.stderr
    g = json.loads(grp.stdout[grp.stdout.index("{"):])
    assert g["node"] == "/rg/muscles" and [m["name"] for m in g["per_muscle"]] == ["a", "b"], g
    assert [m["solver"] for m in g["per_muscle"]] == ["des", "ide"] and g["steps"] > 500
    assert all(m["recorded_outputs"]["p_kurcz"] > 500 for m in g["per_muscle"]), g
    codes = ros.close()
    assert codes == [0, 0], ros.output()
    assert single is not None and group is not None


def test_compare_names_what_a_bag_without_metadata_lacks(tmp_path: Path):
    from muscle_ros.recording import BagWriter
    from recording_support import float64_cdr

    bag = tmp_path / "plain"
    w = BagWriter(bag)
    w.add_topic("/activation", "std_msgs/msg/Float64")
    w.write("/activation", float64_cdr(1.0), 10**18, 10**18)
    w.close()
    env = dict(os.environ)
    proc = subprocess.run([sys.executable, "-m", "muscle_ros", "compare", str(bag)], capture_output=True,
                          text=True, timeout=60, env=env)
    assert proc.returncode == 2
    assert "no 'muscle_ros' metadata record" in proc.stderr and "muscle-ros record -o BAG" in proc.stderr
    assert "-p record:=BAG" in proc.stderr
