"""A joint-space muscle node over real DDS: /joint_states in, joint_torques out, bad states rejected."""

from __future__ import annotations

import time

import pytest

pytest.importorskip("rclpy")

from joint_support import (JointStates, hold_until_stationary, isometric_p_kurcz, send_bad_joint_states,
                           wait_for_diagnostics)

pytestmark = [pytest.mark.ros]

R, Q_REF, Q = 0.035, 0.2, 0.5          # constant moment arm [m], reference and held angle [rad]


@pytest.mark.slow
def test_joint_torque_statics_and_rejected_joint_states(ros, domain_id):
    from std_msgs.msg import Float64

    node = ros.node(domain_id, ["-r", "__ns:=/j", "-r", "__node:=biceps", "-p", "drive:=displacement",
                                "-p", "joint:=elbow", "-p", f"moment_arm:={R}", "-p", f"joint_ref:={Q_REF}",
                                "-p", "stale_timeout_s:=0.3"])
    probe = ros.probe(domain_id, bases=("/j",), listen=("joint_torques", "applied_input", "contractile_force"),
                      name="joint_probe")
    js = JointStates(probe.node)
    end = time.monotonic() + 90               # (start-up takes long on a loaded machine)
    while js.pub.get_subscription_count() == 0 or not probe.received["/j/joint_torques"]:
        assert time.monotonic() < end, "joint-space node did not come up"
        time.sleep(0.05)

    def drive() -> None:
        probe.pubs["/j/activation"].publish(Float64(data=1.0))
        js.send(["shoulder", "elbow"], [1.0, Q], time.time_ns())

    # a = 1, q held: until the muscle has settled (slowest time constant ~0.1 s)
    hold_until_stationary(drive, lambda: probe.messages("/j/joint_torques")[-1][1].effort[0], timeout=30.0)
    settled = probe.messages("/j/joint_torques")[-1][1]
    assert list(settled.name) == ["elbow"]
    assert settled.position[0] == Q
    x0 = R * (Q - Q_REF)
    expected = -R * isometric_p_kurcz("M1_I_A1", x0)
    assert settled.effort[0] == pytest.approx(expected, rel=1e-9)
    applied = probe.messages("/j/applied_input")[-1][1]
    assert applied.position[2] == pytest.approx(x0, rel=1e-15)

    # bad joint states: a missing joint, a NaN angle; the last good angle is held
    send_bad_joint_states(js, lambda: probe.messages("/j/joint_torques"), Q)
    # diagnostics: rejected, stale (nothing sent since) -> WARN
    wait_for_diagnostics(lambda: probe.diagnostics("/j/biceps"), lambda d: (
        int(d[-1]["joint_states.missing_joint"]) >= 5 and int(d[-1]["rejected_inputs"]) >= 10
        and "/joint_states" in d[-1]["stale_topics"] and any(int(x["_level"]) == 1 for x in d[-2:])))
    (rc,) = ros.close()
    assert rc == 0, node.output
