"""TEMPORARY test-only stand-in for muscle_ros.model.batch.BatchStepper (a loop over Steppers).

Used only until the batch branch lands; delete then.  Implements the agreed API.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from muscle_ros.model import Drive, Stepper, make_stepper


class LoopBatch:
    def __init__(self, steppers: Sequence[Stepper]) -> None:
        self._st = list(steppers)
        self.m = len(self._st)
        self.rate_hz = self._st[0].rate_hz
        self.dt = 1.0 / self.rate_hz
        self.n = np.array([s.n for s in self._st])
        self.offsets = np.concatenate([[0], np.cumsum(self.n)])
        self.x0 = np.zeros(self.m)
        self.v0 = np.zeros(self.m)
        self.p_kurcz = np.zeros(self.m)
        self.f_origin = np.zeros(self.m)
        self.surface_x = np.zeros(self.offsets[-1])
        self.surface_v = np.zeros(self.offsets[-1])
        self.surface_f = np.zeros(self.offsets[-1])
        self.steps = np.zeros(self.m, dtype=np.int64)
        self.time = np.zeros(self.m)

    @classmethod
    def build(cls, chains, solvers, rate_hz):
        return cls([make_stepper(c, s, rate_hz) for c, s in zip(chains, solvers)])

    def _copy(self, i):
        s, a, b = self._st[i], self.offsets[i], self.offsets[i + 1]
        self.surface_x[a:b] = s.x
        self.surface_v[a:b] = s.v
        self.surface_f[a:b] = s.element_force
        self.x0[i], self.v0[i] = s.x[0], s.v[0]
        self.p_kurcz[i], self.f_origin[i] = s.p_kurcz, s.f_origin
        self.steps[i], self.time[i] = s.steps, s.time

    def step(self, external_force, activation, insertion_displacement, drive):
        for i, s in enumerate(self._st):
            s.step(float(external_force[i]), float(activation[i]), float(insertion_displacement[i]),
                   Drive.FORCE if drive[i] == 0 else Drive.DISPLACEMENT)
            self._copy(i)

    def reset(self, mask=None):
        for i, s in enumerate(self._st):
            if mask is None or mask[i]:
                s.reset()
                self._copy(i)

    def out(self, i):
        return self._st[i].out.copy()


def install() -> None:
    """Make ``muscle_ros.model.batch`` importable (the stand-in) if the real one is absent."""
    import sys
    import types

    try:
        import muscle_ros.model.batch  # noqa: F401
    except ModuleNotFoundError:
        mod = types.ModuleType("muscle_ros.model.batch")
        mod.BatchStepper = LoopBatch  # type: ignore[attr-defined]
        sys.modules["muscle_ros.model.batch"] = mod


if __name__ == "__main__":
    import sys

    install()
    from muscle_ros.ros.group_node import main

    sys.exit(main(sys.argv[1:]))
