"""The EMG envelope, streamed block by block with carried filter state.  Pure numpy/scipy, no ROS.

CEINMS-RT's processing of raw EMG into excitation: a high-pass Butterworth (``highpass_hz``,
default 30 Hz) removes motion artefacts and offset, full-wave rectification, a low-pass
Butterworth (``lowpass_hz``, default 6 Hz) gives the linear envelope, which is divided by the
channel's maximum (``emg_max``, e.g. from a maximal voluntary contraction) and clipped to
[0, 1]: the excitation u.  Both filters are second order (``ORDER``), as second-order sections
(``scipy.signal.butter(..., output="sos")``) run by ``scipy.signal.sosfilt`` with the state
carried from block to block, so the streamed envelope equals ``sosfilt`` over the whole record
from rest (``offline_envelope``).

A block is (channels x samples).  ``restart()`` returns the filters to rest: the node does it
after a lost block (a gap in the publication sequence numbers) or a block with bad samples, so
nothing is bridged — the envelope rises again from 0 as at start-up (the low-pass's settling,
~0.1 s at 6 Hz), and the count of lost blocks and bad samples is in the diagnostics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import signal

__all__ = ["ORDER", "EmgEnvelope", "EmgFilter", "excitation_of", "offline_envelope"]

ORDER = 2          # Butterworth order of the high-pass and of the low-pass

Array = NDArray[np.float64]


@dataclass(frozen=True)
class EmgFilter:
    """The filter design: sample rate and the two corner frequencies [Hz]."""

    rate_hz: float = 1000.0
    highpass_hz: float = 30.0
    lowpass_hz: float = 6.0

    def __post_init__(self) -> None:
        nyquist = self.rate_hz / 2.0
        if not (math.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise ValueError(f"emg_rate_hz must be a finite rate > 0 Hz, not {self.rate_hz!r}")
        for name in ("highpass_hz", "lowpass_hz"):
            v = getattr(self, name)
            if not (math.isfinite(v) and 0 < v < nyquist):
                raise ValueError(f"emg_{name} must be in (0, {nyquist:g}) Hz (below half emg_rate_hz), not {v!r}")

    def sections(self) -> tuple[Array, Array]:
        """(high-pass sos, low-pass sos)."""
        hp = signal.butter(ORDER, self.highpass_hz, btype="highpass", fs=self.rate_hz, output="sos")
        lp = signal.butter(ORDER, self.lowpass_hz, btype="lowpass", fs=self.rate_hz, output="sos")
        return np.asarray(hp, dtype=np.float64), np.asarray(lp, dtype=np.float64)


class EmgEnvelope:
    """The streaming envelope of ``channels`` EMG channels."""

    def __init__(self, design: EmgFilter, channels: int = 1) -> None:
        self.design = design
        self.channels = channels
        self.hp, self.lp = design.sections()
        self._zi_hp = np.zeros((self.hp.shape[0], channels, 2))
        self._zi_lp = np.zeros((self.lp.shape[0], channels, 2))
        self.samples = 0                  # samples filtered since the last restart

    def restart(self, channels: NDArray[np.bool_] | None = None) -> None:
        """The filters back to rest (zero state): every channel, or those in the mask ``channels``."""
        if channels is None:
            self._zi_hp.fill(0.0)
            self._zi_lp.fill(0.0)
            self.samples = 0
        else:
            self._zi_hp[:, channels, :] = 0.0
            self._zi_lp[:, channels, :] = 0.0

    def process(self, block: Array) -> Array:
        """The envelope of one block (channels x samples), continuing from the previous block."""
        x = np.asarray(block, dtype=np.float64)
        if x.ndim != 2 or x.shape[0] != self.channels:
            raise ValueError(f"an EMG block must be ({self.channels} channels x samples), not {x.shape}")
        high, self._zi_hp = signal.sosfilt(self.hp, x, axis=-1, zi=self._zi_hp)
        env, self._zi_lp = signal.sosfilt(self.lp, np.abs(high), axis=-1, zi=self._zi_lp)
        self.samples += x.shape[1]
        return np.asarray(env, dtype=np.float64)


def excitation_of(envelope: Array, emg_max: Array | float) -> Array:
    """u = clip(envelope / emg_max, 0, 1) (``emg_max`` per channel: shape (channels, 1) or a number)."""
    return np.clip(envelope / emg_max, 0.0, 1.0)


def offline_envelope(design: EmgFilter, record: Array) -> Array:
    """The envelope of a whole record (channels x N, or N) from rest: ``sosfilt`` of each stage."""
    hp, lp = design.sections()
    x = np.asarray(record, dtype=np.float64)
    return np.asarray(signal.sosfilt(lp, np.abs(signal.sosfilt(hp, x, axis=-1)), axis=-1), dtype=np.float64)
