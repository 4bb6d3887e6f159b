"""Joint space in the group core (pure): vectorised x_0(q), r(q), moments and torques equal the
single node's scalar mapping; bad joint states are rejected per joint, counted per muscle."""

from __future__ import annotations

import math

import numpy as np
import pytest

from muscle_ros.model import Drive
from muscle_ros.model.joints import JointMuscle, MomentArm
from muscle_ros.ros.engine.core import Channel, Verdict
from muscle_ros.ros.errors import ParameterError
from muscle_ros.ros.engine.group_core import GroupCore
from muscle_ros.ros.engine.group_params import build_chains, parse_group
from muscle_ros.ros.engine.params import parse_params

RAW = {"muscles": ["flex", "ext", "free", "wrist"], "input_delay": 0.0,
       "flex.drive": "displacement", "flex.joint": "elbow", "flex.moment_arm": [0.03, 0.01, -0.002],
       "flex.joint_ref": 0.2,
       "ext.drive": "displacement", "ext.joint": "elbow", "ext.moment_arm": -0.035, "ext.joint_ref": -0.3,
       "wrist.drive": "displacement", "wrist.joint": "wrist", "wrist.moment_arm": [0.01, 0.004]}
SCALAR = {"flex": JointMuscle("elbow", MomentArm((0.03, 0.01, -0.002)), 0.2),
          "ext": JointMuscle("elbow", MomentArm((-0.035,)), -0.3),
          "wrist": JointMuscle("wrist", MomentArm((0.01, 0.004)), 0.0)}


def _core(raw=RAW) -> GroupCore:
    g = parse_group(raw)
    return GroupCore(g, build_chains(g))


def test_vectorised_mapping_equals_the_scalar_one():
    core = _core()
    jn = core.joints
    assert jn.joints == ("elbow", "wrist") and jn.muscles == ("flex", "ext", "wrist")
    assert list(jn.index) == [0, 1, 3]
    rng = np.random.default_rng(3)
    for _ in range(20):
        qe, qw = rng.uniform(-1.5, 1.5, 2)
        assert core.offer_joint_state(["wrist", "elbow", "hip"], [qw, qe, 9.0], 1, None) is Verdict.ACCEPTED
        core.step()
        q = {"elbow": qe, "wrist": qw}
        for k, name in enumerate(jn.muscles):
            s = SCALAR[name]
            i = int(jn.index[k])
            assert core.applied[i, 2] == s.x0(q[s.joint])            # bit-for-bit the single node's x_0
            assert jn.r[k] == s.moment_arm.r(q[s.joint])
            assert jn.tau[k] == s.moment_arm.torque(q[s.joint], float(core.batch.p_kurcz[i]))
        assert jn.torque[0] == pytest.approx(jn.tau[0] + jn.tau[1], rel=1e-15)
        assert jn.torque[1] == jn.tau[2]
        assert core.applied[2, 2] == 0.0 and core.applied[2, 3] == 0.0     # the force-drive muscle untouched


def test_bad_joint_states_are_rejected_per_joint_and_counted_per_muscle():
    core = _core()
    c = Channel.INSERTION_DISPLACEMENT.value
    assert core.offer_joint_state(["elbow", "wrist"], [0.5, 0.1], 1, None) is Verdict.ACCEPTED
    core.step()
    x_good = core.applied[:, 2].copy()
    assert core.offer_joint_state(["wrist"], [0.2], 2, None) is Verdict.REJECTED_MISSING    # elbow missing
    assert core.offer_joint_state(["elbow", "wrist"], [math.nan, 0.2], 3, None) is Verdict.REJECTED_NONFINITE
    # no position for wrist
    assert core.offer_joint_state(["elbow", "wrist"], [0.5], 4, None) is Verdict.REJECTED_MISSING
    assert core.offer_joint_state(["elbow", "wrist"], [60.0, 0.2], 5, None) is Verdict.REJECTED_RANGE  # |x_0| > 1 m
    assert "elbow" in core.last_problem
    core.step()
    assert core.applied[0, 2] == x_good[0] and core.applied[1, 2] == x_good[1]      # elbow held
    assert core.applied[3, 2] == SCALAR["wrist"].x0(0.2)                             # wrist took its good angles
    assert list(core.missing_joint) == [1, 1, 0, 1]
    assert list(core.rejected_nonfinite[c]) == [1, 1, 0, 0]
    assert list(core.rejected_range[c]) == [1, 1, 0, 0]                  # 60 rad is beyond for both elbow muscles
    assert list(core.rejected()[c]) == [3, 3, 0, 1]
    assert list(core.received[c]) == [5, 5, 0, 5]
    assert list(core.last_rx_ns[c]) == [4, 4, 0, 5]                   # message 4 had a good elbow angle


def test_stamped_angles_are_applied_at_stamp_plus_delay_with_linear_interpolation():
    core = _core({**RAW, "input_delay": 0.002})
    ms = 1_000_000
    core.offer_joint_state(["elbow", "wrist"], [0.0, 0.0], 1, 10 * ms)
    core.offer_joint_state(["elbow", "wrist"], [0.4, 0.0], 1, 14 * ms)
    jn = core.joints
    for tick, q in ((12 * ms, 0.0), (14 * ms, 0.2), (16 * ms, 0.4)):
        core.step(tick)
        assert jn.q_joint[0] == pytest.approx(q, abs=1e-15)
        assert core.applied[1, 2] == pytest.approx(SCALAR["ext"].x0(q), abs=1e-15)
    core.offer_joint_state(["elbow", "wrist"], [0.1, 0.0], 1, 5 * ms)          # older than the buffer: late
    assert jn.late() == 2                                  # one per joint


def test_joint_keys_reuse_the_single_node_validation():
    with pytest.raises(ParameterError) as group:
        parse_group({**RAW, "ext.moment_arm": "long"})
    with pytest.raises(ParameterError) as single:
        parse_params({"moment_arm": "long"})
    assert group.value.name == "ext.moment_arm" and group.value.allowed == single.value.allowed
    with pytest.raises(ParameterError) as drive:
        parse_group({**RAW, "flex.drive": "force"})
    assert drive.value.name == "flex.drive" and "displacement" in drive.value.allowed
    g = parse_group(RAW)
    assert parse_group(g.as_ros()) == g
    # no drive given: a joint-space muscle takes displacement drive, even under a group drive: force
    # (which the other muscles keep); the single node likewise
    bare = {k: v for k, v in RAW.items() if not k.endswith(".drive")}
    g2 = parse_group({**bare, "drive": "force", "muscles": [*RAW["muscles"], "other"]})
    assert [s.params.drive for s in g2.muscles] == [
        Drive.DISPLACEMENT if f"{n}.joint" in RAW else Drive.FORCE for n in [*RAW["muscles"], "other"]]
    assert {s.params.drive for s in g2.muscles} == set(Drive)
    assert parse_params({"joint": "elbow"}).drive is Drive.DISPLACEMENT
    with pytest.raises(ParameterError, match="displacement for a muscle with a joint"):
        parse_params({"joint": "elbow", "drive": "force"})
    with pytest.raises(ParameterError):
        parse_params({"joint": "elbow"}, drive_given=True)     # the node's default drive, given explicitly
    assert _core({"muscles": ["a"]}).joints is None
