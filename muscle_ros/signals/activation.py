"""First-order activation dynamics, advanced exactly per tick.  Pure numpy, no ROS.

OpenSim's FirstOrderMuscleActivationDynamics: da/dt = (u - a)/tau with the excitation u held
over the step and tau = ``activation_time_constant`` (default 0.010 s) while u > a, else
``deactivation_time_constant`` (0.040 s).  With u held over a step of h the ODE is solved
exactly:

    a_{k+1} = u + (a_k - u) e^{-h/tau}        (tau chosen by u > a_k)

(the time constant switches only where u crosses a, which under a held u happens at the step
boundary, so this is the exact solution of the switched system).  Optionally CEINMS's non-linear
shape (Lloyd & Besier 2003) maps the linear state to the activation the muscle uses:

    a' = (e^{A a} - 1) / (e^A - 1)            (A = ``activation_shape_factor``; A = 0: a' = a)

(A < 0 lifts small activations, as CEINMS fits it, -3 < A < 0; A > 0 lowers them.)
``ActivationDynamics`` advances m muscles at once; a single node uses it with m = 1 and so does
``model``-level offline simulation, which is why the node and ``simulate`` agree bit for bit.
A muscle without dynamics (``none``) passes its input through unchanged.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum

import numpy as np
from numpy.typing import NDArray

__all__ = ["ACTIVATION_TIME_CONSTANT", "DEACTIVATION_TIME_CONSTANT", "ActivationDynamics", "ActivationKind",
           "ActivationParams", "shape"]

ACTIVATION_TIME_CONSTANT = 0.010     # s, OpenSim's default
DEACTIVATION_TIME_CONSTANT = 0.040   # s

Array = NDArray[np.float64]


class ActivationKind(str, Enum):
    """``none``: the activation input is a (the node's behaviour without dynamics);
    ``first_order``: the excitation (or EMG) drives a through the first-order dynamics."""

    NONE = "none"
    FIRST_ORDER = "first_order"


@dataclass(frozen=True)
class ActivationParams:
    kind: ActivationKind = ActivationKind.NONE
    activation_time_constant: float = ACTIVATION_TIME_CONSTANT
    deactivation_time_constant: float = DEACTIVATION_TIME_CONSTANT
    shape_factor: float = 0.0

    def __post_init__(self) -> None:
        for name in ("activation_time_constant", "deactivation_time_constant"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a finite time > 0 s, not {v!r}")
        if not (math.isfinite(self.shape_factor) and -20.0 <= self.shape_factor <= 20.0):
            raise ValueError(f"activation_shape_factor must be finite in [-20, 20], not {self.shape_factor!r}")

    @property
    def dynamic(self) -> bool:
        return self.kind is ActivationKind.FIRST_ORDER


def shape(a: Array, factor: Array) -> Array:
    """CEINMS's a' = (e^{A a} - 1)/(e^A - 1), a' = a where A = 0 (elementwise)."""
    lin = factor == 0.0
    safe = np.where(lin, 1.0, factor)
    return np.where(lin, a, np.expm1(safe * a) / np.expm1(safe))


class ActivationDynamics:
    """The activation state of m muscles, advanced by ``step(u)`` once per tick of ``rate_hz``."""

    def __init__(self, params: Sequence[ActivationParams], rate_hz: float) -> None:
        if not (math.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f"rate_hz must be > 0, not {rate_hz!r}")
        h = 1.0 / rate_hz
        self.m = len(params)
        self.params = tuple(params)
        # e^{-h/tau} once, with math.exp (the same bits everywhere the dynamics run)
        self.decay_up = np.array([math.exp(-h / p.activation_time_constant) for p in params])
        self.decay_down = np.array([math.exp(-h / p.deactivation_time_constant) for p in params])
        self.factor = np.array([p.shape_factor for p in params])
        self._shaped = bool(np.any(self.factor != 0.0))
        self.dynamic = np.array([p.dynamic for p in params], dtype=bool)
        self.state = np.zeros(self.m)          # the linear state a_k
        self.activation = np.zeros(self.m)     # what the muscles use (shaped state; input where no dynamics)
        self._decay = np.zeros(self.m)
        self._d = np.zeros(self.m)
        self._up = np.zeros(self.m, dtype=bool)
        self._scalar = self.m == 1 and not self._shaped and bool(self.dynamic[0])
        self._up1 = float(self.decay_up[0]) if self.m else 0.0
        self._down1 = float(self.decay_down[0]) if self.m else 0.0

    def step(self, u: Array, passthrough: Array | None = None) -> Array:
        """One tick with excitation ``u`` (m,) held over it; returns ``activation`` (m,): the shaped
        new state for muscles with dynamics, ``passthrough`` (the activation input) for the others."""
        if self._scalar and passthrough is None:      # one linear muscle: the same IEEE operations on floats
            a0, u0 = float(self.state[0]), float(u[0])
            a1 = u0 + (a0 - u0) * (self._up1 if u0 > a0 else self._down1)
            self.state[0] = a1
            self.activation[0] = a1
            return self.activation
        a = self.state
        np.greater(u, a, out=self._up)
        np.copyto(self._decay, self.decay_down)
        np.copyto(self._decay, self.decay_up, where=self._up)
        np.subtract(a, u, out=self._d)
        self._d *= self._decay
        np.add(u, self._d, out=a)              # a_{k+1} = u + (a_k - u) e^{-h/tau}
        out = self.activation
        np.copyto(out, shape(a, self.factor) if self._shaped else a)
        if passthrough is not None:
            np.copyto(out, passthrough, where=~self.dynamic)
        return out

    def reset(self, mask: NDArray[np.bool_] | None = None) -> None:
        """Back to rest (a = 0) for the muscles in ``mask`` (all when None)."""
        if mask is None:
            self.state.fill(0.0)
            self.activation.fill(0.0)
        else:
            self.state[mask] = 0.0
            self.activation[mask] = 0.0

    def run(self, u: Array) -> Array:
        """Offline: the activations of N ticks of excitations ``u`` (N x m) from the current state."""
        out = np.empty_like(np.asarray(u, dtype=np.float64))
        for k in range(out.shape[0]):
            out[k] = self.step(np.ascontiguousarray(u[k], dtype=np.float64))
        return out
