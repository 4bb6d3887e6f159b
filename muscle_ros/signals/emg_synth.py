"""A synthetic surface EMG of bursts, seeded (the demo's and the tests' signal).  Pure numpy/scipy.

The usual model of surface EMG (e.g. De Luca's; band-limited Gaussian noise whose variance
follows the muscle's drive):

    emg(t) = d(t) * n(t) + b(t) + r(t)

- n(t): white Gaussian noise band-passed to the surface-EMG band ``band_hz`` (20-450 Hz, 4th-order
  Butterworth, zero-phase), scaled to unit standard deviation;
- d(t): the drive, 0 at rest and ``amplitude`` (in the amplifier's unit, e.g. mV) during a burst;
  each burst of ``bursts`` (start s, duration s, level 0..1) ramps up and down with a raised-cosine
  edge of ``ramp_s``;
- b(t): baseline noise of standard deviation ``noise``; r(t): a slow motion artefact
  ``artefact`` * sin(2 pi 1.5 t), which the envelope's 30 Hz high-pass removes.

With the default amplitude of 1 and full-level bursts the rectified, 6 Hz low-passed envelope of
d*n settles near sqrt(2/pi) ~ 0.8 (the mean of |N(0, 1)|), which is why the demo's emg_max is
about that.  Same seed, same samples.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import signal

__all__ = ["DEFAULT_BURSTS", "EmgBursts", "drive"]

DEFAULT_BURSTS: tuple[tuple[float, float, float], ...] = ((0.5, 1.0, 1.0), (2.0, 0.6, 0.5), (3.0, 1.2, 0.8))

Array = NDArray[np.float64]


def drive(t: Array, bursts: Sequence[tuple[float, float, float]], amplitude: float, ramp_s: float) -> Array:
    """d(t): the bursts' levels with raised-cosine ramps of ``ramp_s`` at both ends."""
    d = np.zeros_like(t)
    for start, duration, level in bursts:
        up = np.clip((t - start) / ramp_s, 0.0, 1.0)
        down = np.clip((start + duration - t) / ramp_s, 0.0, 1.0)
        edge = np.minimum(up, down)
        d = np.maximum(d, level * 0.5 * (1.0 - np.cos(np.pi * edge)))
    return amplitude * d


@dataclass(frozen=True)
class EmgBursts:
    rate_hz: float = 1000.0
    duration_s: float = 4.5
    bursts: tuple[tuple[float, float, float], ...] = DEFAULT_BURSTS
    amplitude: float = 1.0
    ramp_s: float = 0.1
    noise: float = 0.01
    artefact: float = 0.2
    band_hz: tuple[float, float] = (20.0, 450.0)
    seed: int = 1

    def samples(self) -> tuple[Array, Array, Array]:
        """(t [s], emg, d(t)): ``duration_s * rate_hz`` samples from t = 0."""
        n = int(round(self.duration_s * self.rate_hz))
        t = np.arange(n) / self.rate_hz
        rng = np.random.default_rng(self.seed)
        hi = min(self.band_hz[1], 0.45 * self.rate_hz)
        sos = signal.butter(4, (self.band_hz[0], hi), btype="bandpass", fs=self.rate_hz, output="sos")
        carrier = signal.sosfiltfilt(sos, rng.normal(0.0, 1.0, n))
        carrier /= np.std(carrier)
        d = drive(t, self.bursts, self.amplitude, self.ramp_s)
        emg = d * carrier + rng.normal(0.0, self.noise, n) + self.artefact * np.sin(2 * np.pi * 1.5 * t)
        return t, np.asarray(emg, dtype=np.float64), d

    def blocks(self, size: int) -> list[Array]:
        """The EMG in consecutive blocks of ``size`` samples (the last one may be shorter)."""
        emg = self.samples()[1]
        return [emg[k:k + size].copy() for k in range(0, len(emg), size)]
