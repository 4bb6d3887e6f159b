"""Joint space in the group node over real DDS: an antagonist pair on one joint (moment arms +r
and -r) plus a force-drive muscle; held angle, a = 1 -> each moment and the joint torque against
the closed-form isometric force; JointStates without the joint or with NaN are rejected, counted
per muscle, diagnostics WARN, the last good angle held."""

from __future__ import annotations

import os
import time

import numpy as np
import pytest

pytest.importorskip("rclpy")

from muscle_ros.model import form
from muscle_ros.tools.probe import NodeProcess

pytestmark = [pytest.mark.ros]

DOMAIN = os.getpid() % 200 + 20 + 17
GROUP = "muscle_ros.group"
R, Q = 0.035, 0.5                                      # moment arm [m], held elbow angle [rad]
# flex: r = +R, joint_ref 0.2 (x_0 > 0); ext: r = -R, joint_ref -0.3 (x_0 < 0, stretched); push: force drive
JOINT_MUSCLES = {"flex": ("M1_I_A1", R, 0.2), "ext": ("M1_II_A1", -R, -0.3)}
P_ZEW = 4.0
ARGS = ["-r", "__ns:=/gj", "-r", "__node:=muscles", "-p", "muscles:=[flex,ext,push]", "-p", "stale_timeout_s:=0.3"]
for _n, (_f, _r, _ref) in JOINT_MUSCLES.items():
    ARGS += ["-p", f"{_n}.form:={_f}", "-p", f"{_n}.drive:=displacement", "-p", f"{_n}.joint:=elbow",
             "-p", f"{_n}.moment_arm:={_r}", "-p", f"{_n}.joint_ref:={_ref}"]


def _isometric_p_kurcz(form_name: str, x0: float) -> float:
    """Closed-form static P_kurcz at a = 1 with the insertion held at x0: element j carries
    T_j = P_kurcz + w_j and x0 = Σ T_j / K_j (a series chain at rest)."""
    chain = form(form_name)
    k = np.array(chain.stiffness)
    w = np.array(chain.internal_force_weights())
    return float((x0 - np.sum(w / k)) / np.sum(1.0 / k))


def _stamp(m) -> int:
    return m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec


def test_antagonist_moments_joint_torque_and_rejected_joint_states():
    from sensor_msgs.msg import JointState

    from muscle_ros.tools.group_probe import GroupProbe

    node = NodeProcess(DOMAIN, ARGS, module=GROUP)
    probe = GroupProbe(DOMAIN, "/gj", listen=("state", "joint_torques", "moment"), name="gjoint_probe")
    js_pub = probe.node.create_publisher(JointState, "/joint_states", 10)

    def send(names, positions, stamp_ns=None):
        m = JointState()
        m.name = names
        m.position = positions
        if stamp_ns is not None:
            m.header.stamp.sec, m.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
        js_pub.publish(m)

    try:
        probe.wait_connected(timeout=120.0)
        end = time.monotonic() + 30
        while js_pub.get_subscription_count() == 0:
            assert time.monotonic() < end, "the group does not subscribe to /joint_states"
            time.sleep(0.05)
        # a = 1, q held until every moment is stationary (a loaded machine may skip ticks)
        t_end = time.monotonic() + 40.0
        previous = None
        while time.monotonic() < t_end:
            for _ in range(50):
                probe.publish("activation", [1.0, 1.0, 0.5])
                probe.publish("external_force", [0.0, 0.0, P_ZEW])
                send(["shoulder", "elbow"], [1.0, Q], time.time_ns())
                time.sleep(0.01)
            now = np.array(probe.messages("moment")[-1][1].effort)
            if previous is not None and np.all(np.abs(now - previous) < 1e-12 * np.abs(now)):
                break
            previous = now
        moment = probe.messages("moment")[-1][1]
        torques = {_stamp(m): m for _t, m in probe.messages("joint_torques")}
        states = {_stamp(m): m for _t, m in probe.messages("state")}
        assert list(moment.name) == ["flex", "ext"]                  # only the joint-space muscles
        expected = {}
        for k, (name, (form_name, r, ref)) in enumerate(JOINT_MUSCLES.items()):
            pk = _isometric_p_kurcz(form_name, r * (Q - ref))
            expected[name] = -r * pk
            assert moment.position[k] == r
            assert moment.effort[k] == pytest.approx(expected[name], rel=1e-9), name
        tq = torques[_stamp(moment)]                                   # the same tick
        assert list(tq.name) == ["elbow"] and tq.position[0] == Q
        assert tq.effort[0] == pytest.approx(moment.effort[0] + moment.effort[1], rel=1e-12)
        assert tq.effort[0] == pytest.approx(expected["flex"] + expected["ext"], rel=1e-9)
        st = states[_stamp(moment)]
        assert st.position[0] == pytest.approx(R * (Q - 0.2), rel=1e-15)          # x_0 = r (q - joint_ref)
        assert st.position[1] == pytest.approx(-R * (Q + 0.3), rel=1e-15)
        assert st.effort[2] == pytest.approx(-P_ZEW, rel=1e-9)                  # force drive untouched
        assert moment.effort[0] == pytest.approx(-R * st.effort[0], rel=1e-15)   # tau = r F_t, F_t = -P_kurcz

        # bad joint states: the joint missing, a NaN angle; the last good angle is held
        n0 = len(probe.messages("joint_torques"))
        for _ in range(5):
            send(["shoulder"], [0.3])
            send(["elbow"], [float("nan")])
            time.sleep(0.02)
        time.sleep(0.5)
        after = probe.messages("joint_torques")
        assert len(after) > n0 and all(m.position[0] == Q for _t, m in after[n0:])
        time.sleep(1.5)                                                # diagnostics at 1 Hz; stale after 0.3 s
        for name in JOINT_MUSCLES:
            diags = probe.probe.diagnostics(f"/gj/{name}")
            last = diags[-1]
            assert int(last["joint_states.missing_joint"]) >= 5
            assert int(last["insertion_displacement.rejected_nonfinite"]) >= 5
            assert int(last["rejected_inputs"]) >= 10
            assert last["joint"] == "elbow"
            assert "/joint_states" in last["stale_topics"]
            assert any(int(d["_level"]) == 1 for d in diags[-2:]), diags[-2:]
        push = probe.probe.diagnostics("/gj/push")[-1]
        assert int(push["rejected_inputs"]) == 0 and "joint" not in push
        group = probe.statuses("/gj/muscles: muscle group")[-1]
        assert int(group["joint_states.missing_joint"]) >= 10 and group["joints"] == "elbow"
    finally:
        probe.close()
        rc = node.stop()
    assert rc == 0, node.output
