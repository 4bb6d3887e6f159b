"""Exact discretisation of a linear time-invariant model and its fixed-step stepper.

Both solvers reduce to ż = A z + B u, y = C z + D u with u = [P_zew, a].
Over one step h with u held (zero-order hold) the solution is exact:

    z(t+h) = Φ z(t) + Γ u,   Φ = e^{Ah},  Γ = ∫_0^h e^{Aτ} dτ B,

and both come from one matrix exponential of the augmented generator
    expm([[A, B], [0, 0]] h) = [[Φ, Γ], [0, I]]          (Van Loan 1978).

Displacement drive imposes x_0(t) piecewise linear (first-order hold on the
command): within a step ẋ_0 = r = (x_cmd - x_0)/h is constant, so the model
keeps x_0 and v_0 as states with ẋ_0 = v_0, v̇_0 = 0 and sets v_0 := r before
the step.  The remaining states see the exact ramp, so this too is exact.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import expm, matrix_balance

from .chain import Chain
from .errors import ConfigError
from .types import Drive, Solver

__all__ = ["ContinuousModel", "Stepper", "discretise"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class ContinuousModel:
    """ż = A z + B u, out = C z + D u for one drive.  u = [P_zew, a].

    ``out`` layout (3n + 2): x_0..x_{n-1}, v_0..v_{n-1}, element forces 0..n-1,
    P_kurcz, F_origin.  ``ix0``/``iv0`` locate x_0 and v_0 in the state.
    """

    a: Array
    b: Array
    c: Array
    d: Array
    ix0: int
    iv0: int


def discretise(a: Array, b: Array, h: float) -> tuple[Array, Array]:
    """(Φ, Γ) of the zero-order-hold discretisation over h.

    Van Loan:  expm([[A, I], [0, 0]] h) = [[Φ, Γ_1], [0, I]],  Γ_1 = ∫_0^h e^{Aτ} dτ.
    We use Φ = I + Γ_1 A (since Φ - I = A Γ_1 = Γ_1 A) and Γ = Γ_1 B rather than
    the top-left block: then every fixed point of the map, Γ_1 (A z + B u) = 0,
    is exactly the continuous static state A z = -B u whatever the rounding in
    Γ_1, and the statics do not pick up the 1/(1 - e^{λ_min h}) ≈ 100 amplified
    Padé error.  The generator is balanced (diagonal similarity T, LAPACK gebal)
    first: the chain's entries span ~10 decades (K/m ≈ 4·10^7, IDE B_i/m_0 ≈ 10^17).
    """
    nz = a.shape[0]
    _, (scale, _perm) = matrix_balance(a, permute=False, separate=True)
    balanced = a * scale[None, :] / scale[:, None]          # T⁻¹ A T, T = diag(scale)
    gen = np.zeros((2 * nz, 2 * nz))
    gen[:nz, :nz] = balanced * h
    gen[:nz, nz:] = np.eye(nz) * h
    gamma1 = expm(gen)[:nz, nz:] * scale[:, None] / scale[None, :]   # T Γ_1' T⁻¹
    return np.eye(nz) + gamma1 @ a, gamma1 @ b


class Stepper:
    """Advances one muscle model by exactly 1/rate_hz per call of ``step``.

    After each step ``x``, ``v``, ``element_force`` (views, overwritten by the
    next step), ``p_kurcz`` and ``f_origin`` hold the outputs at the new time.
    Cost per step: one matrix-vector product of size (nz + 3n + 2) x (nz + 2).
    """

    def __init__(self, chain: Chain, solver: Solver, rate_hz: float,
                 models: Mapping[Drive, ContinuousModel], description: Mapping[str, Any]) -> None:
        if isinstance(rate_hz, bool) or not (
                isinstance(rate_hz, (int, float)) and np.isfinite(rate_hz) and rate_hz > 0):
            raise ConfigError("rate_hz", f"{rate_hz!r}", "a finite rate > 0 Hz")
        self.chain = chain
        self.solver = solver
        self.rate_hz = float(rate_hz)
        self.dt = 1.0 / self.rate_hz
        self.n = chain.n
        self.description = dict(description)
        first = next(iter(models.values()))
        self.nz = first.a.shape[0]
        self._ix0, self._iv0 = first.ix0, first.iv0
        self._maps: dict[Drive, Array] = {}
        for drive, m in models.items():
            phi, gamma = discretise(m.a, m.b, self.dt)
            # One product gives [z_{k+1}; out_{k+1}] from [z_k; u_k]:
            #   out_{k+1} = C z_{k+1} + D u_k = (CΦ) z_k + (CΓ + D) u_k.
            top = np.hstack([phi, gamma])
            bottom = np.hstack([m.c @ phi, m.c @ gamma + m.d])
            self._maps[drive] = np.ascontiguousarray(np.vstack([top, bottom]))
        self._buf = np.zeros(self.nz + 2)
        self._res = np.zeros(self.nz + 3 * self.n + 2)
        self.out = self._res[self.nz:]
        self.time = 0.0
        self.steps = 0

    # -- state ---------------------------------------------------------------
    def reset(self) -> None:
        """Back to rest: zero state, zero outputs, time 0."""
        self._buf[:] = 0.0
        self._res[:] = 0.0
        self.time = 0.0
        self.steps = 0

    @property
    def state(self) -> Array:
        return self._buf[: self.nz].copy()

    @state.setter
    def state(self, value: Array) -> None:
        self._buf[: self.nz] = value

    # -- stepping --------------------------------------------------------------
    def step(self, external_force: float, activation: float, insertion_displacement: float = 0.0,
             drive: "Drive | str" = Drive.FORCE) -> Array:
        """One exact step with the inputs held over it; returns the output vector.

        ``drive`` is a ``Drive`` or its value ("force", "displacement"); anything else is a
        ConfigError naming 'drive' (members pass two identity checks, strings are parsed).
        """
        if drive is not Drive.FORCE and drive is not Drive.DISPLACEMENT:
            drive = Drive.parse(drive, "drive")
        buf, nz = self._buf, self.nz
        buf[nz + 1] = activation
        if drive is Drive.FORCE:
            buf[nz] = external_force
            np.dot(self._maps[Drive.FORCE], buf, out=self._res)
        else:
            buf[nz] = 0.0
            buf[self._iv0] = (insertion_displacement - buf[self._ix0]) * self.rate_hz
            np.dot(self._maps[Drive.DISPLACEMENT], buf, out=self._res)
            self._res[self._ix0] = insertion_displacement
            self._res[nz] = insertion_displacement
        buf[:nz] = self._res[:nz]
        self.steps += 1
        self.time = self.steps * self.dt
        return self.out

    @property
    def x(self) -> Array:
        return self.out[: self.n]

    @property
    def v(self) -> Array:
        return self.out[self.n: 2 * self.n]

    @property
    def element_force(self) -> Array:
        return self.out[2 * self.n: 3 * self.n]

    @property
    def p_kurcz(self) -> float:
        return float(self.out[3 * self.n])

    @property
    def f_origin(self) -> float:
        return float(self.out[3 * self.n + 1])
