"""Joint space (pure): moment arms, x_0(q) = ∫ r dq, velocity, tension, torque, signs."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from muscle_ros.model import ConfigError
from muscle_ros.model.joints import JointMuscle, MomentArm, joint_torques, tension


def test_constant_moment_arm_closed_forms():
    arm = MomentArm.parse(0.04)
    assert arm.r(1.3) == 0.04
    assert arm.x0(0.7, 0.2) == pytest.approx(0.04 * 0.5, rel=1e-15)
    assert arm.velocity(0.7, -2.0) == pytest.approx(-0.08)
    assert arm.torque(0.7, -15.0) == pytest.approx(0.6)          # tensed: P_kurcz < 0, tau = r*F_t > 0


@pytest.mark.parametrize("coeffs", [[0.03, -0.01], [0.02, 0.004, -0.003, 0.0005], [0.0, 0.0, 0.01]])
def test_polynomial_x0_is_the_exact_integral(coeffs):
    arm = MomentArm.parse(coeffs)
    rng = np.random.default_rng(5)
    for q, q_ref in rng.uniform(-2.5, 2.5, (20, 2)):
        exact = sum(c * (q ** (i + 1) - q_ref ** (i + 1)) / (i + 1) for i, c in enumerate(coeffs))
        num, _ = quad(arm.r, q_ref, q, epsabs=0, epsrel=1e-13)
        assert arm.x0(q, q_ref) == pytest.approx(exact, rel=1e-12, abs=1e-17)
        assert arm.x0(q, q_ref) == pytest.approx(num, rel=1e-11, abs=1e-16)
        assert arm.r(q) == pytest.approx(np.polyval(coeffs[::-1], q), rel=1e-14)


def test_x0_near_the_reference_keeps_its_digits():
    arm = MomentArm.parse([0.02, 0.004, -0.003])
    q_ref = 1.2
    dq = 1e-9
    # x0 ≈ r(q_ref)·dq + r'(q_ref)·dq²/2: relative accuracy far beyond cancellation's 1e-7
    expected = arm.r(q_ref) * dq + (0.004 - 2 * 0.003 * q_ref) * dq * dq / 2
    assert arm.x0(q_ref + dq, q_ref) == pytest.approx(expected, rel=1e-14)
    assert arm.x0(q_ref, q_ref) == 0.0


def test_velocity_is_the_time_derivative_of_x0():
    arm = MomentArm.parse([0.03, -0.01, 0.002])
    def q(t: float) -> float:
        return 0.3 + 0.8 * math.sin(2 * t)

    def qd(t: float) -> float:
        return 1.6 * math.cos(2 * t)

    for t in (0.1, 0.7, 1.9):
        h = 1e-6
        fd = (arm.x0(q(t + h), 0.1) - arm.x0(q(t - h), 0.1)) / (2 * h)
        assert arm.velocity(q(t), qd(t)) == pytest.approx(fd, rel=1e-8)


def test_opensim_sign_conventions():
    """r = -dL/dq and x_0 = -ΔL: a length L(q) = L0 - ∫ r gives x_0 = L(q_ref) - L(q); the
    tension's power equals the joint power τ·q̇."""
    arm = MomentArm.parse([0.025, 0.01])

    def length(q: float) -> float:
        return 0.33 - (0.025 * q + 0.01 * q * q / 2)

    h = 1e-6
    for q in (-0.5, 0.4, 1.1):
        assert -(length(q + h) - length(q - h)) / (2 * h) == pytest.approx(arm.r(q), rel=1e-8)
        assert arm.x0(q, 0.2) == pytest.approx(-(length(q) - length(0.2)), rel=1e-12)
        p_kurcz, q_dot = -12.0, 0.7
        assert arm.torque(q, p_kurcz) * q_dot == pytest.approx(tension(p_kurcz) * arm.velocity(q, q_dot))
    assert tension(-3.0) == 3.0


def test_joint_torques_are_summed_per_joint():
    biceps = JointMuscle("elbow", MomentArm.parse(0.04), 0.0)
    triceps = JointMuscle("elbow", MomentArm.parse(-0.03), 0.0)
    calf = JointMuscle("ankle", MomentArm.parse([0.05, -0.01]), 0.1)
    tau = joint_torques([biceps, triceps, calf], {"elbow": 0.5, "ankle": 0.3}, [-10.0, -20.0, -5.0])
    assert list(tau) == ["elbow", "ankle"]
    assert tau["elbow"] == pytest.approx(0.04 * 10.0 - 0.03 * 20.0)
    assert tau["ankle"] == pytest.approx((0.05 - 0.01 * 0.3) * 5.0)
    assert calf.x0(0.1) == 0.0


@pytest.mark.parametrize("bad", [[], "x", [0.1, float("nan")], True, [0.1, None]])
def test_bad_moment_arms_are_refused(bad):
    with pytest.raises(ConfigError, match="moment_arm"):
        MomentArm.parse(bad)


def test_bad_joint_fields_are_refused():
    with pytest.raises(ConfigError, match="joint"):
        JointMuscle("", MomentArm.parse(0.1))
    with pytest.raises(ConfigError, match="joint_ref"):
        JointMuscle("elbow", MomentArm.parse(0.1), float("inf"))
