"""A 1-DOF elbow plant for closed-loop demos: forearm inertia, gravity, viscous damping.  Pure.

    I·q̈ = τ − m·g·l·cos(q) − b·q̇

q is the elbow angle from the horizontal forearm (positive = flexion, upwards), τ the joint
torque of the muscles [N·m] (held over a step).  ``step`` advances (q, q̇) by h with classical
Runge–Kutta over ``substeps`` sub-steps (the plant's own time scales are > 10 ms; at 1 kHz
with 4 sub-steps the local error is ~1e-14 rad).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from .errors import ConfigError

__all__ = ["ElbowPlant", "PlantState"]


@dataclass(frozen=True)
class PlantState:
    q: float = 0.0        # rad
    q_dot: float = 0.0    # rad/s


@dataclass(frozen=True)
class ElbowPlant:
    inertia: float = 0.005        # kg·m² about the elbow
    mass: float = 0.3             # kg (forearm and hand)
    com_length: float = 0.1       # m, elbow to centre of mass
    damping: float = 0.02         # N·m·s/rad
    gravity: float = 9.81         # m/s²
    substeps: int = 4

    def __post_init__(self) -> None:
        for name in ("inertia", "mass", "com_length", "damping", "gravity"):
            v = getattr(self, name)
            if not (isinstance(v, float) and math.isfinite(v) and (v > 0 if name == "inertia" else v >= 0)):
                raise ConfigError(f"plant.{name}", f"{v!r}", "a finite number (> 0 for the inertia, >= 0 otherwise)")
        if not (isinstance(self.substeps, int) and self.substeps >= 1):
            raise ConfigError("plant.substeps", f"{self.substeps!r}", "an integer >= 1")

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> ElbowPlant:
        known = {"inertia", "mass", "com_length", "damping", "gravity", "substeps"}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ConfigError(f"plant.{unknown[0]}", "unknown key", ", ".join(sorted(known)))
        kw: dict[str, Any] = {k: (int(v) if k == "substeps" else float(v)) for k, v in d.items()}   # int | float
        return cls(**kw)

    def gravity_torque(self, q: float) -> float:
        """The torque gravity exerts about the elbow [N·m] (negative: pulls the forearm down)."""
        return -self.mass * self.gravity * self.com_length * math.cos(q)

    def _acc(self, q: float, qd: float, tau: float) -> float:
        return (tau + self.gravity_torque(q) - self.damping * qd) / self.inertia

    def step(self, s: PlantState, tau: float, h: float) -> PlantState:
        """Advance by h with the joint torque ``tau`` held."""
        q, qd = s.q, s.q_dot
        dt = h / self.substeps
        for _ in range(self.substeps):
            k1q, k1v = qd, self._acc(q, qd, tau)
            k2q, k2v = qd + 0.5 * dt * k1v, self._acc(q + 0.5 * dt * k1q, qd + 0.5 * dt * k1v, tau)
            k3q, k3v = qd + 0.5 * dt * k2v, self._acc(q + 0.5 * dt * k2q, qd + 0.5 * dt * k2v, tau)
            k4q, k4v = qd + dt * k3v, self._acc(q + dt * k3q, qd + dt * k3v, tau)
            q += dt / 6.0 * (k1q + 2 * k2q + 2 * k3q + k4q)
            qd += dt / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v)
        return PlantState(q, qd)
