"""The single node's core: one muscle of a ``GroupCore`` (m = 1), with scalar inputs.  Pure, no rclpy.

There is one engine.  Validation, the jitter buffers, the events on the commands' timeline,
the bound check of every applied value, activation dynamics, joint space and the model step
are ``GroupCore``'s; this class only names them the way the single-muscle contract does
(a value per input, counters per input, one drive) and binds the outputs the single node
publishes.  Threads as in ``GroupCore``: ``offer*`` and ``step`` on the thread that runs the
ticks, ``request_*`` from any thread.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from ...model import Chain, Drive
from ...model.joints import JointMuscle
from .channels import APPLIED_EXCITATION, APPLIED_LAYOUT, APPLIED_NAMES, Channel, InputCounters, Verdict
from .group_core import GroupCore
from .group_params import GroupParams, MuscleSpec
from .params import NodeParams
from .timed import ChannelTiming

__all__ = ["APPLIED_EXCITATION", "APPLIED_LAYOUT", "APPLIED_NAMES", "Channel", "InputCounters", "MuscleCore",
           "Verdict"]

class _Column:
    """A GroupCore counter array (channels x m) seen as the one muscle's list per Channel."""

    def __init__(self, attr: str) -> None:
        self.attr = attr

    def __get__(self, core: "MuscleCore", owner: type | None = None) -> list[int]:
        return [int(v) for v in getattr(core.group, self.attr)[:, 0]]


class MuscleCore:
    """One muscle: the latest accepted inputs, stepped once per ``step()`` by a one-muscle GroupCore."""

    def __init__(self, params: NodeParams, chain: Chain, name: str = "muscle") -> None:
        self.params = params
        self.chain = chain
        self.n = chain.n
        self.group = g = GroupCore(GroupParams(params, (MuscleSpec(name, params),)), [chain])
        self.batch = b = g.batch
        self.joint: JointMuscle | None = params.joint_muscle()
        self.dynamics = g.dynamics
        # applied inputs of the last step (P_zew, a, x_0 command, drive code, step index, excitation):
        # the group's row, updated in place by every step
        self.applied: NDArray[np.float64] = g.applied[0]
        # the outputs of the last step, updated in place: surface points (x, v, element force), P_kurcz, F_origin
        self.x, self.v, self.f = b.surface_x, b.surface_v, b.surface_f
        self.p_kurcz, self.f_origin = b.p_kurcz, b.f_origin
        self.description = dict(b.steppers[0].description)

    # -- inputs (the thread that runs the ticks) ------------------------------------
    def offer(self, channel: Channel, value: float, now_ns: int, time_ns: int | None = None) -> Verdict:
        """Validate one received value (``GroupCore.offer_one``).  ``now_ns`` (monotonic) dates it
        for staleness; ``time_ns`` is the sample's time on the tick clock (stamp or receive time),
        applied at the first tick at or after ``time_ns + input_delay``; None: the next tick."""
        return self.group.offer_one(channel, 0, value, now_ns, time_ns)

    def offer_series(self, channel: Channel, times_ns: Sequence[int], values: Sequence[float], now_ns: int) -> None:
        """Samples made ahead of the core, already valid (the EMG chain's excitation, in [0, 1])."""
        v = np.asarray(values, dtype=np.float64).reshape(1, -1)
        self.group.offer_series(channel, times_ns, v, np.ones(1, dtype=bool), now_ns)

    def malformed(self, channel: Channel) -> Verdict:
        return self.group.malformed(channel, 0)

    def stamp_skewed(self, channel: Channel) -> Verdict:
        """A sample whose stamp is from another clock (rejected before ``offer``)."""
        return self.group.stamp_skewed(channel, 0)

    # -- counters (per Channel) --------------------------------------------------------
    @property
    def held(self) -> list[float]:
        """The latest accepted value per Channel (a joint-space muscle's angle: ``q``)."""
        return self.group.held[:, 0].tolist()

    # per-Channel counters: the one muscle's column of the group's (channels x 1) arrays
    received = _Column("received")
    rejected_nonfinite = _Column("rejected_nonfinite")
    rejected_range = _Column("rejected_range")
    rejected_malformed = _Column("rejected_malformed")
    rejected_mode = _Column("rejected_mode")
    clamped = _Column("clamped")
    skewed = _Column("rejected_skewed")
    applied_limited = _Column("applied_limited")

    @property
    def missing_joint(self) -> int:
        return int(self.group.missing_joint[0])

    @property
    def model_faults(self) -> int:
        return int(self.group.model_faults[0])

    @property
    def resets(self) -> int:
        return self.group.resets

    def counters(self, channel: Channel) -> InputCounters:
        c = channel.value
        return InputCounters(self.received[c], self.rejected_nonfinite[c], self.rejected_range[c],
                             self.rejected_malformed[c], self.clamped[c], self.skewed[c], self.rejected_mode[c])

    def timing(self, channel: Channel) -> ChannelTiming:
        """The channel's jitter buffer counters (input_delay 0: no buffer, nothing late)."""
        t = self.group.timing(channel)
        return t if t is not None else ChannelTiming(0, 0, 0, 0)

    def angle_timing(self) -> ChannelTiming:
        """The joint angle's jitter buffer counters (joint space)."""
        jn = self.group.joints
        return jn.timing()[0] if jn is not None else ChannelTiming(0, 0, 0, 0)

    def total_late(self) -> int:
        """Late samples of the Float64 inputs (a joint's angles: ``angle_timing``)."""
        return sum(self.timing(c).late for c in Channel)

    def total_rejected(self) -> int:
        return int(self.group.rejected()[:, 0].sum())

    def total_clamped(self) -> int:
        return self.group.total_clamped()

    @property
    def drive(self) -> Drive:
        return self.group.drive_of(0)

    @property
    def force_limit(self) -> float:
        return float(self.group.force_limit[0])

    @property
    def displacement_limit(self) -> float:
        return float(self.group.displacement_limit[0])

    def stale_channels(self, now_ns: int, timeout_s: float) -> tuple[Channel, ...]:
        """Inputs the current drive uses, received once but not refreshed within ``timeout_s``."""
        g = self.group
        g.stale_timeout_s[0] = timeout_s
        stale = g.stale(now_ns)[:, 0]
        return tuple(c for c in Channel if stale[c.value])

    # -- events (any thread; applied at time_ns + input_delay, None: at the next tick) -----------
    def request_reset(self, time_ns: int | None = None) -> None:
        self.group.request_reset(time_ns=time_ns)

    def request_drive(self, drive: Drive, time_ns: int | None = None) -> None:
        self.group.request_drive(0, drive, time_ns)

    def request_limits(self, force_limit: float, displacement_limit: float, time_ns: int | None = None) -> None:
        self.group.request_limits(0, force_limit, displacement_limit, time_ns)

    # -- the tick -------------------------------------------------------------------------
    def step(self, tick_ns: int | None = None) -> None:
        """One model step (``GroupCore.step``); the outputs are in ``x``, ``v``, ``f``, ``p_kurcz``,
        ``f_origin`` and ``applied`` (in place), ``q``/``torque`` for a joint-space muscle."""
        self.group.step(tick_ns)

    def out(self) -> NDArray[np.float64]:
        """The last step's outputs in ``Stepper.out`` layout [x (n), v (n), f (n), P_kurcz, F_origin] (a copy)."""
        return self.batch.out(0)

    @property
    def q(self) -> float:
        """The joint angle of the last step [rad] (joint space)."""
        jn = self.group.joints
        return float(jn.q[0]) if jn is not None else 0.0

    @property
    def torque(self) -> float:
        """r(q)·F_t of the last step [N·m] (joint space)."""
        jn = self.group.joints
        return float(jn.tau[0]) if jn is not None else 0.0

    @property
    def time(self) -> float:
        """Model time [s]."""
        return float(self.batch.time[0])

    def rest(self) -> None:
        """Back to rest at once (model time 0), outside the timeline: before the first tick only."""
        self.batch.reset()
        self.applied[4] = 0.0
