"""The ``emg`` input of a node: raw EMG blocks -> envelope -> excitation samples.  Pure (no rclpy).

A message (``std_msgs/Float64MultiArray``) is one block of raw samples at ``emg_rate_hz``, its
last sample at the message's time (the receive time, de-jittered like every unstamped input).
Single node: ``data`` = the B samples of the one channel.  Group: one channel per muscle in the
order of ``muscles``, muscle-major (``data[i * B + j]`` = muscle i, sample j; ``layout`` is not
needed: B = len(data) / m, a length that is not a multiple of m is rejected whole).  Sample j
of a block ending at time T is at T - (B-1-j)/emg_rate_hz; its excitation is applied at that
time + ``emg_delay_s`` (+ the node's ``input_delay``, as every timed input).

Never bridged: a gap in the publication sequence numbers (lost blocks, counted as ``lost_blocks``)
or a block with a NaN/Inf sample (``bad_samples``, ``rejected_blocks``; in a group only that
muscle's channel) restarts the filters from rest, so the envelope starts again from 0; until
samples come again the excitation holds its last value, as every input does.  A muscle that does
not take EMG (activation_dynamics none, or excitation_source excitation) refuses its channel
(``refused_blocks``).  Sequence numbers are only known when the loop thread takes the messages
(the default); with executor callbacks a lost block is not detected.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum

import numpy as np
from numpy.typing import NDArray

from ...signals.emg import EmgEnvelope, EmgFilter, excitation_of

__all__ = ["EmgBlock", "EmgCounters", "EmgInput", "EmgVerdict"]


class EmgVerdict(str, Enum):
    ACCEPTED = "accepted"
    REFUSED = "refused"                 # no muscle of the node takes EMG
    BAD_SAMPLES = "bad_samples"         # a NaN/Inf sample: that channel's block dropped, its filters restart
    WRONG_LENGTH = "wrong_length"       # empty, or not a whole number of samples per muscle
    AFTER_GAP = "after_gap"             # accepted after lost blocks (the filters restarted first)


@dataclass(frozen=True)
class EmgBlock:
    verdict: EmgVerdict
    times_ns: Sequence[int]             # the samples' apply times (without input_delay)
    excitation: NDArray[np.float64]     # m x B, in [0, 1]
    accepted: NDArray[np.bool_]         # the channels whose samples are in ``excitation``


@dataclass(frozen=True)
class EmgCounters:
    blocks: int
    samples: int
    lost_blocks: int
    bad_samples: int
    rejected_blocks: int
    refused_blocks: int
    wrong_length: int


class EmgInput:
    """The EMG chain of m muscles (``takes``: which of them take EMG; ``emg_max`` per muscle)."""

    def __init__(self, design: EmgFilter, emg_max: Sequence[float], takes: Sequence[bool], delay_s: float) -> None:
        self.m = len(emg_max)
        self.design = design
        self.envelope = EmgEnvelope(design, self.m)
        self.emg_max = np.asarray(emg_max, dtype=np.float64).reshape(self.m, 1)
        self.takes = np.asarray(takes, dtype=bool)
        self.delay_ns = int(round(delay_s * 1e9))
        self.period_ns = 1e9 / design.rate_hz
        self._last_seq: int | None = None
        self.last_envelope = np.zeros(self.m)         # the newest envelope sample per channel
        self.blocks = self.samples = self.lost_blocks = self.bad_samples = 0
        self.rejected_blocks = self.refused_blocks = self.wrong_length = 0

    def counters(self) -> EmgCounters:
        return EmgCounters(self.blocks, self.samples, self.lost_blocks, self.bad_samples, self.rejected_blocks,
                           self.refused_blocks, self.wrong_length)

    def offer(self, data: NDArray[np.float64], time_ns: int, seq: int | None) -> EmgBlock:
        """One message's ``data`` whose last sample is at ``time_ns``; ``seq`` its publication sequence number."""
        self.blocks += 1
        empty = EmgBlock(EmgVerdict.REFUSED, (), np.zeros((self.m, 0)), np.zeros(self.m, dtype=bool))
        if not self.takes.any():
            self.refused_blocks += 1
            return empty
        if data.size == 0 or data.size % self.m:
            self.wrong_length += 1
            return EmgBlock(EmgVerdict.WRONG_LENGTH, (), empty.excitation, empty.accepted)
        verdict = EmgVerdict.ACCEPTED
        if seq is not None:
            last = self._last_seq
            if last is not None and seq > last + 1:
                self.lost_blocks += seq - last - 1
                self.envelope.restart()
                verdict = EmgVerdict.AFTER_GAP
            elif last is not None and seq <= last:        # a new or restarted publisher: a new record
                self.envelope.restart()
            self._last_seq = seq
        block = data.reshape(self.m, -1)
        b = block.shape[1]
        finite = np.isfinite(block)
        ok: NDArray[np.bool_] = np.asarray(finite.all(axis=1))
        bad: NDArray[np.bool_] | None = None
        if not ok.all():
            bad = ~ok
            self.bad_samples += int((~finite).sum())
            self.rejected_blocks += 1
            block = np.where(finite, block, 0.0)
            verdict = EmgVerdict.BAD_SAMPLES
        env = self.envelope.process(block)
        if bad is not None:
            self.envelope.restart(bad)                     # those channels start again from rest
        self.samples += b
        self.last_envelope = env[:, -1].copy()
        u = excitation_of(env, self.emg_max)
        end = time_ns + self.delay_ns
        times = [end - int(round((b - 1 - j) * self.period_ns)) for j in range(b)]
        return EmgBlock(verdict, times, u, ok & self.takes)
