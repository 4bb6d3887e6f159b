"""Lengths of a muscle's parts, per tick: musculotendon, belly, tendon (the ``lengths`` outputs).

The split of the study's geometry over the elements is ``geometry.element_rest_lengths``:
the tendon length L_t = L_mt - L_b shared by the first and last element, the belly
length L_b by the inner elements 1..n-2.  With displacements x_j positive towards the
origin (x_n = 0) the parts' lengths are

    musculotendon  L_mt - x_0
    belly          L_b + (x_{n-1} - x_1)                 (elements 1..n-2)
    tendon         L_t + (x_1 - x_0) - x_{n-1}           (elements 0 and n-1, both ends together)

their lengthening speeds the same combinations of the velocities (> 0 = lengthening), and
the force each part carries (the contract's sign: < 0 = tension):

    musculotendon  P_kurcz, the force at the insertion (contractile_force)
    belly          the mean of the element forces of elements 1..n-2
    tendon         the mean of the element forces of elements 0 and n-1

In a static state all three equal P_kurcz (every element carries it).  A chain without
geometry metadata (a custom chain YAML without ``metadata``) has no lengths: ``has_lengths``
is False and the nodes do not publish ``lengths`` for it (docs/contract.md).

``PartLengths`` computes the parts of m muscles at once from a ``BatchStepper``'s output
arrays (or a single ``Stepper``'s ``out``: the same code with m = 1, so a single node and a
group give the same bits), writing into arrays it owns, muscle-major
(``<muscle>/musculotendon, belly, tendon``).  Pure numpy.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray

from .chain import Chain
from .errors import ConfigError
from .geometry import MuscleGeometry, geometry_of

__all__ = ["PART_NAMES", "PartLengths", "has_lengths", "lengths_geometry", "lengths_series"]

PART_NAMES = ("musculotendon", "belly", "tendon")

Array = NDArray[np.float64]


def lengths_geometry(chain: Chain) -> MuscleGeometry | None:
    """The geometry the lengths of ``chain`` come from; None when it has none.

    A chain with geometry but fewer than 3 points (no belly between two tendon ends) is a
    ConfigError: its metadata promise lengths the chain cannot split."""
    geometry = geometry_of(chain)
    if geometry is not None and chain.n < 3:
        raise ConfigError("metadata", f"geometry given for a chain of {chain.n} points",
                          "at least 3 points (two tendon ends and a belly), or no geometry metadata")
    return geometry


def has_lengths(chain: Chain) -> bool:
    return lengths_geometry(chain) is not None


class PartLengths:
    """The three parts' length, lengthening speed and force of the muscles ``select``.

    ``x``, ``v``, ``f``: displacement, velocity and element force of every point of every
    muscle, concatenated (a BatchStepper's ``surface_x/v/f``; a Stepper's ``out[0:n]`` ...);
    ``p_kurcz``: one per muscle; ``offsets``: where each muscle's points start (m + 1).
    The arrays are read at every ``update()`` (views stay bound)."""

    def __init__(self, chains: Sequence[Chain], offsets: Sequence[int] | NDArray[np.intp], x: Array, v: Array,
                 f: Array, p_kurcz: Array, select: Sequence[int] | None = None) -> None:
        off = np.asarray(offsets, dtype=np.intp)
        if len(off) != len(chains) + 1:
            raise ValueError(f"{len(off)} offsets for {len(chains)} chains")
        memo: dict[int, MuscleGeometry | None] = {}     # per distinct chain (a series repeats one)

        def geometry(c: Chain) -> MuscleGeometry | None:
            if id(c) not in memo:
                memo[id(c)] = lengths_geometry(c)
            return memo[id(c)]

        idx = [i for i in range(len(chains)) if geometry(chains[i]) is not None] if select is None else list(select)
        geoms = [geometry(chains[i]) for i in idx]
        if any(g is None for g in geoms):
            raise ConfigError("metadata", "a selected chain has no geometry", "chains with geometry metadata")
        self.muscles = tuple(idx)                           # the muscles with lengths, in order
        sel = np.asarray(idx, dtype=np.intp)
        self._x, self._v, self._f, self._pk = x, v, f, p_kurcz
        self._sel = sel
        self._i0 = off[sel]                                 # insertion point
        self._i1 = off[sel] + 1                             # first belly point
        self._il = off[sel + 1] - 1                         # last point (joined to the origin)
        # belly element forces f[i1 : il] summed left to right, ((f_1 + f_2) + f_3) + ..., in both paths
        # (numpy's reductions pair differently): column k adds f[i1 + k] where the belly has it, else 0
        nb = off[sel + 1] - off[sel] - 2
        self._n_belly = nb.astype(np.float64)
        self._belly_cols = tuple((np.flatnonzero(k < nb), (self._i1 + k)[k < nb])
                                 for k in range(1, int(nb.max()) if len(nb) else 0))
        self._ends = np.concatenate([self._i0, self._i1, self._il])      # one gather for x, one for v
        self._belly = np.zeros(len(idx))
        self._l_mt = np.array([g.musculotendon_length for g in geoms if g is not None])
        self._l_b = np.array([g.belly_length for g in geoms if g is not None])
        self._l_t = self._l_mt - self._l_b
        k = len(idx)
        self.position = np.zeros(3 * k)
        self.velocity = np.zeros(3 * k)
        self.effort = np.zeros(3 * k)
        self._pos = self.position.reshape(k, 3)
        self._vel = self.velocity.reshape(k, 3)
        self._eff = self.effort.reshape(k, 3)
        # one muscle (a single node): the same operations on Python floats, ~10x cheaper than numpy's
        # calls on 1-element arrays and the same IEEE results
        self._one = None
        if k == 1:
            views = tuple(memoryview(cast(Any, a)).cast("B").cast("d") for a in (x, v, f, p_kurcz))
            self._one = (*views, int(self._i0[0]), int(self._i1[0]), int(self._il[0]), int(sel[0]),
                         float(self._l_mt[0]), float(self._l_b[0]), float(self._l_t[0]), float(self._n_belly[0]))
            self._out_views = tuple(memoryview(cast(Any, a)).cast("B").cast("d")
                                    for a in (self.position, self.velocity, self.effort))

    @property
    def count(self) -> int:
        return len(self.muscles)

    def names(self, muscle_names: Sequence[str] | None = None) -> list[str]:
        """``musculotendon, belly, tendon`` (one muscle, no names) or ``<muscle>/<part>`` muscle-major."""
        if muscle_names is None:
            return list(PART_NAMES)
        return [f"{muscle_names[i]}/{p}" for i in self.muscles for p in PART_NAMES]

    def update(self) -> None:
        """Recompute from the bound arrays (after every step)."""
        if not self.muscles:
            return
        one = self._one
        if one is not None:
            self._update_one(one)
            return
        x, v, f = self._x, self._v, self._f
        i0, i1, il = self._i0, self._i1, self._il
        pos, vel, eff = self._pos, self._vel, self._eff
        k = len(i0)
        xs, vs = x[self._ends], v[self._ends]
        x0, x1, xl = xs[:k], xs[k:2 * k], xs[2 * k:]
        v0, v1, vl = vs[:k], vs[k:2 * k], vs[2 * k:]
        pos[:, 0] = self._l_mt - x0
        pos[:, 1] = self._l_b + (xl - x1)
        pos[:, 2] = self._l_t + (x1 - x0) - xl
        vel[:, 0] = -v0
        vel[:, 1] = vl - v1
        vel[:, 2] = (v1 - v0) - vl
        eff[:, 0] = self._pk[self._sel]
        belly = self._belly
        np.copyto(belly, f[i1])
        for rows, at in self._belly_cols:         # the muscles whose belly has a k-th element
            belly[rows] += f[at]
        eff[:, 1] = belly / self._n_belly
        eff[:, 2] = (f[i0] + f[il]) / 2.0

    def _update_one(self, one: tuple[Any, ...]) -> None:
        x, v, f, pk, i0, i1, il, sel, l_mt, l_b, l_t, nb = one
        pos, vel, eff = self._out_views
        x0, x1, xl = x[i0], x[i1], x[il]
        v0, v1, vl = v[i0], v[i1], v[il]
        pos[0] = l_mt - x0
        pos[1] = l_b + (xl - x1)
        pos[2] = l_t + (x1 - x0) - xl
        vel[0] = -v0
        vel[1] = vl - v1
        vel[2] = (v1 - v0) - vl
        eff[0] = pk[sel]
        belly = f[i1]
        for j in range(i1 + 1, il):
            belly += f[j]
        eff[1] = belly / nb
        eff[2] = (f[i0] + f[il]) / 2.0


def lengths_series(chain: Chain, x: Array, v: Array, f: Array, p_kurcz: Array) -> Array:
    """The parts of one muscle over N samples (x, v, f: N x n; p_kurcz: N): N x 9 =
    [position (3), velocity (3), effort (3)] per sample, by the very ``PartLengths.update`` a node
    runs (so a re-simulation reproduces a recording's bits): one update of N copies of the muscle,
    one per sample (elementwise, so each sample's bits are those of a tick)."""
    n, count = chain.n, len(p_kurcz)
    if count == 0:
        return np.empty((0, 9))

    def flat(a: Array) -> Array:
        return np.ascontiguousarray(a, dtype=np.float64).reshape(-1)

    pl = PartLengths([chain] * count, np.arange(count + 1) * n, flat(x), flat(v), flat(f), flat(p_kurcz))
    pl.update()
    return np.concatenate([pl.position.reshape(count, 3), pl.velocity.reshape(count, 3),
                           pl.effort.reshape(count, 3)], axis=1)
