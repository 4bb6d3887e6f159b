"""The group node's pure tick logic: vectorised input validation, zero-order hold, one batch step.

No rclpy here.  Inputs arrive as arrays of length m (one entry per muscle, in the
configured order — the Float64MultiArray convention of ros2_control's
forward_command_controller) or as single values for one muscle; ``step()`` runs
one ``BatchStepper.step`` for every muscle at once.  Nothing in ``step()`` loops
over muscles in Python.

Threads: ``offer*`` and ``step`` run on the thread that runs the ticks;
``request_reset``/``request_drive``/``request_limits`` may come from any thread: events on the
commands' timeline (``timeline.Timeline``), applied by the tick at their time + input_delay.
"""

from __future__ import annotations

import math
from dataclasses import astuple
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ...model import DRIVE_CODES, Chain, Drive
from ..contract import JOINT_STATES
from ...signals.activation import ActivationDynamics
from .channels import APPLIED_EXCITATION, APPLIED_NAMES, Channel, Verdict
from .group_joints import GroupJoints
from .group_params import GroupParams
from .params import NodeParams
from .timed import ChannelTiming, TimedChannel
from .timeline import EventKind, Timeline

if TYPE_CHECKING:
    from ...model.batch import BatchStepper

__all__ = ["GroupCore"]

_NCH = len(Channel)


class GroupCore:
    """Holds the latest accepted inputs of m muscles and steps them as one batch per ``step()``."""

    def __init__(self, params: GroupParams, chains: Sequence[Chain], batch: BatchStepper | None = None) -> None:
        if len(chains) != params.m:
            raise ValueError(f"{len(chains)} chains for {params.m} muscles")
        self.params = params
        self.names = params.names
        self.chains = tuple(chains)
        self.m = m = params.m
        if batch is None:
            from ...model.batch import BatchStepper

            batch = BatchStepper.build(self.chains, [s.params.solver for s in params.muscles], params.node.rate_hz)
        self.batch = batch
        if batch.m != m:
            raise ValueError(f"batch stepper has {batch.m} muscles, the group {m}")
        mp = [s.params for s in params.muscles]
        self.force_limit = np.array([p.force_limit for p in mp])
        self.displacement_limit = np.array([p.displacement_limit for p in mp])
        self.stale_timeout_s = np.array([p.stale_timeout_s for p in mp])
        self.drive = np.array([DRIVE_CODES[p.drive] for p in mp], dtype=np.int8)
        self._is_force = self.drive == 0
        self._is_disp = ~self._is_force
        # held inputs per Channel (row) and muscle (column); monotonic ns of the last accepted value
        self.held = np.zeros((_NCH, m))
        self.last_rx_ns = np.zeros((_NCH, m), dtype=np.int64)
        # counters per Channel and muscle
        self.received = np.zeros((_NCH, m), dtype=np.int64)
        self.rejected_nonfinite = np.zeros((_NCH, m), dtype=np.int64)
        self.rejected_range = np.zeros((_NCH, m), dtype=np.int64)
        self.rejected_length = np.zeros((_NCH, m), dtype=np.int64)     # a wrong-length array message
        self.rejected_malformed = np.zeros((_NCH, m), dtype=np.int64)  # bytes that do not deserialize
        self.clamped = np.zeros((_NCH, m), dtype=np.int64)
        self.rejected_skewed = np.zeros((_NCH, m), dtype=np.int64)     # stamps from another clock
        self.rejected_mode = np.zeros((_NCH, m), dtype=np.int64)       # the input a muscle's dynamics mode refuses
        # activation dynamics: muscles with first_order take excitation (activation refused), the others
        # activation (excitation refused); None when no muscle has dynamics
        self.dynamic = np.array([p.activation_params().dynamic for p in mp], dtype=bool)
        self.dynamics = (ActivationDynamics([p.activation_params() for p in mp], params.node.rate_hz)
                         if self.dynamic.any() else None)
        # muscles taking EMG (excitation_source emg, first_order): their excitation topic entries are refused
        self.takes_emg = self.dynamic & (params.node.excitation_source.value == "emg")
        self._refused = {Channel.ACTIVATION: self.dynamic, Channel.EXCITATION: ~self.dynamic | self.takes_emg}
        self.messages = np.zeros(_NCH, dtype=np.int64)                 # array messages received
        self.messages_wrong_length = np.zeros(_NCH, dtype=np.int64)
        self.model_faults = np.zeros(m, dtype=np.int64)                # per muscle: non-finite outputs (reset)
        self.missing_joint = np.zeros(m, dtype=np.int64)                # JointStates without the muscle's joint
        # applied values (after hold, delay, extrapolation, x_0(q)) beyond a limit: applied at the
        # limit (NaN: the muscle's previous applied value), counted per Channel and muscle
        self.applied_limited = np.zeros((_NCH, m), dtype=np.int64)
        # joint-space muscles: x_0 from /joint_states (their insertion_displacement entries are ignored)
        self.joints: GroupJoints | None = None
        if any(p.joint for p in mp):
            self.joints = GroupJoints(params, self.displacement_limit)
        # timed array commands (input_delay > 0): one jitter buffer per Channel whose samples are
        # whole arrays (every muscle's value of one message shares its time); a rejected entry
        # repeats that muscle's last accepted value at the sample's time
        delay_ns = int(round(params.node.input_delay_s() * 1e9))
        self.timed: tuple[TimedChannel[NDArray[np.float64]], ...] | None = tuple(
            TimedChannel(params.node.hold_of(c.topic), delay_ns, np.zeros(m)) for c in Channel) if delay_ns else None
        # muscles' own samples (offer_one: the single node, per-muscle topics): one scalar jitter buffer per
        # muscle and input, created on its first sample; _own marks where it is the muscle's source
        self._one: tuple[dict[int, TimedChannel[float]], ...] = tuple({} for _ in Channel)
        self._own = np.zeros((_NCH, m), dtype=bool)
        self.resets = 0
        self.last_problem = ""                                         # text of the last rejected input
        # resets, drive changes and new limits: applied at their time + input_delay, like commands
        self.timeline: Timeline[Any] = Timeline(delay_ns)
        # scratch for the validation and the tick (no per-tick allocation)
        self._ok = np.zeros(m, dtype=bool)
        self._bad = np.zeros(m, dtype=bool)
        self._val = np.zeros(m)
        # applied inputs of the last step, muscle-major (m x 6, each row = the single node's applied_input);
        # its columns are the very arrays the batch step reads
        self.applied = np.zeros((m, len(APPLIED_NAMES)))
        self._cols = tuple(self.applied[:, k] for k in range(len(APPLIED_NAMES)))
        np.copyto(self._cols[3], self.drive)
        self._check = _output_span(batch)
        self._applied3 = self.applied[:, :3]      # the applied P_zew, a, x_0 command (of the last step)
        self._in = np.zeros((3, m))               # this step's, before the bound check
        self._lo, self._hi = np.zeros((3, m)), np.zeros((3, m))
        self._set_bounds()
        self._ok3, self._ok3b = np.zeros((3, m), dtype=bool), np.zeros((3, m), dtype=bool)
        self._held_rows = tuple(self.held[c] for c in range(_NCH))      # views (held is updated in place)

    # -- inputs (the thread that runs the ticks) ---------------------------------------------
    def offer(self, channel: Channel, values: Any, now_ns: int, time_ns: int | None = None) -> Verdict:
        """Validate one array command (length m); accepted entries replace the held ones.

        A wrong length rejects the whole message (counted for every muscle); a NaN/Inf or
        out-of-range entry rejects that entry only; activation is clamped to [0, 1].  With an
        input_delay the command is applied from ``time_ns + input_delay`` on (the tick clock;
        None: from the next tick), interpolated as the channel's hold says.
        """
        c = channel.value
        self.messages[c] += 1
        v = np.asarray(values, dtype=np.float64)
        if v.shape != (self.m,):
            self.messages_wrong_length[c] += 1
            self.received[c] += 1
            self.rejected_length[c] += 1
            self.last_problem = (f"{channel.topic}: {v.size} entries, expected {self.m} "
                                 f"({', '.join(self.names)}); whole message rejected")
            return Verdict.REJECTED_LENGTH
        self.received[c] += 1
        if self._plain(channel, v):
            return self._accept_all(c, v, now_ns, time_ns)
        ok, bad, val = self._ok, self._bad, self._val
        np.isfinite(v, out=ok)
        verdict = Verdict.ACCEPTED
        refused = self._refused.get(channel)
        if refused is not None and refused.any():      # activation for first_order muscles, excitation for none
            self.rejected_mode[c] += refused
            ok &= ~refused
            verdict = Verdict.REJECTED_MODE
            self._problem(channel, v, refused, "refused by the muscle's activation_dynamics (counted, said once)")
        np.logical_not(ok, out=bad)
        if refused is not None:
            bad &= ~refused
        if bad.any():
            self.rejected_nonfinite[c] += bad
            verdict = Verdict.REJECTED_NONFINITE
            self._problem(channel, v, bad, "not finite")
        np.copyto(val, v)
        with np.errstate(invalid="ignore"):
            if channel is Channel.ACTIVATION or channel is Channel.EXCITATION:
                clamp = ok & ((v < 0.0) | (v > 1.0))
                if clamp.any():
                    self.clamped[c] += clamp
                    np.clip(v, 0.0, 1.0, out=val)
                    if verdict is Verdict.ACCEPTED:
                        verdict = Verdict.CLAMPED
                        self._problem(channel, v, clamp, "outside [0, 1], clamped")
            else:
                limit = self.force_limit if channel is Channel.EXTERNAL_FORCE else self.displacement_limit
                out_of_range = ok & (np.abs(v) > limit)
                if out_of_range.any():
                    self.rejected_range[c] += out_of_range
                    ok &= ~out_of_range
                    if verdict is Verdict.ACCEPTED:
                        verdict = Verdict.REJECTED_RANGE
                    self._problem(channel, v, out_of_range, "beyond the limit")
        np.copyto(self.held[c], val, where=ok)
        self.last_rx_ns[c][ok] = now_ns
        self._push(c, ok, time_ns)
        return verdict

    def _plain(self, channel: Channel, v: NDArray[np.float64]) -> bool:
        """Every entry finite and within its bounds, and no muscle refuses the channel: the common
        case, which ``_accept_all`` takes without the per-entry masks (NaN fails every comparison)."""
        refused = self._refused.get(channel)
        if refused is not None and refused.any():
            return False
        if channel is Channel.ACTIVATION or channel is Channel.EXCITATION:
            return bool(v.min() >= 0.0) and bool(v.max() <= 1.0)
        limit = self.force_limit if channel is Channel.EXTERNAL_FORCE else self.displacement_limit
        return bool(np.less_equal(np.abs(v), limit).all())

    def _accept_all(self, c: int, v: NDArray[np.float64], now_ns: int, time_ns: int | None) -> Verdict:
        """``offer`` of a plain command: the same effect as the masked path with every entry accepted."""
        np.copyto(self.held[c], v)
        self.last_rx_ns[c].fill(now_ns)
        self._push(c, None, time_ns)
        return Verdict.ACCEPTED

    def _push(self, c: int, ok: NDArray[np.bool_] | None, time_ns: int | None) -> None:
        """The held row of channel ``c`` into its jitter buffer (entries ``ok``, None: all, were commanded)."""
        if self.timed is None:
            return
        if self._one[c]:                              # commanded by the array again
            if ok is None:
                self._own[c].fill(False)
            else:
                self._own[c][ok] = False
        sample = self.held[c].copy()
        if time_ns is None:
            self.timed[c].push_now(sample)
        else:
            self.timed[c].push(time_ns, sample)

    def offer_one(self, channel: Channel, i: int, value: float, now_ns: int, time_ns: int | None = None) -> Verdict:
        """One value for muscle ``i`` (the single node's inputs, a per-muscle topic), validated as an
        array entry.  With an input_delay it is applied from ``time_ns + input_delay`` on (None: from
        the next tick); a rejected value repeats the muscle's last accepted one at its time."""
        c = channel.value
        self.received[c, i] += 1
        refused = self._refused.get(channel)
        if refused is not None and refused[i]:
            self.rejected_mode[c, i] += 1
            return Verdict.REJECTED_MODE
        if not math.isfinite(value):
            self.rejected_nonfinite[c, i] += 1
            self._hold_one(c, i, time_ns)
            return Verdict.REJECTED_NONFINITE
        verdict = Verdict.ACCEPTED
        if channel is Channel.ACTIVATION or channel is Channel.EXCITATION:
            if value < 0.0 or value > 1.0:
                value = 0.0 if value < 0.0 else 1.0
                self.clamped[c, i] += 1
                verdict = Verdict.CLAMPED
        else:
            limit = self.force_limit[i] if channel is Channel.EXTERNAL_FORCE else self.displacement_limit[i]
            if abs(value) > limit:
                self.rejected_range[c, i] += 1
                self._hold_one(c, i, time_ns)
                return Verdict.REJECTED_RANGE
        self.held[c, i] = value = float(value)
        self.last_rx_ns[c, i] = now_ns
        if self.timed is not None:
            self._push_one(c, i, value, time_ns)
        return verdict

    def _hold_one(self, c: int, i: int, time_ns: int | None) -> None:
        """A rejected timed value: the muscle's last accepted value repeats at its time (as a
        rejected entry of an array command), so a path never runs through what was refused."""
        if time_ns is not None and self.timed is not None:
            self._one_channel(c, i).push(time_ns, float(self.held[c, i]))

    def _push_one(self, c: int, i: int, value: float, time_ns: int | None) -> None:
        """Muscle i's own sample: into its own jitter buffer, which from now on gives the muscle's
        value on this input (until an array command commands it again), so every muscle's commanded
        path is exactly its own samples', whatever the others send and when."""
        ch = self._one_channel(c, i)
        if time_ns is None:
            ch.push_now(value)
        else:
            ch.push(time_ns, value)
        self._own[c, i] = True

    def _one_channel(self, c: int, i: int) -> TimedChannel[float]:
        chans = self._one[c]
        ch = chans.get(i)
        if ch is None:
            assert self.timed is not None
            start = float(self.timed[c].value[i])         # the muscle's value so far: no jump before its first knot
            ch = chans[i] = TimedChannel(self.timed[c].hold, self.timed[c].delay_ns, start)
        return ch

    def offer_series(self, channel: Channel, times_ns: Sequence[int], values: NDArray[np.float64],
                     accepted: NDArray[np.bool_], now_ns: int) -> None:
        """Samples made ahead of the core for the ``accepted`` muscles (values: m x B, the EMG chain's
        excitation, in [0, 1]); each sample time applies to all, the others keep their held value."""
        c = channel.value
        if values.shape[1] == 0 or not accepted.any():
            return
        row = self.held[c]
        if self.timed is not None:
            if self._one[c]:
                self._own[c][accepted] = False
            timed = self.timed[c]
            for j, t in enumerate(times_ns):
                sample = row.copy()
                np.copyto(sample, values[:, j], where=accepted)
                timed.push(int(t), sample)
        np.copyto(row, values[:, -1], where=accepted)
        self.last_rx_ns[c][accepted] = now_ns

    def malformed(self, channel: Channel, i: int | None = None) -> Verdict:
        """Undecodable bytes: an array message (i None, counted for every muscle) or muscle i's."""
        c = channel.value
        if i is None:
            self.messages[c] += 1
            self.received[c] += 1
            self.rejected_malformed[c] += 1
        else:
            self.received[c, i] += 1
            self.rejected_malformed[c, i] += 1
        return Verdict.REJECTED_MALFORMED

    def offer_joint_state(self, names: Sequence[str], positions: Sequence[float], now_ns: int,
                          time_ns: int | None) -> Verdict:
        """One JointState for the joint-space muscles (``time_ns``: its stamp, None = now).

        Counted per muscle under insertion_displacement: a missing joint (``missing_joint``), a
        non-finite angle, an x_0 beyond the displacement limit; a rejected joint keeps its angle."""
        jn = self.joints
        if jn is None:
            raise RuntimeError("offer_joint_state without joint-space muscles")
        c = Channel.INSERTION_DISPLACEMENT.value
        chk, qj = jn.check(names, positions)
        idx = jn.index
        self.received[c, idx] += 1
        self.missing_joint[idx] += chk.missing
        self.rejected_nonfinite[c, idx] += chk.nonfinite
        self.rejected_range[c, idx] += chk.out_of_range
        self.last_rx_ns[c, idx[chk.accepted]] = now_ns
        jn.push(chk, qj, time_ns)
        if chk.joints_ok.all():
            return Verdict.ACCEPTED
        bad = [(jn.joints[j], float(qj[j])) for j in np.flatnonzero(~chk.joints_ok)]
        self.last_problem = (f"{JOINT_STATES}: " + ", ".join(f"{n}={q!r}" for n, q in bad[:5])
                             + " rejected (missing, not finite or x_0 beyond the limit); last good angle held")
        if chk.missing.any():
            return Verdict.REJECTED_MISSING
        return Verdict.REJECTED_NONFINITE if chk.nonfinite.any() else Verdict.REJECTED_RANGE

    def stamp_skewed(self, channel: Channel, i: int) -> Verdict:
        """Muscle i's sample whose stamp is from another clock (rejected before ``offer_one``)."""
        self.received[channel.value, i] += 1
        self.rejected_skewed[channel.value, i] += 1
        return Verdict.REJECTED_SKEWED

    def joint_state_skewed(self) -> Verdict:
        """A JointState whose stamp is from another clock: rejected for every joint-space muscle."""
        jn = self.joints
        if jn is None:
            raise RuntimeError("joint_state_skewed without joint-space muscles")
        c = Channel.INSERTION_DISPLACEMENT.value
        self.received[c, jn.index] += 1
        self.rejected_skewed[c, jn.index] += 1
        return Verdict.REJECTED_SKEWED

    def _problem(self, channel: Channel, v: NDArray[np.float64], mask: NDArray[np.bool_], what: str) -> None:
        idx = np.flatnonzero(mask)
        shown = ", ".join(f"{self.names[i]}={float(v[i])!r}" for i in idx[:5]) + (" ..." if idx.size > 5 else "")
        self.last_problem = f"{channel.topic}: {shown} {what}"

    # -- counters ----------------------------------------------------------------------------
    def rejected(self) -> NDArray[np.int64]:
        """Rejected entries per Channel and muscle (channels x m)."""
        out = (self.rejected_nonfinite + self.rejected_range + self.rejected_length + self.rejected_malformed
               + self.rejected_skewed + self.rejected_mode)
        out[Channel.INSERTION_DISPLACEMENT.value] += self.missing_joint
        return out

    def total_rejected(self) -> int:
        return int(self.rejected().sum())

    def total_clamped(self) -> int:
        return int(self.clamped.sum())

    def stale(self, now_ns: int) -> NDArray[np.bool_]:
        """(3 x m): relevant inputs received once but not refreshed within the muscle's timeout."""
        relevant = np.ones((_NCH, self.m), dtype=bool)
        relevant[Channel.EXTERNAL_FORCE.value] = self.drive == 0
        relevant[Channel.INSERTION_DISPLACEMENT.value] = self.drive == 1
        relevant[Channel.ACTIVATION.value] = ~self.dynamic
        relevant[Channel.EXCITATION.value] = self.dynamic
        limit = (self.stale_timeout_s * 1e9).astype(np.int64)
        return (relevant & (self.last_rx_ns > 0) & (limit > 0)[None, :]
                & (now_ns - self.last_rx_ns > limit[None, :]))

    def timing(self, channel: Channel) -> ChannelTiming | None:
        """The jitter buffer counters of an input, its array buffer's and the muscles' own summed
        (None without an input_delay)."""
        if self.timed is None:
            return None
        parts = [self.timed[channel.value].counters(), *(ch.counters() for ch in self._one[channel.value].values())]
        return ChannelTiming(*(sum(col) for col in zip(*map(astuple, parts), strict=True)))

    def drive_of(self, i: int) -> Drive:
        return Drive.FORCE if self.drive[i] == 0 else Drive.DISPLACEMENT

    # -- events (any thread; applied at time_ns + input_delay, None: at the next tick) -----------
    def request_reset(self, muscles: Sequence[int] | None = None, time_ns: int | None = None) -> None:
        """Return the given muscles (all when None) to rest; inputs are kept."""
        mask = None
        if muscles is not None:
            mask = np.zeros(self.m, dtype=bool)
            mask[list(muscles)] = True
        self.timeline.put(EventKind.RESET, mask, time_ns)

    def request_drive(self, i: int, drive: Drive, time_ns: int | None = None) -> None:
        self.timeline.put(EventKind.DRIVE, (i, drive), time_ns)

    def request_limits(self, i: int, force_limit: float, displacement_limit: float, time_ns: int | None = None) -> None:
        self.timeline.put(EventKind.LIMITS, (i, force_limit, displacement_limit), time_ns)

    def request_params(self, i: int, old: NodeParams, new: NodeParams, time_ns: int | None = None) -> None:
        """Muscle i's run-time settable parameters changed (both nodes' parameter callback): a new
        drive and new limits go on the timeline, the stale timeout (a monitoring threshold) at once."""
        if new.drive is not old.drive:
            self.request_drive(i, new.drive, time_ns)
        if (new.force_limit, new.displacement_limit) != (old.force_limit, old.displacement_limit):
            self.request_limits(i, new.force_limit, new.displacement_limit, time_ns)
        self.stale_timeout_s[i] = new.stale_timeout_s

    def _apply_events(self, tick_ns: int | None) -> None:
        drives = False
        for ev in self.timeline.due(tick_ns):
            if ev.kind is EventKind.RESET:
                self.batch.reset(ev.payload)
                if self.dynamics is not None:
                    self.dynamics.reset(ev.payload)
                self.resets += 1
            elif ev.kind is EventKind.DRIVE:
                i, drv = ev.payload
                self.drive[i] = DRIVE_CODES[drv]
                drives = True
            else:
                i, self.force_limit[i], self.displacement_limit[i] = ev.payload
                self._set_bounds()
        if drives:
            np.equal(self.drive, 0, out=self._is_force)
            np.logical_not(self._is_force, out=self._is_disp)
            np.copyto(self._cols[3], self.drive)

    # -- the tick ------------------------------------------------------------------------------
    def step(self, tick_ns: int | None = None) -> None:
        """One batched model step of every muscle with the held inputs; outputs stay in ``batch``.

        Joint-space muscles take x_0(q) of their joint's angle at ``tick_ns`` (the jitter buffer's
        value at the tick's time; None: the latest accepted angle); their moments and the joint
        torques are in ``joints`` after the step."""
        b = self.batch
        if self.timeline:
            self._apply_events(tick_ns)
        cols = self._cols
        inp = self._in                     # this step's P_zew, a, x_0 command (rows), contiguous
        ext, act, xcmd = inp[0], inp[1], inp[2]
        timed = self.timed
        vals: Sequence[NDArray[np.float64]]
        if timed is not None and tick_ns is not None:
            vals = [t.at(tick_ns) for t in timed]                 # the commanded paths at the tick
            for c, chans in enumerate(self._one):
                if chans:                                         # muscles with samples of their own
                    row = vals[c] = vals[c].copy()
                    own = self._own[c]
                    for i, ch in chans.items():
                        v = ch.at(tick_ns)
                        if own[i]:
                            row[i] = v
        else:
            vals = self._held_rows
        f_in, a_in, x_in = vals[0], vals[1], vals[2]
        # force drive uses P_zew (x_0 command 0); displacement drive the x_0 command (P_zew 0)
        ext.fill(0.0)
        np.copyto(ext, f_in, where=self._is_force)
        np.copyto(act, a_in)
        dyn = self.dynamics
        if dyn is not None:               # first_order muscles: a from their excitation, exactly over the tick
            u_in = vals[Channel.EXCITATION.value]
            np.copyto(act, dyn.step(u_in, passthrough=a_in))
            cols[APPLIED_EXCITATION].fill(0.0)
            np.copyto(cols[APPLIED_EXCITATION], u_in, where=self.dynamic)
        xcmd.fill(0.0)
        np.copyto(xcmd, x_in, where=self._is_disp)
        jn = self.joints
        if jn is not None:
            xcmd[jn.index] = jn.update(tick_ns)
        self._limit_applied()
        b.step(ext, act, xcmd, self.drive)
        # a NaN or Inf anywhere makes the sum non-finite: never publish a non-finite output
        for arr in self._check:
            if not math.isfinite(float(arr.sum())):
                self._fault_reset()
                break
        self._applied3[...] = inp.T
        np.copyto(cols[4], b.steps)
        if jn is not None:
            jn.moments(b.p_kurcz)

    def _limit_applied(self) -> None:
        """Applied values beyond the limits (|P_zew| > force_limit, a outside [0, 1], |x_0| >
        displacement_limit) are applied at the limit, NaN as the muscle's previous applied value
        (still in ``applied``); counted per muscle.  One bound check of the three rows at once."""
        inp, lo, hi, ok, ok2 = self._in, self._lo, self._hi, self._ok3, self._ok3b
        np.greater_equal(inp, lo, out=ok)             # NaN compares False: caught with the rest
        np.less_equal(inp, hi, out=ok2)
        np.logical_and(ok, ok2, out=ok)
        if not ok.all():                               # rare path
            bad = ~ok
            self.applied_limited[:3] += bad
            np.copyto(inp, self._applied3.T, where=np.isnan(inp))
            np.clip(inp, lo, hi, out=inp)

    def _set_bounds(self) -> None:
        """The applied values' bounds per row (P_zew, a, x_0) and muscle, from the current limits."""
        np.negative(self.force_limit, out=self._lo[0])
        self._hi[0] = self.force_limit
        self._lo[1], self._hi[1] = 0.0, 1.0
        np.negative(self.displacement_limit, out=self._lo[2])
        self._hi[2] = self.displacement_limit

    def _fault_reset(self) -> None:
        """Reset exactly the muscles whose outputs are not finite (rare path)."""
        b = self.batch
        starts = np.asarray(b.offsets[:-1])
        pts = np.isfinite(b.surface_x) & np.isfinite(b.surface_v) & np.isfinite(b.surface_f)
        ok = np.logical_and.reduceat(pts, starts) & np.isfinite(b.p_kurcz) & np.isfinite(b.f_origin)
        bad = ~ok
        self.model_faults += bad
        b.reset(bad)

    def rest(self) -> None:
        """Every muscle back to rest at once (model time 0), outside the timeline: before the first
        tick only (after measuring the tick's cost)."""
        self.batch.reset()
        if self.dynamics is not None:
            self.dynamics.reset()
        self.applied[:, 4] = 0.0

    # -- views for the shell ------------------------------------------------------------------
    def out(self, i: int) -> NDArray[np.float64]:
        """Muscle i's outputs in the single Stepper's ``out`` layout (a copy)."""
        return self.batch.out(i)


def _output_span(b: BatchStepper) -> tuple[NDArray[np.float64], ...]:
    """Arrays covering every published output, for the per-tick finiteness check: one view when
    the batch keeps them in one buffer (one sum per tick), else the arrays themselves."""
    arrays = (b.x0, b.v0, b.p_kurcz, b.f_origin, b.surface_x, b.surface_v, b.surface_f)
    base = arrays[0].base
    if isinstance(base, np.ndarray) and base.ndim == 1 and base.dtype == np.float64 and \
            all(a.base is base and a.strides == (8,) for a in arrays):
        starts = [(a.ctypes.data - base.ctypes.data) // 8 for a in arrays]
        lo, hi = min(starts), max(st + a.size for st, a in zip(starts, arrays, strict=False))
        if hi - lo == sum(a.size for a in arrays):            # contiguous, nothing else in between
            return (base[lo:hi],)
    return arrays
