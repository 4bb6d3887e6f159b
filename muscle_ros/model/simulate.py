"""Run a chain through a scenario with one solver; the result and its files."""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from typing import Any, Sequence

from .batch import DRIVE_CODES, BatchStepper
from .chain import Chain
from .errors import ConfigError
from .lti import Stepper
from .scenario import Scenario, ScenarioSamples
from .types import Drive, Solver

__all__ = ["SimulationResult", "simulate", "simulate_many", "run_samples", "run_batch_samples", "PhaseValue"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class PhaseValue:
    """A phase's output at its last sample (its static state)."""

    phase: str
    drive: Drive
    quantity: str          # "x0" [m] in force drive, "p_kurcz" [N] in displacement drive
    value: float
    index: int             # sample index in the result


@dataclass(frozen=True)
class SimulationResult:
    """Samples at t = 0, h, 2h, ...; row 0 is the initial rest state.

    Input columns of row k > 0 are the inputs of the step that ended there.
    """

    chain: str
    solver: Solver
    rate_hz: float
    t: Array                     # (S,)
    x: Array                     # (S, n) [m]
    v: Array                     # (S, n) [m/s]
    element_force: Array         # (S, n) [N]
    p_kurcz: Array               # (S,) [N]
    f_origin: Array              # (S,) [N]
    external_force: Array        # (S,) [N]
    activation: Array            # (S,)
    insertion_displacement: Array  # (S,) commanded x_0 [m] (displacement drive)
    drive: tuple[Drive, ...]     # (S,)
    phase: NDArray[np.int64]     # (S,), row 0 belongs to the first phase
    phase_names: tuple[str, ...]
    reset: NDArray[np.bool_] | None = None   # (S,): row k > 0's step started from rest (the scenario's resets)
    excitation: Array | None = None  # (S,) with activation dynamics: the u each step used (activation = its a)

    def phase_values(self) -> list[PhaseValue]:
        out = []
        for i, name in enumerate(self.phase_names):
            idx = int(np.flatnonzero(self.phase == i)[-1])
            drive = self.drive[idx]
            if drive is Drive.FORCE:
                out.append(PhaseValue(name, drive, "x0", float(self.x[idx, 0]), idx))
            else:
                out.append(PhaseValue(name, drive, "p_kurcz", float(self.p_kurcz[idx]), idx))
        return out

    def columns(self) -> dict[str, Array]:
        cols: dict[str, Array] = {"t": self.t}
        n = self.x.shape[1]
        for j in range(n):
            cols[f"x{j}"] = self.x[:, j]
        for j in range(n):
            cols[f"v{j}"] = self.v[:, j]
        for j in range(n):
            cols[f"element_force{j}"] = self.element_force[:, j]
        cols.update(p_kurcz=self.p_kurcz, f_origin=self.f_origin, external_force=self.external_force,
                    activation=self.activation, insertion_displacement=self.insertion_displacement,
                    drive=np.array([d is Drive.DISPLACEMENT for d in self.drive], dtype=float),
                    phase=self.phase.astype(float))
        if self.reset is not None:
            cols["reset"] = self.reset.astype(float)
        if self.excitation is not None:
            cols["excitation"] = self.excitation
        return cols

    def save(self, path: str | Path) -> Path:
        """``.csv`` (header row, SI units) or ``.npz`` (named arrays)."""
        path = Path(path)
        cols = self.columns()
        if path.suffix == ".npz":
            arrays: dict[str, Any] = {**cols, "phase_names": np.array(self.phase_names),   # not allow_pickle
                                      "chain": np.array(self.chain), "solver": np.array(self.solver.value)}
            np.savez_compressed(path, **arrays)
        elif path.suffix == ".csv":
            data = np.column_stack(list(cols.values()))
            np.savetxt(path, data, delimiter=",", header=",".join(cols), comments="", fmt="%.17g")
        else:
            raise ConfigError("out", f"unknown file type {path.suffix!r}", ".csv, .npz")
        return path


def run_samples(stepper: Stepper, samples_drive: tuple[Drive, ...], external_force: Array,
                activation: Array, insertion_displacement: Array,
                reset: NDArray[np.bool_] | None = None) -> dict[str, Array]:
    """Step ``stepper`` once per input row; returns the stacked outputs (with a row 0 at rest)."""
    steps = len(samples_drive)
    n = stepper.n
    out = np.zeros((steps + 1, 3 * n + 2))          # row 0: rest
    step = stepper.step
    for k in range(steps):
        if reset is not None and reset[k]:
            stepper.reset()
        out[k + 1] = step(external_force[k], activation[k], insertion_displacement[k], samples_drive[k])
    return {"x": out[:, :n], "v": out[:, n:2 * n], "element_force": out[:, 2 * n:3 * n],
            "p_kurcz": out[:, 3 * n], "f_origin": out[:, 3 * n + 1]}


def simulate(chain: Chain, scenario: Scenario, solver: Solver | str = Solver.DES,
             rate_hz: float = 1000.0, stepper: Stepper | None = None, *, activation_dynamics: Any = None,
             excitation: Any = None, emg: Any = None) -> SimulationResult:
    """Simulate ``chain`` through ``scenario`` with the exact fixed-step stepper.

    With ``activation_dynamics`` (a ``signals.ActivationParams`` of kind first_order) the muscle's
    activation comes from an excitation through the node's activation dynamics: ``excitation``
    (one u per step), or ``emg`` (a ``signals.offline.EmgProfile``: raw EMG through the node's
    envelope, zero-order held at the steps after its delay), or else the scenario's activation
    column read as the excitation.  The result's ``activation`` is then the a each step used and
    ``excitation`` the u (see signals/offline.py)."""
    from . import make_stepper

    solver = Solver.parse(solver)
    st = stepper or make_stepper(chain, solver, rate_hz)
    st.reset()
    smp = scenario.sample(rate_hz)
    u = None
    if activation_dynamics is not None or excitation is not None or emg is not None:
        u, act = _through_dynamics(smp, rate_hz, activation_dynamics, excitation, emg)
        smp = replace(smp, activation=act)
    res = run_samples(st, smp.drive, smp.external_force, smp.activation, smp.insertion_displacement, smp.reset)
    out = _result(chain.name, solver, rate_hz, smp, res)
    return out if u is None else replace(out, excitation=np.concatenate([[0.0], u]))


def _through_dynamics(smp: ScenarioSamples, rate_hz: float, params: Any, excitation: Any,
                      emg: Any) -> tuple[Array, Array]:
    """(u per step, a per step) of ``simulate``'s activation dynamics."""
    from ..signals.activation import ActivationParams
    from ..signals.offline import activation_per_step, excitation_per_step

    if not isinstance(params, ActivationParams) or not params.dynamic:
        raise ConfigError("activation_dynamics", f"{params!r}",
                          "signals.ActivationParams(ActivationKind.FIRST_ORDER, ...) with excitation or emg")
    if excitation is not None and emg is not None:
        raise ConfigError("excitation", "both excitation and emg given", "one source of excitation")
    if emg is not None:
        u = excitation_per_step(emg, smp.steps, rate_hz)
    elif excitation is not None:
        u = np.asarray(excitation, dtype=np.float64)
        if u.shape != (smp.steps,) or not np.all(np.isfinite(u)):
            raise ConfigError("excitation", f"shape {u.shape}", f"{smp.steps} finite values, one per step")
        u = np.clip(u, 0.0, 1.0)
    else:
        u = np.asarray(smp.activation, dtype=np.float64)
    return u, activation_per_step(params, rate_hz, u, smp.reset)


def _result(name: str, solver: Solver, rate_hz: float, smp: ScenarioSamples, res: dict[str, Array],
            shared: dict[str, Any] | None = None) -> SimulationResult:
    """A result from stacked outputs; ``shared`` holds the input columns common to a batch's results."""
    if shared is None:
        def pad(a: Array) -> Array:
            return np.concatenate([[0.0], a])

        shared = {"t": np.arange(smp.steps + 1) / rate_hz, "external_force": pad(smp.external_force),
                  "activation": pad(smp.activation), "insertion_displacement": pad(smp.insertion_displacement),
                  "drive": (smp.drive[0], *smp.drive), "phase": np.concatenate([[0], smp.phase]),
                  "reset": np.concatenate([[False], smp.reset])}
    return SimulationResult(
        chain=name, solver=solver, rate_hz=float(rate_hz), x=res["x"], v=res["v"],
        element_force=res["element_force"], p_kurcz=res["p_kurcz"], f_origin=res["f_origin"],
        phase_names=smp.phase_names, **shared)


def run_batch_samples(batch: BatchStepper, smp: ScenarioSamples) -> list[dict[str, Array]]:
    """Step every muscle of ``batch`` through the same samples; per-muscle stacked outputs (row 0 at rest)."""
    m, steps = batch.m, smp.steps
    out = np.empty((steps + 1, batch.outputs.size))
    out[0] = 0.0                                               # row 0: rest
    codes = np.array([DRIVE_CODES[d] for d in smp.drive], dtype=np.int8)
    # one input per step for every muscle (rows broadcast); the batch writes each step's outputs into its row
    batch.run(smp.external_force[:, None], smp.activation[:, None], smp.insertion_displacement[:, None],
              codes[:, None], smp.reset, out[1:])
    # Per-muscle columns as views of the one history array (no copies: copying
    # 540 strided column blocks of a 5000 x 2000 array cost more than the stepping).
    total = int(batch.offsets[-1])
    s0 = 4 * m
    results = []
    for i in range(m):
        lo, hi = s0 + int(batch.offsets[i]), s0 + int(batch.offsets[i + 1])
        results.append({"x": out[:, lo:hi], "v": out[:, lo + total:hi + total],
                        "element_force": out[:, lo + 2 * total:hi + 2 * total],
                        "p_kurcz": out[:, 2 * m + i], "f_origin": out[:, 3 * m + i]})
    return results


def simulate_many(chains: Sequence[Chain], scenario: Scenario, solvers: Sequence[Solver | str],
                  rate_hz: float = 1000.0, batch: BatchStepper | None = None) -> list[SimulationResult]:
    """``simulate`` of every (chain, solver) pair at once, through one ``BatchStepper``.

    Each result equals ``simulate(chain, scenario, solver, rate_hz)`` (the batch is
    bitwise its muscles' Steppers); the per-step cost is one stacked product per
    map shape instead of one Python call per muscle.
    """
    parsed = [Solver.parse(s) for s in solvers]
    if len(parsed) != len(chains):
        raise ConfigError("solvers", f"{len(parsed)} solvers for {len(chains)} chains", "one solver per chain")
    bt = batch or BatchStepper.build(chains, parsed, rate_hz)
    if bt.m != len(chains):
        raise ConfigError("batch", f"{bt.m} muscles for {len(chains)} chains", "one muscle per chain")
    bt.reset()
    smp = scenario.sample(rate_hz)
    res = run_batch_samples(bt, smp)
    first = _result(chains[0].name, parsed[0], rate_hz, smp, res[0])
    shared = {k: getattr(first, k) for k in ("t", "external_force", "activation", "insertion_displacement",
                                             "drive", "phase", "reset")}
    return [first] + [_result(c.name, s, rate_hz, smp, r, shared)
                      for c, s, r in zip(chains[1:], parsed[1:], res[1:], strict=True)]
