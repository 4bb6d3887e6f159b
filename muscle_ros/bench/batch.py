"""Benchmarks of the batched stepper (part of ``muscle-ros bench``).

* ``batch_costs``: µs per muscle-step of ``BatchStepper.step`` for groups of
  1, 10, 100, 500 muscles (forms cycling over the 54, DES/IDE alternating,
  every third muscle in displacement drive), and the product alone for the
  layouts we considered, so the choice stays justified by numbers:
  grouped (one stacked matmul per map shape, the one used), padded (every map
  zero-padded to the largest, one matmul), einsum per group, column-major maps,
  scipy.sparse block-diagonal CSR; and one plain copy of all maps, the memory
  floor of any kernel that reads them once per step.
* ``offline_compare``: ``compare all`` (54 forms, DES and IDE, complex
  exertion) with its set-up/stepping split.
* ``batched_seconds_per_form``: CPU seconds per form of the batched offline run
  (set against solve_ivp per form on the same force-drive scenario by ``model_bench``).
* ``history_cost``: µs per muscle-step offline (history recorded) against the
  node's one ``step`` per tick on the same inputs.
"""

from __future__ import annotations

import gc
import statistics
import time
from typing import Any, Callable

import numpy as np

from ..model.batch import BatchStepper
from ..model.chain import form, form_names
from ..model.scenario import Scenario
from ..model.types import Solver

__all__ = ["batch_costs", "offline_compare", "batched_group", "batched_seconds_per_form", "history_cost"]


def batched_group(m: int, rate_hz: float = 1000.0) -> tuple[BatchStepper, np.ndarray]:
    """m muscles: forms cycling over the 54, DES/IDE alternating; drive codes (every third displaced)."""
    names = form_names()
    solvers = [Solver.DES, Solver.IDE]
    batch = BatchStepper.build([form(names[i % len(names)]) for i in range(m)],
                               [solvers[(i // len(names) + i) % 2] for i in range(m)], rate_hz)
    return batch, (np.arange(m) % 3 == 2).astype(np.int8)


def _runs(fn: Callable[[], None], calls: int, runs: int) -> list[float]:
    """CPU seconds per call of ``runs`` timed runs of ``calls`` calls each (GC paused)."""
    out = []
    gc.disable()
    try:
        for _ in range(runs):
            t0 = time.process_time()
            for _ in range(calls):
                fn()
            out.append((time.process_time() - t0) / calls)
    finally:
        gc.enable()
    return out


def _stats(per_call: list[float], m: int) -> dict[str, float]:
    us = [t / m * 1e6 for t in per_call]
    return {"best": min(us), "median": statistics.median(us), "worst": max(us)}


def _layouts(batch: BatchStepper) -> dict[str, Callable[[], None]]:
    """The product alone, for each layout considered (force maps)."""
    import scipy.sparse as sp

    groups = batch._groups[0]

    def grouped() -> None:
        for maps, xv, rv in groups:
            np.matmul(maps, xv, out=rv)

    maps = [s._maps[next(iter(s._maps))] for s in batch.steppers]
    rmax, cmax = max(a.shape[0] for a in maps), max(a.shape[1] for a in maps)
    padded = np.zeros((len(maps), rmax, cmax))
    for i, a in enumerate(maps):
        padded[i, :a.shape[0], :a.shape[1]] = a
    xp, rp = np.zeros((len(maps), cmax, 1)), np.zeros((len(maps), rmax, 1))
    block = sp.block_diag(maps, format="csr")
    xb = np.zeros(block.shape[1])
    # einsum per shape group, and column-major maps (numpy then calls dgemv_n, axpy order)
    es = [(mp, xv[..., 0], rv[..., 0]) for mp, xv, rv in groups]
    cm = [(np.ascontiguousarray(mp.transpose(0, 2, 1)).transpose(0, 2, 1), xv, rv.copy()) for mp, xv, rv in groups]
    flat = np.concatenate([a.ravel() for a in maps])
    copy = np.empty_like(flat)

    def einsum() -> None:
        for mp, xv, rv in es:
            np.einsum("krc,kc->kr", mp, xv, out=rv)

    def colmajor() -> None:
        for mp, xv, rv in cm:
            np.matmul(mp, xv, out=rv)

    return {"grouped matmul (used)": grouped,
            "padded matmul": lambda: np.matmul(padded, xp, out=rp),
            "einsum per group": einsum,
            "column-major maps": colmajor,
            "scipy.sparse CSR": lambda: block @ xb,
            "copy of all maps (memory floor)": lambda: np.copyto(copy, flat)}


def batch_costs(sizes: tuple[int, ...] = (1, 10, 100, 500), steps: int = 2000, runs: int = 7,
                layouts: bool = True) -> list[dict[str, Any]]:
    """µs per muscle-step (best, median, worst of ``runs``) per group size."""
    rows = []
    for m in sizes:
        batch, drive = batched_group(m)
        f, a = np.full(m, 10.0), np.full(m, 0.5)
        x = np.full(m, -1e-6)
        calls = max(50, steps * 10 // max(m, 10))
        step = batch.step

        def one_step(f: np.ndarray = f, a: np.ndarray = a, x: np.ndarray = x, d: np.ndarray = drive,
                     step: Callable[..., None] = step) -> None:
            step(f, a, x, d)

        row: dict[str, Any] = {"muscles": m, "shape_groups": len(batch._groups[0]),
                               "step": _stats(_runs(one_step, calls, runs), m)}
        if layouts:
            row["product_only"] = {name: _stats(_runs(fn, calls, runs), m) for name, fn in _layouts(batch).items()}
        rows.append(row)
    return rows


def offline_compare(runs: int = 3) -> dict[str, Any]:
    """``compare all`` (54 forms x DES/IDE, complex exertion, cached IDE coefficients), CPU seconds."""
    from ..model.compare import compare_forms
    from ..model.ide_coefficients import ide_coefficients
    from ..model.simulate import simulate_many

    names = form_names()
    sc = Scenario.load("complex")
    for name in names:
        ide_coefficients(form(name))           # warm the cache (the target assumes cached coefficients)
    total = [float("inf")]
    for _ in range(runs):
        t0 = time.process_time()
        compare_forms(names, sc)
        total.append(time.process_time() - t0)
    chains = [form(n) for n in names for _ in Solver]
    solvers = [s for _ in names for s in Solver]
    t0 = time.process_time()
    batch = BatchStepper.build(chains, solvers, 1000.0)
    setup = time.process_time() - t0
    t0 = time.process_time()
    simulate_many(chains, sc, solvers, batch=batch)
    stepping = time.process_time() - t0
    return {"forms": len(names), "muscles": len(chains), "samples": round(sc.duration * 1000),
            "seconds": min(total), "setup_seconds": setup, "simulate_seconds": stepping}


def batched_seconds_per_form(scenario: str = "eccentric_concentric", rate_hz: float = 1000.0,
                             runs: int = 5) -> dict[str, float]:
    """DES of all 54 forms through one batch on ``scenario``: CPU seconds per form (best of ``runs``
    calls of ``simulate_many``, results included; and with the batch's set-up)."""
    from ..model.simulate import simulate_many

    sc = Scenario.load(scenario)
    chains = [form(n) for n in form_names()]
    t0 = time.process_time()
    batch = BatchStepper.build(chains, [Solver.DES] * len(chains), rate_hz)
    setup = time.process_time() - t0
    best = float("inf")
    for _ in range(runs):
        t0 = time.process_time()
        simulate_many(chains, sc, [Solver.DES] * len(chains), rate_hz, batch=batch)
        best = min(best, time.process_time() - t0)
    return {"forms": len(chains), "seconds_per_form": best / len(chains),
            "seconds_per_form_with_setup": (best + setup) / len(chains)}


def history_cost(scenario: str = "complex", rate_hz: float = 1000.0, runs: int = 5) -> dict[str, Any]:
    """CPU µs per muscle-step of the 54 forms x DES/IDE (``compare all``'s batch) through ``scenario``:
    ``simulate_many`` (history and results), ``BatchStepper.run`` (history only) and the node's way,
    one ``BatchStepper.step`` per tick on the same inputs (no history); best of ``runs``, taking turns."""
    from ..model.batch import DRIVE_CODES
    from ..model.simulate import simulate_many

    sc = Scenario.load(scenario)
    names = form_names()
    chains = [form(n) for n in names for _ in Solver]
    solvers = [s for _ in names for s in Solver]
    batch = BatchStepper.build(chains, solvers, rate_hz)
    m, smp = batch.m, sc.sample(rate_hz)
    codes = np.array([DRIVE_CODES[d] for d in smp.drive], dtype=np.int8)
    ones = np.ones(m)
    f, a, x = (np.outer(c, ones) for c in (smp.external_force, smp.activation, smp.insertion_displacement))
    d = np.repeat(codes[:, None], m, axis=1)
    hist = np.empty((smp.steps, batch.outputs.size))

    def node() -> None:
        batch.reset()
        step = batch.step
        for k in range(smp.steps):
            if smp.reset[k]:
                batch.reset()
            step(f[k], a[k], x[k], d[k])

    def run() -> None:
        batch.reset()
        batch.run(f, a, x, d, smp.reset, hist)

    def many() -> None:
        simulate_many(chains, sc, solvers, rate_hz, batch=batch)

    fns = {"step_per_tick": node, "run_history": run, "simulate_many": many}
    best = dict.fromkeys(fns, float("inf"))
    gc.disable()
    try:
        for _ in range(runs):
            for name, fn in fns.items():
                t0 = time.process_time()
                fn()
                best[name] = min(best[name], time.process_time() - t0)
    finally:
        gc.enable()
    per = m * smp.steps
    return {"scenario": sc.name, "muscles": m, "samples": smp.steps,
            **{f"{k}_us": v / per * 1e6 for k, v in best.items()}}
