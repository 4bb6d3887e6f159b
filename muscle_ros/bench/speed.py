"""How fast the machine is right now, as the group's hot path sees it: a probe for bench-report.

On the 2-vCPU test VM the same code and the same command measured 41-84 % of a core at 700
muscles within one hour (docs/performance.md), the load average at most 1.08 where it was
read (0 % steal in the batch vmstat watched):
the machine's speed moves, presumably with what its neighbours on the host do to the shared
caches and memory, and the load average does not show it.  So
every bench-report section records, before and after its runs, the CPU time of one step of the
bench's 700-muscle group (``BatchStepper.step``, best of ``repeats`` blocks of ``steps`` steps):
the operation that reads ~2.6 MB of maps per tick and dominates the tick (a slower memory system
shows here first).  It is a sample, taken in about a second around minutes of runs: on
2026-12-25 it read 88 to 177 µs within ten minutes, and between two consecutive sections
from 155 to 92 µs, so it says how far the machine moved, not a factor to divide the figures by.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

__all__ = ["PROBE_MUSCLES", "SpeedProbe"]

#: the bench group's size the probe steps (bench-node --group's mix, ``group.bench_muscles``)
PROBE_MUSCLES = 700


@dataclass
class SpeedProbe:
    """A ``BatchStepper`` of the bench mix, built once; ``measure()`` times it again."""

    muscles: int = PROBE_MUSCLES
    steps: int = 200
    repeats: int = 5

    def __post_init__(self) -> None:
        from ..model import DRIVE_CODES, BatchStepper, Drive, form, make_stepper
        from .group import bench_muscles

        if self.muscles < 1 or self.steps < 1 or self.repeats < 1:
            raise ValueError(f"muscles, steps, repeats: {self.muscles}, {self.steps}, {self.repeats} (all >= 1)")
        m = self.muscles
        mix = bench_muscles(m)
        chains = {mp["form"]: form(mp["form"]) for mp in mix}
        self._batch = BatchStepper([make_stepper(chains[mp["form"]], mp.get("solver", "des"), 1000.0) for mp in mix])
        self._f = np.full(m, -1.0)
        self._a = np.full(m, 0.5)
        self._x = np.zeros(m)
        self._d = np.array([DRIVE_CODES[Drive(mp.get("drive", "force"))] for mp in mix], dtype=np.int8)

    def measure(self) -> float:
        """µs of CPU (this thread) per step, the best of ``repeats`` blocks; the state is reset first."""
        b = self._batch
        b.reset()
        best = float("inf")
        for _ in range(self.repeats):
            t0 = time.thread_time_ns()
            for _ in range(self.steps):
                b.step(self._f, self._a, self._x, self._d)
            best = min(best, (time.thread_time_ns() - t0) / self.steps / 1e3)
        return best
