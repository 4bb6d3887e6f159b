"""Joint space: moment arms, insertion displacement from joint angles, joint torques.  Pure.

Convention (OpenSim's): the moment arm is r(q) = −∂L/∂q of the musculotendon length L.
With x_0 = −ΔL (displacements positive towards the origin, i.e. shortening) the insertion
displacement is

    x_0(q) = ∫_{q_ref}^{q} r(s) ds,        ẋ_0 = r(q)·q̇,

the muscle tension is F_t = −P_kurcz (a tensed muscle has P_kurcz < 0, so F_t > 0) and its
moment about the joint is τ = r(q)·F_t.  So a muscle that shortens as q grows (r > 0)
pulls towards larger q (τ > 0), and τ·q̇ = F_t·ẋ_0 is the power of its tension.

r(q) is a polynomial Σ_i c_i q^i (a constant is the degree-0 case); its integral is exact:
Σ_i c_i (q^{i+1} − q_ref^{i+1})/(i+1), evaluated as (q − q_ref)·Σ_i c_i/(i+1)·Σ_{j≤i} q^j q_ref^{i−j}
so that angles close to q_ref lose no digits to cancellation.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from .errors import ConfigError

__all__ = ["JointMuscle", "MomentArm", "joint_torques", "tension"]


@dataclass(frozen=True)
class MomentArm:
    """r(q) = Σ_i coefficients[i]·q^i  [m], q in rad."""

    coefficients: tuple[float, ...]

    def __post_init__(self) -> None:
        if not self.coefficients or not all(isinstance(c, float) and math.isfinite(c) for c in self.coefficients):
            raise ConfigError("moment_arm", f"{self.coefficients!r}",
                              "a finite constant [m] or a non-empty list of finite polynomial coefficients in q")

    @classmethod
    def parse(cls, value: Any) -> MomentArm:
        """From a number (constant r) or a list of coefficients c_0, c_1, ... (r = Σ c_i q^i)."""
        if isinstance(value, bool):
            raise ConfigError("moment_arm", f"{value!r}", "a number [m] or a list of polynomial coefficients")
        if isinstance(value, (int, float)):
            return cls((float(value),))
        try:
            coeffs = tuple(float(c) for c in value if not isinstance(c, bool))
        except (TypeError, ValueError):
            raise ConfigError("moment_arm", f"{value!r}", "a number [m] or a list of polynomial coefficients") from None
        if len(coeffs) != len(list(value)):
            raise ConfigError("moment_arm", f"{value!r}", "a number [m] or a list of polynomial coefficients")
        return cls(coeffs)

    def r(self, q: float) -> float:
        """The moment arm at q [m] (Horner)."""
        acc = 0.0
        for c in reversed(self.coefficients):
            acc = acc * q + c
        return acc

    def x0(self, q: float, q_ref: float) -> float:
        """x_0(q) = ∫_{q_ref}^{q} r(s) ds [m], exactly for the polynomial."""
        total = 0.0
        s, ref_pow = 0.0, 1.0
        for i, c in enumerate(self.coefficients):
            # s_i = Σ_{j=0}^{i} q^j q_ref^{i-j} = (q^{i+1} - q_ref^{i+1}) / (q - q_ref)
            s = q * s + ref_pow
            ref_pow *= q_ref
            total += c / (i + 1) * s
        return (q - q_ref) * total

    def velocity(self, q: float, q_dot: float) -> float:
        """ẋ_0 = r(q)·q̇ [m/s]."""
        return self.r(q) * q_dot

    def torque(self, q: float, p_kurcz: float) -> float:
        """τ = r(q)·F_t with F_t = −P_kurcz [N·m]."""
        return self.r(q) * tension(p_kurcz)


def tension(p_kurcz: float) -> float:
    """Muscle tension F_t = −P_kurcz [N] (positive when the muscle pulls)."""
    return -p_kurcz


@dataclass(frozen=True)
class JointMuscle:
    """A muscle spanning one joint: its name in /joint_states, r(q), and the angle where x_0 = 0."""

    joint: str
    moment_arm: MomentArm
    joint_ref: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.joint, str) or not self.joint:
            raise ConfigError("joint", f"{self.joint!r}", "a joint name as in /joint_states")
        if not math.isfinite(self.joint_ref):
            raise ConfigError("joint_ref", f"{self.joint_ref!r}", "a finite angle [rad]")

    def x0(self, q: float) -> float:
        return self.moment_arm.x0(q, self.joint_ref)


def joint_torques(muscles: Sequence[JointMuscle], angles: Mapping[str, float],
                  p_kurcz: Iterable[float]) -> dict[str, float]:
    """Σ τ per joint over ``muscles`` (in order of first appearance) at ``angles`` [rad]."""
    out: dict[str, float] = {}
    for m, pk in zip(muscles, p_kurcz, strict=True):
        out[m.joint] = out.get(m.joint, 0.0) + m.moment_arm.torque(angles[m.joint], pk)
    return out
