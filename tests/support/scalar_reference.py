"""The scalar reference core: the single node's core as it was before the one engine (one muscle,
plain Python floats, the model's single ``Stepper``), kept as an independent oracle.

``muscle_ros.ros.engine.core.MuscleCore`` is now a one-muscle ``GroupCore``; tests/ros/engine/test_engine_oracle.py
asserts that it gives these exact bits (outputs, applied inputs, counters) on random streams with
the timed path, rejected samples, events, activation dynamics and joint space.  Not product code:
nothing under muscle_ros/ imports it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from muscle_ros.model import Chain, Drive, Stepper, make_stepper
from muscle_ros.ros.engine.buffers import float_view
from muscle_ros.ros.engine.channels import APPLIED_NAMES, Channel, InputCounters, Verdict
from muscle_ros.ros.engine.params import NodeParams
from muscle_ros.ros.engine.signal_params import activation_dynamics
from muscle_ros.ros.engine.timed import ChannelTiming, TimedChannel
from muscle_ros.ros.engine.timeline import EventKind, Timeline, TimedEvent

__all__ = ["ScalarCore"]

_NCH = len(Channel)


class ScalarCore:
    """Holds the latest accepted inputs and steps the model once per ``step()``."""

    def __init__(self, params: NodeParams, chain: Chain) -> None:
        self.params = params
        self.chain = chain
        self.stepper: Stepper = make_stepper(chain, params.solver, params.rate_hz)
        self.n = chain.n
        self.drive: Drive = params.drive
        self.force_limit = params.force_limit
        self.displacement_limit = params.displacement_limit
        self.held = [0.0] * _NCH                     # latest accepted value per Channel
        self.last_rx_ns = [0] * _NCH                 # monotonic ns of the last accepted value, 0 = never
        self.received = [0] * _NCH
        self.rejected_nonfinite = [0] * _NCH
        self.rejected_range = [0] * _NCH
        self.rejected_malformed = [0] * _NCH
        self.rejected_mode = [0] * _NCH              # the input the activation dynamics mode does not take
        self.clamped = [0] * _NCH
        self.skewed = [0] * _NCH                     # stamps from another clock, rejected
        # activation dynamics (first_order): excitation -> a; the activation input is then refused
        self.dynamics = activation_dynamics(params)
        # (and with excitation_source emg the excitation topic: the EMG chain feeds the channel, offer_series)
        self.refused: frozenset[Channel] = frozenset(
            ({Channel.ACTIVATION} | ({Channel.EXCITATION} if params.takes_emg else set()))
            if self.dynamics is not None else {Channel.EXCITATION})
        self._u = np.zeros(1)
        # one jitter buffer per Channel: samples applied at their time + input_delay
        delay_ns = int(round(params.input_delay_s() * 1e9))
        self.timed = [TimedChannel(params.hold_of(c.topic), delay_ns, 0.0) for c in Channel]
        # joint space: the angle is timed like x_0 and mapped at the tick, x_0 = x_0(q)
        self.joint = params.joint_muscle()
        self.angle = TimedChannel(params.hold_insertion_displacement, delay_ns, 0.0)
        self.missing_joint = 0
        self.q = 0.0                                 # the joint angle of the last step
        self.torque = 0.0                            # r(q)·F_t of the last step [N·m]
        # applied values (after hold, delay and extrapolation) checked against the limits: one
        # beyond them is applied at the limit (NaN: the previous applied value), counted
        self.applied_limited = [0] * _NCH
        self.model_faults = 0                        # steps whose outputs were not finite (model reset)
        self.resets = 0
        # resets, drive changes and new limits: applied at their time + input_delay, like commands
        self.timeline: Timeline[Any] = Timeline(delay_ns)
        # applied inputs of the last step: P_zew, a, x_0 command, drive code, step index
        self.applied = np.zeros(len(APPLIED_NAMES))
        self._applied_view = float_view(self.applied)
        self._out_view = float_view(self.stepper.out)       # overwritten in place by every step

    # -- inputs (the thread that runs the ticks) ------------------------------------
    def offer(self, channel: Channel, value: float, now_ns: int, time_ns: int | None = None) -> Verdict:
        """Validate one received value; accepted values go to the channel's jitter buffer.

        ``now_ns`` (monotonic) dates the value for staleness; ``time_ns`` is the sample's time
        on the tick clock (header stamp or receive time): it is applied at the first tick at or
        after ``time_ns + input_delay``.  Without ``time_ns`` it is used by the next tick."""
        i = channel.value
        self.received[i] += 1
        if channel in self.refused:
            self.rejected_mode[i] += 1
            return Verdict.REJECTED_MODE
        if not math.isfinite(value):
            self.rejected_nonfinite[i] += 1
            self._hold_at(i, time_ns)
            return Verdict.REJECTED_NONFINITE
        verdict = Verdict.ACCEPTED
        if channel is Channel.ACTIVATION or channel is Channel.EXCITATION:
            if value < 0.0 or value > 1.0:
                value = 0.0 if value < 0.0 else 1.0
                self.clamped[i] += 1
                verdict = Verdict.CLAMPED
        else:
            limit = self.force_limit if channel is Channel.EXTERNAL_FORCE else self.displacement_limit
            if abs(value) > limit:
                self.rejected_range[i] += 1
                self._hold_at(i, time_ns)
                return Verdict.REJECTED_RANGE
        self.held[i] = float(value)
        self.last_rx_ns[i] = now_ns
        timed = self.timed[i]
        if time_ns is None:
            timed.push_now(float(value))
        else:
            timed.push(time_ns, float(value))
        return verdict

    def _hold_at(self, i: int, time_ns: int | None) -> None:
        """A rejected sample: the last accepted value repeats at its time (the group's rule for
        a rejected entry of an array command, so both cores follow the same path)."""
        if time_ns is not None and self.timed[i].delay_ns:
            self.timed[i].push(time_ns, self.held[i])

    def offer_series(self, channel: Channel, times_ns: Sequence[int], values: Sequence[float], now_ns: int) -> None:
        """Samples made ahead of the core, already valid (the EMG chain's excitation, in [0, 1]):
        each applied at its time + input_delay, as a timed input's."""
        i = channel.value
        timed = self.timed[i]
        for t, v in zip(times_ns, values, strict=True):
            timed.push(int(t), float(v))
        if len(values):
            self.held[i] = float(values[-1])
            self.last_rx_ns[i] = now_ns

    def offer_angle(self, q: float, now_ns: int, time_ns: int | None = None) -> Verdict:
        """Validate one joint angle [rad] (joint space): its x_0(q) is the displacement input."""
        i = Channel.INSERTION_DISPLACEMENT.value
        self.received[i] += 1
        joint = self.joint
        if joint is None:
            raise RuntimeError("offer_angle without a joint")
        if not math.isfinite(q):
            self.rejected_nonfinite[i] += 1
            return Verdict.REJECTED_NONFINITE
        x0 = joint.x0(q)
        if not abs(x0) <= self.displacement_limit:
            self.rejected_range[i] += 1
            return Verdict.REJECTED_RANGE
        self.held[i] = x0
        self.last_rx_ns[i] = now_ns
        if time_ns is None:
            self.angle.push_now(float(q))
        else:
            self.angle.push(time_ns, float(q))
        return Verdict.ACCEPTED

    def joint_missing(self) -> Verdict:
        self.received[Channel.INSERTION_DISPLACEMENT.value] += 1
        self.missing_joint += 1
        return Verdict.REJECTED_MISSING

    def malformed(self, channel: Channel) -> Verdict:
        self.received[channel.value] += 1
        self.rejected_malformed[channel.value] += 1
        return Verdict.REJECTED_MALFORMED

    def stamp_skewed(self, channel: Channel) -> Verdict:
        """A sample whose stamp is from another clock (rejected before ``offer``)."""
        self.received[channel.value] += 1
        self.skewed[channel.value] += 1
        return Verdict.REJECTED_SKEWED

    def counters(self, channel: Channel) -> InputCounters:
        i = channel.value
        return InputCounters(self.received[i], self.rejected_nonfinite[i], self.rejected_range[i],
                             self.rejected_malformed[i], self.clamped[i], self.skewed[i], self.rejected_mode[i])

    def timing(self, channel: Channel) -> ChannelTiming:
        return self.timed[channel.value].counters()

    def total_late(self) -> int:
        return sum(t.late for t in self.timed)

    def total_rejected(self) -> int:
        return (sum(self.rejected_nonfinite) + sum(self.rejected_range) + sum(self.rejected_malformed)
                + sum(self.rejected_mode) + self.missing_joint + sum(self.skewed))

    def total_clamped(self) -> int:
        return sum(self.clamped)

    def relevant_channels(self) -> tuple[Channel, ...]:
        """The inputs the current drive uses."""
        act = Channel.EXCITATION if self.dynamics is not None else Channel.ACTIVATION
        if self.drive is Drive.FORCE:
            return (Channel.EXTERNAL_FORCE, act)
        return (act, Channel.INSERTION_DISPLACEMENT)

    def stale_channels(self, now_ns: int, timeout_s: float) -> tuple[Channel, ...]:
        """Relevant inputs received at least once but not refreshed within ``timeout_s``."""
        if timeout_s <= 0.0:
            return ()
        limit = int(timeout_s * 1e9)
        return tuple(c for c in self.relevant_channels()
                     if self.last_rx_ns[c.value] and now_ns - self.last_rx_ns[c.value] > limit)

    # -- events (any thread; applied at time_ns + input_delay, None: at the next tick) -----------
    def request_reset(self, time_ns: int | None = None) -> None:
        self.timeline.put(EventKind.RESET, None, time_ns)

    def request_drive(self, drive: Drive, time_ns: int | None = None) -> None:
        self.timeline.put(EventKind.DRIVE, drive, time_ns)

    def request_limits(self, force_limit: float, displacement_limit: float, time_ns: int | None = None) -> None:
        self.timeline.put(EventKind.LIMITS, (force_limit, displacement_limit), time_ns)

    def _apply(self, ev: TimedEvent[Any]) -> None:
        if ev.kind is EventKind.RESET:
            self.stepper.reset()
            if self.dynamics is not None:
                self.dynamics.reset()
            self.resets += 1
        elif ev.kind is EventKind.DRIVE:
            self.drive = ev.payload
        else:
            self.force_limit, self.displacement_limit = ev.payload

    # -- the tick (loop thread) -------------------------------------------------------
    def step(self, tick_ns: int | None = None) -> np.ndarray:
        """One model step; returns the stepper's output vector.

        With ``tick_ns`` (the tick's time on the clock of the input times) each input is its
        jitter buffer's value at that time (FOH/ZOH of the samples due by then); without it,
        the latest accepted values (immediate)."""
        if self.timeline:
            for ev in self.timeline.due(tick_ns):
                self._apply(ev)
        st = self.stepper
        joint = self.joint
        held: Sequence[float]
        if tick_ns is None:
            held = self.held
            if joint is not None:
                self.q = self.angle.value
        else:
            held = [t.at(tick_ns) for t in self.timed]
            if joint is not None:
                self.q = q = self.angle.at(tick_ns)
                held[2] = joint.x0(q)
        drive = self.drive
        if drive is Drive.FORCE:
            p_zew, a, x_cmd = held[0], held[1], 0.0
        else:
            p_zew, a, x_cmd = 0.0, held[1], held[2]
        u = 0.0
        dyn = self.dynamics
        if dyn is not None:                          # a from the excitation, exactly over the tick
            self._u[0] = u = held[3]
            a = float(dyn.step(self._u)[0])
        ap = self._applied_view
        fl, dl = self.force_limit, self.displacement_limit
        if not -fl <= p_zew <= fl:
            p_zew = _bounded(p_zew, ap[0], -fl, fl)
            self.applied_limited[0] += 1
        if not 0.0 <= a <= 1.0:
            a = _bounded(a, ap[1], 0.0, 1.0)
            self.applied_limited[1] += 1
        if not -dl <= x_cmd <= dl:
            x_cmd = _bounded(x_cmd, ap[2], -dl, dl)
            self.applied_limited[2] += 1
        out = st.step(p_zew, a, x_cmd, drive)
        # a NaN or Inf anywhere makes the sum non-finite (an overflowing sum of finite values
        # would too, which bounded inputs cannot produce); 5x cheaper than isfinite().all()
        if not math.isfinite(sum(self._out_view)):   # never publish a non-finite output
            self.model_faults += 1
            st.reset()
            out = st.out
        if joint is not None:
            self.torque = joint.moment_arm.torque(self.q, out[3 * self.n])
        ap[0] = p_zew
        ap[1] = a
        ap[2] = x_cmd
        ap[3] = 0.0 if drive is Drive.FORCE else 1.0
        ap[4] = float(st.steps)
        ap[5] = u
        return out


def _bounded(v: float, prev: float, lo: float, hi: float) -> float:
    """``v`` within [lo, hi] (NaN: ``prev``, itself bounded)."""
    if v != v:
        v = prev
    return lo if v < lo else hi if v > hi else v
