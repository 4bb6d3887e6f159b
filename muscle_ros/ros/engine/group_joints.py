"""Joint space in the group node: /joint_states -> x_0(q) of every joint-space muscle at once,
and their moments and joint torques.  Pure (numpy, no rclpy).

The mapping is ``model.joints`` (OpenSim's convention r = −∂L/∂q, x_0 = ∫_{joint_ref}^{q} r,
τ = r(q)·F_t, F_t = −P_kurcz), evaluated for the k joint-space muscles as arrays: the
polynomial coefficients are a (degree × k) matrix (shorter polynomials padded with zeros)
and each step is a loop over the degree, never over muscles, with the scalar code's
operation order (so the values are the single node's to the last bit).

Timing: one ``TimedChannel`` per joint (not per muscle): a JointState's header stamp is the
sample's time, applied at stamp + the group's ``input_delay`` with ``hold_insertion_displacement``
(FOH by default) — the single node's machinery; a zero stamp means "now" (in force from the
next tick).  Validation is per message: a joint missing from the message, a non-finite angle,
or an angle whose x_0 exceeds a muscle's displacement_limit is rejected for that joint (counted
per muscle: the muscle whose check failed), and the joint keeps its last good angle.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from ...model.joints import JointMuscle
from .group_params import GroupParams
from .timed import ChannelTiming, TimedChannel

__all__ = ["AngleCheck", "GroupJoints"]


class AngleCheck:
    """Per-muscle masks (length k) of one JointState: missing, not finite, out of range, accepted."""

    __slots__ = ("accepted", "joints_ok", "missing", "nonfinite", "out_of_range")

    def __init__(self, missing: NDArray[np.bool_], nonfinite: NDArray[np.bool_], out_of_range: NDArray[np.bool_],
                 accepted: NDArray[np.bool_], joints_ok: NDArray[np.bool_]) -> None:
        self.missing = missing
        self.nonfinite = nonfinite
        self.out_of_range = out_of_range
        self.accepted = accepted          # muscles whose joint took the new angle
        self.joints_ok = joints_ok        # per joint


class GroupJoints:
    """The k joint-space muscles of a group (indices ``index`` into the group's muscles)."""

    def __init__(self, params: GroupParams, displacement_limit: NDArray[np.float64]) -> None:
        specs: list[tuple[int, JointMuscle]] = []
        for i, s in enumerate(params.muscles):
            jm = s.params.joint_muscle()
            if jm is not None:
                specs.append((i, jm))
        if not specs:
            raise ValueError("a group without joint-space muscles has no GroupJoints")
        self.index = np.array([i for i, _ in specs], dtype=np.intp)
        self.k = k = len(specs)
        self.muscles = tuple(params.names[i] for i, _ in specs)
        joints: list[str] = []
        for _, jm in specs:
            if jm.joint not in joints:
                joints.append(jm.joint)
        self.joints = tuple(joints)
        self.nj = nj = len(joints)
        self.joint_of = np.array([joints.index(jm.joint) for _, jm in specs], dtype=np.intp)
        degree = max(len(jm.moment_arm.coefficients) for _, jm in specs)
        self.coeffs = np.zeros((degree, k))               # r = Σ_i coeffs[i] q^i
        for col, (_, jm) in enumerate(specs):
            c = jm.moment_arm.coefficients
            self.coeffs[: len(c), col] = c
        self._cint = self.coeffs / np.arange(1, degree + 1)[:, None]     # c_i / (i + 1), as the scalar code
        self.ref = np.array([jm.joint_ref for _, jm in specs])
        self._limits = displacement_limit               # the group's, updated in place by a limits event
        # S[j, col] = 1 when muscle col spans joint j: torque = S @ tau
        self._sum = np.zeros((nj, k))
        self._sum[self.joint_of, np.arange(k)] = 1.0
        node = params.node
        delay_ns = round(node.input_delay_s() * 1e9)
        self.timed = tuple(TimedChannel(node.hold_insertion_displacement, delay_ns, 0.0) for _ in joints)
        # per tick values (written in place)
        self.q_joint = np.zeros(nj)           # angle per joint the last tick used [rad]
        self.torque = np.zeros(nj)            # Σ τ per joint [N·m]
        self.q = np.zeros(k)                  # angle per joint-space muscle [rad]
        self.x0 = np.zeros(k)                 # x_0(q) per joint-space muscle [m]
        self.r = np.zeros(k)                  # r(q) [m]
        self.tau = np.zeros(k)                # τ = r(q)·F_t [N·m]
        self._s = np.zeros(k)
        self._acc = np.zeros(k)
        self._pow = np.zeros(k)
        self._tmp = np.zeros(k)
        self._names: list[str] | None = None   # the last JointState name list and the joints' places in it
        self._where = np.full(nj, -1, dtype=np.intp)

    # -- the polynomial, vectorised over muscles ------------------------------------------
    def x0_of(self, q: NDArray[np.float64], out: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
        """x_0 = (q − q_ref)·Σ_i c_i/(i+1)·Σ_{j≤i} q^j q_ref^{i−j} for every muscle (``MomentArm.x0``)."""
        if out is None:
            out = np.empty(self.k)
            s, acc, pw, tmp = np.zeros(self.k), np.zeros(self.k), np.ones(self.k), np.empty(self.k)
        else:
            s, acc, pw, tmp = self._s, self._acc, self._pow, self._tmp
            s.fill(0.0)
            acc.fill(0.0)
            pw.fill(1.0)
        for c in self._cint:
            np.multiply(q, s, out=s)
            np.add(s, pw, out=s)
            np.multiply(pw, self.ref, out=pw)
            np.multiply(c, s, out=tmp)
            np.add(acc, tmp, out=acc)
        np.subtract(q, self.ref, out=out)
        np.multiply(out, acc, out=out)
        return out

    def r_of(self, q: NDArray[np.float64], out: NDArray[np.float64]) -> NDArray[np.float64]:
        """r(q) by Horner for every muscle (``MomentArm.r``)."""
        out.fill(0.0)
        for c in self.coeffs[::-1]:
            np.multiply(out, q, out=out)
            np.add(out, c, out=out)
        return out

    # -- inputs (the thread that runs the ticks) ---------------------------------------------
    def check(self, names: Sequence[str], positions: Sequence[float]) -> tuple[AngleCheck, NDArray[np.float64]]:
        """Validate one JointState against every joint; returns the masks and the angle per joint."""
        if self._names is None or list(names) != self._names:
            self._names = list(names)
            place = {n: i for i, n in enumerate(self._names)}
            self._where = np.array([place.get(j, -1) for j in self.joints], dtype=np.intp)
        pos = np.asarray(positions, dtype=np.float64)
        where = self._where
        present_j = (where >= 0) & (where < pos.size)
        qj = np.full(self.nj, np.nan)
        qj[present_j] = pos[where[present_j]]
        qm = qj[self.joint_of]
        missing = ~present_j[self.joint_of]
        finite = np.isfinite(qm)
        nonfinite = ~missing & ~finite
        with np.errstate(invalid="ignore"):
            x0 = self.x0_of(np.where(finite, qm, 0.0))
            out_of_range = finite & ~(np.abs(x0) <= self._limits[self.index])
        bad = missing | nonfinite | out_of_range
        joints_ok = ~(self._sum @ bad.astype(np.float64) > 0.0)
        return AngleCheck(missing, nonfinite, out_of_range, joints_ok[self.joint_of], joints_ok), qj

    def push(self, check: AngleCheck, qj: NDArray[np.float64], time_ns: int | None) -> None:
        """The accepted joints' angles into their jitter buffers (``time_ns`` None: now)."""
        for j in np.flatnonzero(check.joints_ok):          # per joint of the message, not per muscle
            if time_ns is None:
                self.timed[j].push_now(float(qj[j]))
            else:
                self.timed[j].push(time_ns, float(qj[j]))

    # -- the tick -------------------------------------------------------------------------------
    def update(self, tick_ns: int | None) -> NDArray[np.float64]:
        """The angles at ``tick_ns`` (None: the latest accepted) -> x_0 of every joint-space muscle."""
        qj = self.q_joint
        for j, tc in enumerate(self.timed):
            qj[j] = tc.value if tick_ns is None else tc.at(tick_ns)
        np.take(qj, self.joint_of, out=self.q)
        return self.x0_of(self.q, self.x0)

    def moments(self, p_kurcz: NDArray[np.float64]) -> None:
        """τ_i = r_i(q)·F_t,i (F_t = −P_kurcz) and Σ τ per joint, from the group's P_kurcz (length m)."""
        self.r_of(self.q, self.r)
        np.take(p_kurcz, self.index, out=self._tmp)
        np.negative(self._tmp, out=self._tmp)
        np.multiply(self.r, self._tmp, out=self.tau)
        np.dot(self._sum, self.tau, out=self.torque)

    # -- counters --------------------------------------------------------------------------------
    def late(self) -> int:
        return sum(t.late for t in self.timed)

    def timing(self) -> tuple[ChannelTiming, ...]:
        return tuple(t.counters() for t in self.timed)

