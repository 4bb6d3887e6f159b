"""The signal chain offline, per model step: EMG -> excitation at the ticks -> activation.  Pure.

``model.simulate(..., activation_dynamics=..., excitation=... | emg=...)`` uses these, so a run
without ROS goes through the very code the node runs (``ActivationDynamics`` with m = 1, the
``sosfilt`` envelope, whose block-by-block result is bitwise the whole record's): given the
excitation a node applied, ``simulate`` reproduces its activation and outputs bit for bit.

Timing as in the node: step k (of ``rate_hz``) ends at t_k = (k + 1)/rate_hz and uses the newest
EMG sample whose time + ``delay_s`` is at or before t_k (zero-order hold; before the first one,
u = 0); EMG sample j is at ``start_s`` + j/emg_rate_hz.  Times are compared in integer ns.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .activation import ActivationDynamics, ActivationParams
from .emg import EmgFilter, excitation_of, offline_envelope

__all__ = ["EmgProfile", "activation_per_step", "excitation_per_step"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class EmgProfile:
    """A raw EMG record of one channel for an offline run."""

    samples: Array
    design: EmgFilter = field(default_factory=EmgFilter)
    emg_max: float = 1.0
    delay_s: float = 0.02
    start_s: float = 0.0

    def envelope(self) -> Array:
        return offline_envelope(self.design, np.asarray(self.samples, dtype=np.float64))

    def excitation(self) -> Array:
        """u of every sample: envelope / emg_max, clipped to [0, 1]."""
        return np.asarray(excitation_of(self.envelope(), self.emg_max), dtype=np.float64)


def excitation_per_step(emg: EmgProfile, steps: int, rate_hz: float) -> Array:
    """The excitation each of ``steps`` model steps uses (zero-order hold of the delayed samples)."""
    u = emg.excitation()
    n = len(u)
    sample_ns = (np.int64(round((emg.start_s + emg.delay_s) * 1e9))
                 + np.round(np.arange(n) * (1e9 / emg.design.rate_hz)).astype(np.int64))
    tick_ns = np.round(np.arange(1, steps + 1) * (1e9 / rate_hz)).astype(np.int64)
    idx = np.searchsorted(sample_ns, tick_ns, side="right") - 1
    return np.where(idx >= 0, u[np.clip(idx, 0, max(n - 1, 0))] if n else 0.0, 0.0)


def activation_per_step(params: ActivationParams, rate_hz: float, excitation: ArrayLike,
                        reset: ArrayLike | None = None) -> Array:
    """The activation of every step for excitations ``excitation`` (one per step); a True in
    ``reset`` returns the dynamics to rest before that step (as the node's reset does)."""
    u = np.asarray(excitation, dtype=np.float64)
    rs = np.zeros(len(u), dtype=bool) if reset is None else np.asarray(reset, dtype=bool)
    dyn = ActivationDynamics([params], rate_hz)
    out = np.empty(len(u))
    one = np.zeros(1)
    for k in range(len(u)):
        if rs[k]:
            dyn.reset()
        one[0] = u[k]
        out[k] = dyn.step(one)[0]
    return out
