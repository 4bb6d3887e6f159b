"""Joint space in the group node over real DDS: an antagonist pair on one joint (moment arms +r
and -r) plus a force-drive muscle; held angle, a = 1 -> each moment and the joint torque against
the closed-form isometric force; JointStates without the joint or with NaN are rejected, counted
per muscle, diagnostics WARN, the last good angle held."""

from __future__ import annotations

import time

import pytest

pytest.importorskip("rclpy")

from joint_support import (JointStates, hold_until_stationary, isometric_p_kurcz, send_bad_joint_states,
                           wait_for_diagnostics)

pytestmark = [pytest.mark.ros]

GROUP = "muscle_ros.group"
R, Q = 0.035, 0.5                                      # moment arm [m], held elbow angle [rad]
# flex: r = +R, joint_ref 0.2 (x_0 > 0); ext: r = -R, joint_ref -0.3 (x_0 < 0, stretched); push: force drive
JOINT_MUSCLES = {"flex": ("M1_I_A1", R, 0.2), "ext": ("M1_II_A1", -R, -0.3)}
P_ZEW = 4.0
ARGS = ["-r", "__ns:=/gj", "-r", "__node:=muscles", "-p", "muscles:=[flex,ext,push]", "-p", "stale_timeout_s:=0.3"]
for _n, (_f, _r, _ref) in JOINT_MUSCLES.items():
    # no drive given: a joint-space muscle takes displacement drive (x_0 follows /joint_states)
    ARGS += ["-p", f"{_n}.form:={_f}", "-p", f"{_n}.joint:=elbow",
             "-p", f"{_n}.moment_arm:={_r}", "-p", f"{_n}.joint_ref:={_ref}"]


def _stamp(m) -> int:
    return m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec


@pytest.mark.slow
def test_antagonist_moments_joint_torque_and_rejected_joint_states(ros, domain_id):
    node = ros.node(domain_id, ARGS, module=GROUP)
    probe = ros.group_probe(domain_id, "/gj", listen=("state", "joint_torques", "moment"), name="gjoint_probe")
    js = JointStates(probe.node)
    probe.wait_connected(timeout=120.0)
    js.wait_subscribed(30.0, "the group does not subscribe to /joint_states")

    def drive() -> None:
        probe.publish("activation", [1.0, 1.0, 0.5])
        probe.publish("external_force", [0.0, 0.0, P_ZEW])
        js.send(["shoulder", "elbow"], [1.0, Q], time.time_ns())

    # a = 1, q held until every moment is stationary
    hold_until_stationary(drive, lambda: probe.messages("moment")[-1][1].effort, timeout=40.0)
    moment = probe.messages("moment")[-1][1]
    torques = {_stamp(m): m for _t, m in probe.messages("joint_torques")}
    states = {_stamp(m): m for _t, m in probe.messages("state")}
    assert list(moment.name) == ["flex", "ext"]                  # only the joint-space muscles
    expected = {}
    for k, (name, (form_name, r, ref)) in enumerate(JOINT_MUSCLES.items()):
        pk = isometric_p_kurcz(form_name, r * (Q - ref))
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
    send_bad_joint_states(js, lambda: probe.messages("joint_torques"), Q)
    for name in JOINT_MUSCLES:              # diagnostics at 1 Hz; stale after 0.3 s -> WARN
        diags = wait_for_diagnostics(lambda name=name: probe.probe.diagnostics(f"/gj/{name}"), lambda d: (
            int(d[-1]["joint_states.missing_joint"]) >= 5 and "/joint_states" in d[-1]["stale_topics"]
            and int(d[-1]["insertion_displacement.rejected_nonfinite"]) >= 5
            and int(d[-1]["rejected_inputs"]) >= 10 and any(int(x["_level"]) == 1 for x in d[-2:])))
        assert diags[-1]["joint"] == "elbow"
    push = probe.probe.diagnostics("/gj/push")[-1]
    assert int(push["rejected_inputs"]) == 0 and "joint" not in push
    group = probe.statuses("/gj/muscles: muscle group")[-1]
    assert int(group["joint_states.missing_joint"]) >= 10 and group["joints"] == "elbow"
    (rc,) = ros.close()
    assert rc == 0, node.output
