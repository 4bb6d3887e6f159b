"""A node with use_sim_time over real DDS: waiting for /clock, driven by `muscle-ros replay --clock`
at several rates (ticks on sim time, re-simulated exactly), and a /clock that jumps back."""

from __future__ import annotations

import os
from itertools import pairwise
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

from muscle_ros.recording import BagReader, BagWriter  # noqa: E402
from muscle_ros.recording.cdr_decode import decode_cdr  # noqa: E402
from recording_support import float64_cdr  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.slow]

T0 = 1_700_000_000_000_000_000          # the bag's (and so the sim clock's) start
RATE_HZ = 250                           # a 4 ms period: a 40 Hz /clock at rate 2 (50 ms) holds 12-13 ticks,
P = 4_000_000                           # more than max_catch_up (10); and light enough for a loaded machine
ACTS = [round(0.1 * k, 1) for k in range(1, 11)]   # 10 activations, 100 ms apart (> one 40 Hz /clock step at rate 2)
T_END = T0 + 1_900_000_000                         # the bag's last message (sim time)


def _input_bag(path: Path, ns: str) -> Path:
    w = BagWriter(path)
    w.add_topic(f"{ns}/external_force", "std_msgs/msg/Float64")
    w.add_topic(f"{ns}/activation", "std_msgs/msg/Float64")
    w.add_metadata("muscle_ros", {"form": "M2_I_A1"})
    for k, a in enumerate(ACTS):
        t = T0 + k * 100_000_000
        w.write(f"{ns}/external_force", float64_cdr(5.0), t, t)
        w.write(f"{ns}/activation", float64_cdr(a), t + 1000, t)
    w.write(f"{ns}/external_force", float64_cdr(5.0), T_END, T_END)   # /clock runs on 1 s past the last activation
    w.close()
    return path


def _replay(domain: int, bag: Path, *args: str) -> subprocess.Popen[str]:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    return subprocess.Popen([sys.executable, "-m", "muscle_ros", "replay", str(bag), "--wait", "10", "--clock", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)


def _statuses(bag: Path, name: str) -> list[dict[str, object]]:
    out = []
    for m in BagReader(bag).messages(["/diagnostics"]):
        for st in decode_cdr(m.data, "diagnostic_msgs/msg/DiagnosticArray")["status"]:
            if st["name"] == name:
                out.append({**{kv["key"]: kv["value"] for kv in st["values"]}, "_message": st["message"],
                            "_level": st["level"]})
    return out


def _grid(t: list[int]) -> int:
    """Consecutive tick stamps are whole periods apart; returns the ticks skipped between them."""
    gaps = [b - a for a, b in pairwise(t)]
    assert all(g > 0 and g % P == 0 for g in gaps), sorted(set(gaps))[:10]
    return sum(g // P - 1 for g in gaps)


def _wait_paused(probe, fqn: str, node) -> dict[str, str]:
    end = time.monotonic() + 60.0
    while True:
        d = probe.diagnostics(fqn)
        if d and d[-1].get("clock") == "paused":
            return d[-1]
        assert time.monotonic() < end and node.alive(), node.output
        time.sleep(0.1)


def _wait_waiting_for_clock(probe, fqn: str, node) -> dict[str, str]:
    end = time.monotonic() + 90.0
    while True:
        d = probe.diagnostics(fqn)
        if len(d) >= 2:
            return d[-1]
        assert time.monotonic() < end and node.alive(), node.output
        time.sleep(0.1)


def _sim_node(ros, domain_id, tmp_path, ns):
    """The input bag for ``ns``, a recording sim-time node there and a probe on its applied_input:
    (input bag, the node's bag, node, probe)."""
    src = _input_bag(tmp_path / "inputs", ns)
    out = tmp_path / "node_run"
    node = ros.node(domain_id, ["-r", f"__ns:={ns}", "-r", "__node:=muscle", "-p", "form:=M2_I_A1",
                                "-p", f"rate_hz:={RATE_HZ}", "-p", "use_sim_time:=true", "-p", f"record:={out}"])
    probe = ros.probe(domain_id, bases=(ns,), listen=("applied_input",), name=f"{ns.strip('/')}_probe")
    return src, out, node, probe


@pytest.mark.parametrize("rate", [0.5, 1.0, 2.0])
def test_replay_clock_drives_a_sim_time_node(ros, domain_id, tmp_path, rate):
    """`replay --clock --rate R`: the node ticks once per sim period (stamps on the bag's time, no tick
    skipped whatever R), applies the replayed inputs in order, and its bag re-simulates exactly."""
    ns = "/sim"
    src, out, node, probe = _sim_node(ros, domain_id, tmp_path, ns)
    # no /clock yet: diagnostics say so (and the node does not tick)
    last = _wait_waiting_for_clock(probe, f"{ns}/muscle", node)
    assert "waiting for /clock" in last["_message"] and last["clock"] == "waiting for /clock", last
    assert probe.count(f"{ns}/applied_input") == 0
    proc = _replay(domain_id, src, "--rate", str(rate))
    _o, err = proc.communicate(timeout=90)
    assert proc.returncode == 0, err
    paused = _wait_paused(probe, f"{ns}/muscle", node)    # replay over: every tick it drove is done
    (rc,) = ros.close(timeout=30.0)
    assert rc in (0, -signal.SIGINT), node.output
    log = node.output
    assert "no /clock message has arrived" in log and "ticking on sim time" in log, log
    waiting = log.split("ticking on sim time")[0]
    assert "overloaded" not in waiting and "lower rate_hz" not in waiting, log     # no /clock is no overload

    r = BagReader(out)
    stamps = [decode_cdr(m.data, "geometry_msgs/msg/WrenchStamped")["header"]["stamp"]
              for m in r.messages([f"{ns}/contractile_force"])]
    t = [s["sec"] * 1_000_000_000 + s["nanosec"] for s in stamps]
    # stamps on the bag's (sim) time: replay's /clock follows its wall clock but never passes a message
    # still to be sent, so it ends at the bag's last message even when the replay was held up
    assert t and T0 - P <= t[0] and t[-1] <= T_END + P, (t[:3], t[-3:])
    # one tick per sim period: none doubled; a tick missing only where the node, slower than the sim
    # on a loaded machine, met a /clock step above the 1 s catch-up limit, and then counted
    skipped = _grid(t)
    assert int(paused["skipped_ticks"]) == skipped, (paused, skipped)
    if skipped:                 # only past a /clock step beyond the 1 s catch-up (a node slower than the sim)
        assert int(paused["clock_jumps_forward"]) > 0, paused
    assert len(t) + skipped >= 1.5e9 / P, (len(t), skipped)     # /clock ran ~1.9 s of sim time
    applied = [decode_cdr(m.data, "sensor_msgs/msg/JointState")["position"]
               for m in r.messages([f"{ns}/applied_input"])]
    seq: list[float] = []
    for p in applied:
        if p[1] != 0.0 and (not seq or seq[-1] != p[1]):
            seq.append(float(p[1]))
    # the activations in order; an unstamped input's time is the latest /clock the node has taken, so
    # when the node lags the sim (a loaded machine) several share a tick (the later wins), and those
    # taken after the last /clock are never applied
    it = iter(ACTS)
    assert seq and all(any(a == v for a in it) for v in seq), seq
    from muscle_ros.resim import compare_bag

    summary = compare_bag(out).to_json()
    for name in ("p_kurcz", "f_origin", "x"):
        assert summary["des_vs_recorded"][name]["max_abs"] == 0.0, summary["des_vs_recorded"]


def test_clock_jumping_back_resets_the_grid_and_is_recorded(ros, domain_id, tmp_path):
    """`replay --clock --loop`: at each loop /clock jumps back to the bag's start; the node logs it,
    re-anchors its grid there, and its bag holds the event on /diagnostics."""
    ns = "/simj"
    src, out, node, probe = _sim_node(ros, domain_id, tmp_path, ns)
    _wait_waiting_for_clock(probe, f"{ns}/muscle", node)
    proc = _replay(domain_id, src, "--loop", "--rate", "2")
    end = time.monotonic() + 60.0
    while not any(int(d.get("clock_jumps_back", "0")) >= 1 for d in probe.diagnostics(f"{ns}/muscle")):
        assert time.monotonic() < end and node.alive(), node.output
        time.sleep(0.1)
    # a command stamped with the wall clock reaches this sim-time node: refused, counted, the cause named
    end = time.monotonic() + 30.0
    while not any(int(d.get("insertion_displacement.skewed", "0")) >= 1 for d in probe.diagnostics(f"{ns}/muscle")):
        probe.publish_stamped(f"{ns}/insertion_displacement_stamped", -0.001, time.time_ns())
        assert time.monotonic() < end and node.alive(), node.output
        time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    proc.communicate(timeout=30)
    (rc,) = ros.close(timeout=30.0)
    assert rc in (0, -signal.SIGINT), node.output
    assert "/clock jumped back by" in node.output, node.output
    assert "ahead of the node's clock" in node.output and "wall (system) time" in node.output, node.output
    events = _statuses(out, f"{ns}/muscle: event")
    assert events and events[0]["event"] == "clock_jump_back", events
    ev = events[0]
    # back into the bag's span (the node sees the latest /clock it has time to take, best effort, depth 1)
    assert T0 <= int(ev["to_ns"]) < int(ev["from_ns"]) <= T_END + 300_000_000, ev
    r = BagReader(out)
    t = [(lambda s: s["sec"] * 1_000_000_000 + s["nanosec"])(decode_cdr(m.data, "geometry_msgs/msg/WrenchStamped")
                                                              ["header"]["stamp"])
         for m in r.messages([f"{ns}/contractile_force"])]
    backs = [(a, b) for a, b in pairwise(t) if b < a]
    assert backs, "no tick after the jump back"
    a, b = backs[0]
    assert int(ev["to_ns"]) - P <= b <= int(ev["to_ns"]) + 1_100_000_000, (a, b, ev)   # the grid restarted there
    # between jumps: whole periods (a tick doubled or off the grid would break this)
    assert all(y > x and (y - x) % P == 0 for x, y in pairwise(t) if y >= x), "ticks off the grid between jumps"
