"""A joint-space muscle node over real DDS: /joint_states in, joint_torques out, bad states rejected."""

from __future__ import annotations

import os
import time

import numpy as np
import pytest

pytest.importorskip("rclpy")

from muscle_ros.model import form
from muscle_ros.tools.probe import NodeProcess, Probe

pytestmark = [pytest.mark.ros]

DOMAIN = os.getpid() % 200 + 20 + 11
R, Q_REF, Q = 0.035, 0.2, 0.5          # constant moment arm [m], reference and held angle [rad]


def _isometric_p_kurcz(x0: float) -> float:
    """Closed-form static P_kurcz of M1_I_A1 at a = 1 with the insertion held at x0."""
    chain = form("M1_I_A1")
    compliance = sum(1.0 / k for k in chain.stiffness)
    p = np.array(chain.internal_force_weights())
    # static: every element transmits P_kurcz = K_j (x_j - x_{j+1}) - P_j; summed, x0 = sum(x_j - x_{j+1})
    return (x0 - float(np.sum(p / np.array(chain.stiffness)))) / compliance


def test_joint_torque_statics_and_rejected_joint_states():
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    node = NodeProcess(DOMAIN, ["-r", "__ns:=/j", "-r", "__node:=biceps", "-p", "drive:=displacement",
                                "-p", "joint:=elbow", "-p", f"moment_arm:={R}", "-p", f"joint_ref:={Q_REF}",
                                "-p", "stale_timeout_s:=0.3"])
    probe = Probe(DOMAIN, bases=("/j",), listen=("joint_torques", "applied_input", "contractile_force"),
                  name="joint_probe")
    js_pub = probe.node.create_publisher(JointState, "/joint_states", 10)
    try:
        end = time.monotonic() + 90               # (start-up takes long on a loaded machine)
        while js_pub.get_subscription_count() == 0 or not probe.received["/j/joint_torques"]:
            assert time.monotonic() < end, "joint-space node did not come up"
            time.sleep(0.05)

        def send(names, positions, stamp_ns=None):
            m = JointState()
            m.name = names
            m.position = positions
            if stamp_ns is not None:
                m.header.stamp.sec, m.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
            js_pub.publish(m)

        # a = 1, q held: until the muscle has settled (slowest time constant ~0.1 s; a loaded
        # machine may skip ticks, so wait for a stationary torque rather than a fixed time)
        t_end = time.monotonic() + 30.0
        previous = None
        while time.monotonic() < t_end:
            for _ in range(50):
                probe.pubs["/j/activation"].publish(Float64(data=1.0))
                send(["shoulder", "elbow"], [1.0, Q], time.time_ns())
                time.sleep(0.01)
            now = probe.messages("/j/joint_torques")[-1][1].effort[0]
            if previous is not None and abs(now - previous) < 1e-12 * abs(now):
                break
            previous = now
        settled = probe.messages("/j/joint_torques")[-1][1]
        assert list(settled.name) == ["elbow"]
        assert settled.position[0] == Q
        x0 = R * (Q - Q_REF)
        expected = -R * _isometric_p_kurcz(x0)
        assert settled.effort[0] == pytest.approx(expected, rel=1e-9)
        applied = probe.messages("/j/applied_input")[-1][1]
        assert applied.position[2] == pytest.approx(x0, rel=1e-15)

        # bad joint states: a missing joint, a NaN angle; the last good angle is held
        n0 = len(probe.messages("/j/joint_torques"))
        for _ in range(5):
            send(["shoulder"], [0.3])
            send(["elbow"], [float("nan")])
            time.sleep(0.02)
        time.sleep(0.5)
        after = probe.messages("/j/joint_torques")
        assert len(after) > n0
        assert all(m.position[0] == Q for _t, m in after[n0:])
        time.sleep(1.5)                                   # diagnostics: rejected, stale -> WARN
        diags = probe.diagnostics("/j/biceps")
        last = diags[-1]
        assert int(last["joint_states.missing_joint"]) >= 5
        assert int(last["rejected_inputs"]) >= 10
        assert "/joint_states" in last["stale_topics"]        # nothing sent for 1.5 s
        assert any(int(d["_level"]) == 1 for d in diags[-2:]), diags[-2:]
    finally:
        probe.close()
        rc = node.stop()
    assert rc == 0, node.output
