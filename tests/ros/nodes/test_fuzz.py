"""Fuzz the node's inputs over DDS: NaN, ±Inf, huge values, out-of-range activation, undecodable
bytes and a publisher of the wrong type.  The node survives, counts them, outputs stay finite."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

pytest.importorskip("rclpy")

pytestmark = [pytest.mark.ros]


def _values(rng: np.random.Generator, n: int) -> list[float]:
    pool = [math.nan, math.inf, -math.inf, 1e300, -1e300, 1e5, -1e5, 5.0, -3.0, 0.5, 0.0, 1.0, 12.0, -0.01]
    return [float(v) for v in rng.choice(pool, size=n)] + [float(v) for v in rng.normal(0, 20, size=n // 4)]


_WRONG_TYPE = """
import sys, time, rclpy
from std_msgs.msg import String
rclpy.init(domain_id=int(sys.argv[1]))
n = rclpy.create_node("wrong_type_publisher")
p = n.create_publisher(String, "/f/activation", 10)
end = time.monotonic() + float(sys.argv[2])
while time.monotonic() < end:
    p.publish(String(data="not a number")); time.sleep(0.01)
"""


@pytest.mark.slow
def test_fuzzed_inputs_are_rejected_or_clamped_and_outputs_stay_finite(ros, domain_id):
    import subprocess
    import sys

    rng = np.random.default_rng(1234)
    node = ros.node(domain_id, ["-r", "__ns:=/f", "-p", "force_limit:=1000.0", "-p", "displacement_limit:=0.5"])
    probe = ros.probe(domain_id, bases=("/f",), name="fuzz_probe")
    probe.wait_connected(timeout=20.0)
    # a publisher of the wrong type on an input topic (its own process: DDS refuses two types in one)
    wrong = subprocess.Popen([sys.executable, "-c", _WRONG_TYPE, str(domain_id), "6"], env=node.env)
    sent = {"external_force": _values(rng, 120), "activation": _values(rng, 120),
            "insertion_displacement": _values(rng, 120)}
    for k in range(max(len(v) for v in sent.values())):
        for topic, vals in sent.items():
            if k < len(vals):
                probe.publish(f"/f/{topic}", vals[k])
        if k % 10 == 0:
            probe.pubs["/f/external_force"].publish(b"\x00\x01\x00\x00\x07")   # undecodable CDR
        time.sleep(0.002)
    # a last valid value on each, then let diagnostics report
    for topic, v in (("external_force", 7.5), ("activation", 0.25), ("insertion_displacement", -0.001)):
        probe.publish(f"/f/{topic}", v)
    time.sleep(2.5)
    assert node.alive(), node.output
    wrong.wait(timeout=10)
    # what arrived so far is what is checked (the node goes on publishing 1 kHz; decoding a list
    # that keeps growing took minutes on a loaded machine)
    probe.stop_receiving()

    applied = probe.messages("/f/applied_input")
    assert applied and applied[-1][1].position[0] == 7.5 and applied[-1][1].position[1] == 0.25
    for topic in ("/f/surface_points", "/f/applied_input"):
        for _t, m in probe.messages(topic):
            assert np.all(np.isfinite(m.position)) and np.all(np.isfinite(m.velocity))
            assert np.all(np.isfinite(m.effort))
    for topic in ("/f/contractile_force", "/f/origin_force"):
        assert all(math.isfinite(m.wrench.force.x) for _t, m in probe.messages(topic))
    a_applied = np.array([m.position[1] for _t, m in applied])
    assert np.all((a_applied >= 0.0) & (a_applied <= 1.0))

    d = probe.diagnostics("/f/muscle")[-1]
    n_malformed = len(range(0, 120 + 30, 10))
    ef = sent["external_force"] + [7.5]
    bad_force = sum(1 for v in ef if not math.isfinite(v) or abs(v) > 1000.0)
    act = sent["activation"] + [0.25]
    bad_act = sum(1 for v in act if not math.isfinite(v))
    clamped = sum(1 for v in act if math.isfinite(v) and not 0.0 <= v <= 1.0)
    xd = sent["insertion_displacement"] + [-0.001]
    bad_x = sum(1 for v in xd if not math.isfinite(v) or abs(v) > 0.5)
    # best-effort inputs: on one host nearly every message arrives (a loaded machine drops
    # some from the full queue: 98 of 166 seen once); never more than were sent
    assert int(d["external_force.received"]) <= len(ef) + n_malformed
    assert int(d["external_force.received"]) >= 0.5 * (len(ef) + n_malformed)
    if int(d["external_force.received"]) == len(ef) + n_malformed:
        assert int(d["external_force.rejected"]) == bad_force + n_malformed
    if int(d["activation.received"]) == len(act):
        assert int(d["activation.rejected"]) == bad_act
        assert int(d["clamped_inputs"]) == clamped
    if int(d["insertion_displacement.received"]) == len(xd):
        assert int(d["insertion_displacement.rejected"]) == bad_x
    assert int(d["rejected_inputs"]) >= 0.9 * (bad_force + n_malformed + bad_act + bad_x)
    wrong_type = [int(x["wrong_type_publishers"]) for x in probe.diagnostics("/f/muscle")]
    assert max(wrong_type) >= 1, wrong_type
    assert int(d["model_faults"]) == 0
    levels = [int(x["_level"]) for x in probe.diagnostics("/f/muscle")]
    assert max(levels) >= 1                      # WARN while inputs were rejected
    (rc,) = ros.close()
    assert rc == 0, node.output
    assert "rejected" in node.output              # logged ...
    assert node.output.count("rejected") < 60     # ... with a throttle (hundreds were rejected)
