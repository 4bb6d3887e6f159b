"""Many muscles advanced by one batched product per step.

Each muscle keeps its single-muscle ``Stepper`` map M (rows nz + 3n + 2, columns
nz + 2; ``lti.Stepper``):  [z_{k+1}; out_{k+1}] = M [z_k; u_k].  The batch stores
the maps of all muscles with the same (rows, columns) as one C-contiguous 3-D
stack and advances each such shape group with ONE ``np.matmul`` of
(k, r, c) @ (k, c, 1): numpy runs that as one BLAS dgemv per matrix inside C,
with exactly the call ``Stepper.step`` makes through ``np.dot``, so every
muscle's outputs are bitwise those of its own Stepper.

Layout choice (measured; the numbers, dated, are in docs/batch_layout.md and
``muscle-ros bench`` shows them again):
  * the per-shape stacked matmul is the fastest product we found and exact by
    construction.  Padded single products, einsum, multiply-reduce, vecdot,
    scipy.sparse CSR were all slower at 100 muscles, a compiled loop (numba
    prototype) only ~15 % faster; column-major maps (dgemv_n) save ~5 % and
    are not bitwise equal to Stepper's dgemv (unless Stepper changes too).
  * the product is bound by reading the maps (~420 kB at 100 mixed muscles, about 530
    doubles per muscle): one plain copy of all maps costs ~0.1-0.15 us per muscle
    on the 2-core test machine, so about 0.1 us per muscle-step is the floor for
    any kernel that reads float64 maps, before the per-step overhead.
  * bitwise equality of a row needs the same matrix in the same call: dropping the
    out rows that repeat state rows (DES x, v; 15 % of the entries) changes
    OpenBLAS's row blocking and the low bits of ~half the rows (measured).
  The 54 forms have 6 shapes (M1/M2/M3 x DES/IDE); custom chains add theirs.

Buffers: two flat buffers B0, B1 ("ping-pong"), one block of r entries per muscle
(group-major, muscle order inside a group).  A step reads [z; u] from the first c
entries of every block of one buffer (a strided (k, c, 1) view per group) and
writes [z'; out] over the whole blocks of the other; the next step reads that
one, so the next state is already in place (no scatter of states).  The input
slots u = [P_zew, a] share their places with out rows 0-1 of the previous
product: the published outputs are gathered before the next step writes its
inputs there.  T: one gather of the written buffer per step, [x0 v0 p_kurcz
f_origin | surface x | surface v | surface f]; the public arrays are views of T.
Drives: both drives' stacks are kept; the active stack is re-selected with one
masked ``copyto`` per group only when a muscle's drive changes (compare the
drive codes' bytes each step, ~0.2 us).  Displacement drive as in Stepper:
v0 := (x_cmd - x0)·rate before the product, x0 := x_cmd (state and published
x0) after it, P_zew := 0 (written every step: 0 for displaced muscles).
Offline (``run``): the same operations per step for (S, m) inputs, the gather writing
straight into row k of a preallocated history, so a recorded run costs what the node's
step costs (docs/performance.md).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from numpy.typing import NDArray

from .chain import Chain
from .errors import ConfigError
from .lti import Stepper
from .types import Drive, Solver

__all__ = ["BatchStepper", "DRIVE_CODES"]

Array = NDArray[np.float64]
Index = NDArray[np.intp]

#: drive code per muscle in ``BatchStepper.step``'s ``drive`` array
DRIVE_CODES: dict[Drive, int] = {Drive.FORCE: 0, Drive.DISPLACEMENT: 1}


def _ranges(starts: Index, lengths: Index) -> Index:
    """Concatenation of arange(s, s + l) for every (s, l), vectorised."""
    total = int(lengths.sum())
    if total == 0:
        return np.zeros(0, dtype=np.intp)
    offs = np.repeat(starts - np.concatenate([[0], np.cumsum(lengths)[:-1]]), lengths)
    return (np.arange(total) + offs).astype(np.intp)


class BatchStepper:
    """m muscles of mixed forms/sizes/solvers/drives advanced by one batched product per step."""

    def __init__(self, steppers: Sequence[Stepper]) -> None:
        steppers = tuple(steppers)
        if not steppers:
            raise ConfigError("steppers", "empty", "at least one muscle")
        rate = steppers[0].rate_hz
        for i, s in enumerate(steppers):
            if s.rate_hz != rate:
                raise ConfigError(f"steppers[{i}].rate_hz", f"{s.rate_hz:g} Hz, the first is {rate:g} Hz",
                                  "one rate for every muscle of a batch")
        self.steppers = steppers
        self.m = m = len(steppers)
        self.rate_hz = float(rate)
        self.dt = 1.0 / self.rate_hz
        self.n = np.array([s.n for s in steppers], dtype=np.intp)
        self.nz = np.array([s.nz for s in steppers], dtype=np.intp)
        self.solvers = tuple(s.solver for s in steppers)
        self.offsets = np.concatenate([[0], np.cumsum(self.n)]).astype(np.intp)
        rows, cols = self.nz + 3 * self.n + 2, self.nz + 2

        # shape groups, in order of first appearance; muscle order inside a group
        keys: dict[tuple[int, int], list[int]] = {}
        for i in range(m):
            keys.setdefault((int(rows[i]), int(cols[i])), []).append(i)
        # one block of r entries per muscle (group-major, muscle order inside a group) in each of
        # two buffers; a step reads [z; u] from the first c entries of every block of one buffer
        # and writes [z'; out] over the whole block of the other (the parity flips every step)
        base = np.zeros(m, dtype=np.intp)
        size = 0
        for (r, _c), members in keys.items():
            for i in members:
                base[i] = size
                size += r
        self._buf = (np.zeros(size), np.zeros(size))
        self._p = 0                                               # buffer holding [z; u] of the next step
        self._groups: tuple[list[tuple[Array, Array, Array]], ...] = ([], [])   # per parity: (maps, X, R)
        self._stacks: list[tuple[Index, Array, Array]] = []       # (members, force maps, displacement maps)
        for (r, c), members in keys.items():
            k, b0 = len(members), int(base[members[0]])
            mf = np.ascontiguousarray(np.stack([steppers[i]._maps[Drive.FORCE] for i in members]))
            md = np.ascontiguousarray(np.stack([steppers[i]._maps[Drive.DISPLACEMENT] for i in members]))
            active = mf.copy()
            views = [(np.lib.stride_tricks.as_strided(buf[b0:b0 + k * r], (k, c, 1), (8 * r, 8, 8)),
                      buf[b0:b0 + k * r].reshape(k, r, 1)) for buf in self._buf]
            self._groups[0].append((active, views[0][0], views[1][1]))
            self._groups[1].append((active, views[1][0], views[0][1]))
            self._stacks.append((np.asarray(members, dtype=np.intp), mf, md))

        ix0 = np.array([s._ix0 for s in steppers], dtype=np.intp)
        iv0 = np.array([s._iv0 for s in steppers], dtype=np.intp)
        self._i_f = base + self.nz                   # P_zew slot; also published x0 (out row 0) after a step
        self._i_a = self._i_f + 1                    # activation slot
        self._i_x0 = base + ix0                      # x0 state
        self._i_v0 = base + iv0                      # v0 state
        self._base = base
        # array operands: a Python scalar costs a ufunc call ~0.4 us more (numpy 2 scalar promotion)
        self._one = np.ones((), dtype=np.int64)
        self._rate = np.array(self.rate_hz)

        # gather of the written buffer -> T = [x0 v0 p_kurcz f_origin | surface x | surface v | surface f]
        out0 = base + self.nz                         # out vector start in a block
        n, off = self.n, self.offsets
        pts = _ranges(out0, n)                        # x_j rows of every muscle, muscle-major
        gather = np.concatenate([out0, out0 + n, out0 + 3 * n, out0 + 3 * n + 1,
                                 pts, pts + np.repeat(n, n), pts + np.repeat(2 * n, n)])
        self._gather = gather.astype(np.intp)
        total = int(off[-1])
        self._t = np.zeros(len(gather))
        t = self._t
        self.outputs = t             # all published outputs: x0, v0, p_kurcz, f_origin, surface x, v, f
        self.x0, self.v0 = t[:m], t[m:2 * m]
        self.p_kurcz, self.f_origin = t[2 * m:3 * m], t[3 * m:4 * m]
        s0 = 4 * m
        self.surface_x = t[s0:s0 + total]
        self.surface_v = t[s0 + total:s0 + 2 * total]
        self.surface_f = t[s0 + 2 * total:s0 + 3 * total]
        self.steps = np.zeros(m, dtype=np.int64)
        # owners of every buffer / T entry, for masked resets
        self._owner = self._owners(base, rows, size)
        self._t_owner = np.concatenate([np.tile(np.arange(m), 4), np.tile(np.repeat(np.arange(m), n), 3)])
        self._pattern = b""
        self._set_pattern(np.zeros(m, dtype=np.int8))

    @staticmethod
    def _owners(base: Index, length: Index, size: int) -> Index:
        owner = np.empty(size, dtype=np.intp)
        owner[_ranges(base, length)] = np.repeat(np.arange(len(base)), length)
        return owner

    @classmethod
    def build(cls, chains: Sequence[Chain], solvers: Sequence["Solver | str"], rate_hz: float) -> "BatchStepper":
        """Steppers of ``chains`` with ``solvers`` (one each) at ``rate_hz``, batched."""
        from . import make_stepper

        if len(chains) != len(solvers):
            raise ConfigError("solvers", f"{len(solvers)} solvers for {len(chains)} chains", "one solver per chain")
        return cls([make_stepper(c, s, rate_hz) for c, s in zip(chains, solvers, strict=True)])

    # -- drives ----------------------------------------------------------------
    def _set_pattern(self, drive: NDArray[np.int8]) -> None:
        """Select each muscle's drive map and cache the index sets of this drive pattern."""
        if drive.shape != (self.m,):
            raise ConfigError("drive", f"shape {drive.shape}", f"one code per muscle, shape ({self.m},)")
        bad = np.flatnonzero((drive != 0) & (drive != 1))
        if bad.size:
            raise ConfigError(f"drive[{int(bad[0])}]", f"code {int(drive[bad[0]])}", "0 (force), 1 (displacement)")
        disp = drive == 1
        for (members, mf, md), (active, _xv, _rv) in zip(self._stacks, self._groups[0], strict=True):
            sel = disp[members][:, None, None]
            np.copyto(active, md, where=sel)
            np.copyto(active, mf, where=~sel)
        disp_idx = np.flatnonzero(disp)
        self._all_force = disp_idx.size == 0
        self._disp_idx = disp_idx
        self._if_disp = self._i_f[disp_idx]          # Stepper: P_zew := 0 in displacement drive
        self._ix0_disp, self._iv0_disp = self._i_x0[disp_idx], self._i_v0[disp_idx]
        # after the product: x0 state and published x0 := x_cmd
        self._x0_dst = np.concatenate([self._i_x0[disp_idx], self._i_f[disp_idx]])
        self._x0_src = np.concatenate([disp_idx, disp_idx])
        self._pattern = drive.astype(np.int8).tobytes()

    # -- stepping --------------------------------------------------------------
    def step(self, external_force: Array, activation: Array, insertion_displacement: Array,
             drive: NDArray[np.int8]) -> None:
        """One exact step of every muscle; inputs are arrays of shape (m,), drive codes 0/1."""
        m = self.m
        f = np.asarray(external_force, dtype=np.float64)
        a = np.asarray(activation, dtype=np.float64)
        xc = np.asarray(insertion_displacement, dtype=np.float64)
        if f.shape != (m,) or a.shape != (m,) or xc.shape != (m,):
            raise ConfigError("inputs", f"shapes {f.shape}, {a.shape}, {xc.shape}", f"arrays of shape ({m},)")
        d = np.asarray(drive)
        if d.dtype != np.int8:
            d = d.astype(np.int8)
        if d.tobytes() != self._pattern:
            self._set_pattern(d)
        # fancy setitem, and take without bounds mode: np.put / take(mode="raise")
        # buffer and check every element (measured 3-5x slower at 100 muscles)
        p = self._p
        x, r = self._buf[p], self._buf[1 - p]
        x[self._i_f] = f
        if not self._all_force:
            x[self._if_disp] = 0.0
            v = np.subtract(xc[self._disp_idx], x[self._ix0_disp])
            np.multiply(v, self._rate, v)
            x[self._iv0_disp] = v
        x[self._i_a] = a
        matmul = np.matmul
        for maps, xv, rv in self._groups[p]:
            matmul(maps, xv, out=rv)
        if not self._all_force:
            r[self._x0_dst] = xc[self._x0_src]
        # the method, not np.take (its Python wrapper costs ~1.5 us); indices in range by construction
        r.take(self._gather, None, self._t, "wrap")
        self._p = 1 - p
        np.add(self.steps, self._one, self.steps)

    def run(self, external_force: Array, activation: Array, insertion_displacement: Array,
            drive: NDArray[np.int8], reset: NDArray[np.bool_] | None = None, out: Array | None = None) -> Array:
        """``step`` once per row of (S, m) inputs (rows broadcast), the outputs of step k in ``out[k]``.

        Bitwise the same as S calls of ``step`` each followed by a copy of ``outputs``
        (and ``reset()`` before step k where ``reset[k]``), without that per-step copy:
        the gather of every step writes straight into its history row, the inputs are
        checked once for the whole run, the drive pattern is compared only where a row
        differs from the one before, and displaced muscles' P_zew := 0 is folded into
        the force input.  ``out``: (S, outputs.size) float64, C-contiguous (a new array
        if None); returned.  ``outputs`` and ``steps`` end as after the last ``step``.
        """
        m = self.m
        xc = np.asarray(insertion_displacement, dtype=np.float64)
        try:
            if xc.ndim != 2:
                raise ValueError
            steps = xc.shape[0]
            xc = np.broadcast_to(xc, (steps, m))
            f = np.broadcast_to(np.asarray(external_force, dtype=np.float64), (steps, m))
            a = np.broadcast_to(np.asarray(activation, dtype=np.float64), (steps, m))
            d = np.broadcast_to(np.asarray(drive).astype(np.int8, copy=False), (steps, m))
        except ValueError:
            raise ConfigError("inputs", "shapes " + ", ".join(str(np.shape(v)) for v in (
                external_force, activation, insertion_displacement, drive)),
                f"(S, {m}) arrays (rows broadcast to {m} muscles)") from None
        rs = np.zeros(steps, dtype=bool) if reset is None else np.asarray(reset, dtype=bool)
        if rs.shape != (steps,):
            raise ConfigError("reset", f"shape {rs.shape}", f"one flag per step, shape ({steps},)")
        size = self._t.size
        if out is None:
            out = np.empty((steps, size))
        elif out.shape != (steps, size) or out.dtype != np.float64 or not out.flags.c_contiguous:
            raise ConfigError("out", f"{out.dtype} array of shape {out.shape}",
                              f"a C-contiguous float64 array of shape ({steps}, {size})")
        if steps == 0:
            return out
        bad = np.flatnonzero((d != 0) & (d != 1))
        if bad.size:
            k, i = divmod(int(bad[0]), m)
            raise ConfigError(f"drive[{k}, {i}]", f"code {int(d[k, i])}", "0 (force), 1 (displacement)")
        # P_zew := 0 in displacement drive, written with the force (one fancy setitem per step)
        fa = np.concatenate([np.where(d == 1, 0.0, f), a], axis=1)
        i_fa = np.concatenate([self._i_f, self._i_a])
        change = np.ones(steps, dtype=bool)
        change[1:] = np.any(d[1:] != d[:-1], axis=1)
        change[0] = d[0].tobytes() != self._pattern
        matmul, gather, rate = np.matmul, self._gather, self._rate
        last_reset = -1
        for k in range(steps):
            if rs[k]:
                self.reset()
                last_reset = k
            if change[k]:
                self._set_pattern(np.ascontiguousarray(d[k]))
            p = self._p
            x, r = self._buf[p], self._buf[1 - p]
            x[i_fa] = fa[k]
            if not self._all_force:
                xk = xc[k]
                v = np.subtract(xk[self._disp_idx], x[self._ix0_disp])
                np.multiply(v, rate, v)
                x[self._iv0_disp] = v
            for maps, xv, rv in self._groups[p]:
                matmul(maps, xv, out=rv)
            if not self._all_force:
                r[self._x0_dst] = xk[self._x0_src]
            r.take(gather, None, out[k], "wrap")
            self._p = 1 - p
        self._t[:] = out[-1]
        self.steps += steps - max(last_reset, 0)          # reset() zeroed the count before step last_reset
        return out

    @property
    def time(self) -> Array:
        """Model time of every muscle [s], steps · dt as in Stepper (a new array)."""
        return np.multiply(self.steps, self.dt)

    def reset(self, mask: NDArray[np.bool_] | None = None) -> None:
        """Back to rest (zero state and outputs, time 0) for the muscles in ``mask`` (all if None)."""
        if mask is None:
            for arr in (*self._buf, self._t):
                arr[:] = 0.0
            self.steps[:] = 0
            return
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != (self.m,):
            raise ConfigError("mask", f"shape {mask.shape}", f"one flag per muscle, shape ({self.m},)")
        sel = mask[self._owner]
        for buf in self._buf:
            buf[sel] = 0.0
        self._t[mask[self._t_owner]] = 0.0
        self.steps[mask] = 0

    # -- per-muscle access -----------------------------------------------------
    def _check(self, i: int) -> int:
        if isinstance(i, bool) or not isinstance(i, (int, np.integer)) or not 0 <= i < self.m:
            raise ConfigError("muscle", f"index {i!r}", f"0..{self.m - 1}")
        return int(i)

    def out(self, i: int) -> Array:
        """Muscle i's output vector in ``Stepper.out`` layout (3n + 2), a copy."""
        i = self._check(i)
        start = int(self._base[i] + self.nz[i])
        return self._buf[self._p][start:start + 3 * int(self.n[i]) + 2].copy()

    def state(self, i: int) -> Array:
        """Muscle i's state vector (as ``Stepper.state``), a copy."""
        i = self._check(i)
        start = int(self._base[i])
        return self._buf[self._p][start:start + int(self.nz[i])].copy()

    def set_state(self, i: int, z: Array) -> None:
        i = self._check(i)
        z = np.asarray(z, dtype=np.float64)
        if z.shape != (int(self.nz[i]),):
            raise ConfigError("state", f"shape {z.shape}", f"shape ({int(self.nz[i])},) for muscle {i}")
        start = int(self._base[i])
        self._buf[self._p][start:start + int(self.nz[i])] = z
