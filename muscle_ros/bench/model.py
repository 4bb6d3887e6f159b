"""``muscle-ros bench``: step cost per solver and model size, the batched stepper
(``batch_bench``), and the exact stepper against scipy's ``solve_ivp`` on the same
scenario, in one run (ratios, not absolutes)."""

from __future__ import annotations

import gc
import time
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from ..model.chain import form
from ..model.des import des_models
from ..model.scenario import Scenario
from ..model.simulate import simulate
from ..model.types import Drive, Solver
from ..model import make_stepper

__all__ = ["step_costs", "ivp_comparison", "run_benchmark"]


def _time_steps(stepper: Any, steps: int, drive: Drive) -> float:
    """Best of 5 runs, µs (CPU time) per step, GC paused as in the node's loop."""
    best = float("inf")
    step = stepper.step
    gc.disable()
    try:
        for _ in range(5):
            stepper.reset()
            t0 = time.process_time()
            for k in range(steps):
                step(10.0, 0.5, -1e-6 * k, drive)
            best = min(best, time.process_time() - t0)
    finally:
        gc.enable()
    return best / steps * 1e6


def step_costs(forms: tuple[str, ...] = ("M2_I_A1", "M1_I_A1", "M3_I_A1"), steps: int = 20000) -> list[dict[str, Any]]:
    rows = []
    for name in forms:
        chain = form(name)
        for solver in Solver:
            st = make_stepper(chain, solver, 1000.0)
            for drive in Drive:
                rows.append({"form": name, "n_points": chain.n, "solver": solver.value, "drive": drive.value,
                             "states": st.nz, "us_per_step": _time_steps(st, steps, drive)})
    return rows


# (method, rtol, atol): every method at a tight tolerance, and LSODA (the
# fastest here) pushed to the tightest tolerances where it still converges.
IVP_RUNS: tuple[tuple[str, float, float], ...] = (
    ("BDF", 1e-8, 1e-14), ("BDF", 1e-10, 1e-14), ("Radau", 1e-10, 1e-14),
    ("LSODA", 1e-10, 1e-14), ("LSODA", 1e-12, 1e-16), ("LSODA", 1e-13, 1e-18))


def _reference(a: np.ndarray, b: np.ndarray, phases: list[tuple[np.ndarray, int]], rate_hz: float,
               n: int, dps: int = 30) -> np.ndarray:
    """x at every sample from a 30-digit matrix exponential and 30-digit stepping."""
    import mpmath as mp

    with mp.workdps(dps):
        nz, nu = b.shape
        gen = np.zeros((nz + nu, nz + nu))
        gen[:nz, :nz], gen[:nz, nz:] = a / rate_hz, b / rate_hz
        e = mp.expm(mp.matrix(gen.tolist()))
        phi, gam = e[:nz, :nz], e[:nz, nz:]
        z = mp.matrix(nz, 1)
        xs = [[0.0] * n]
        for u, steps in phases:
            gu = gam * mp.matrix(u.tolist())
            for _ in range(steps):
                z = phi * z + gu
                xs.append([float(z[i]) for i in range(n)])
    return np.asarray(xs)


def ivp_comparison(name: str = "M1_I_A1", scenario: str = "eccentric_concentric", rate_hz: float = 1000.0,
                   runs: tuple[tuple[str, float, float], ...] = IVP_RUNS) -> dict[str, Any]:
    """The scenario (force drive) solved by the exact stepper and by solve_ivp, phase by phase.

    Accuracy of both is measured against a 30-digit reference (mpmath matrix
    exponential and stepping) at the sample times, as max |Δx| / max |x| over all points.
    Times are CPU seconds of this process (``time.process_time``: the machine is shared,
    wall time counts the other processes too); the exact stepper's is the best of 5 calls.
    """
    chain = form(name)
    sc = Scenario.load(scenario)
    if any(p.drive is not Drive.FORCE for p in sc.phases):
        raise ValueError("ivp_comparison needs a force-drive scenario")
    model = des_models(chain)[Drive.FORCE]
    a, b = model.a, model.b
    n = chain.n

    t0 = time.process_time()
    stepper = make_stepper(chain, Solver.DES, rate_hz)
    t_setup = time.process_time() - t0
    t_exact = float("inf")
    for _ in range(5):
        t0 = time.process_time()
        exact = simulate(chain, sc, Solver.DES, rate_hz, stepper=stepper)
        t_exact = min(t_exact, time.process_time() - t0)
    plan = [(np.array([ph.external_force, ph.activation]), int(round(ph.duration * rate_hz))) for ph in sc.phases]
    reference = _reference(a, b, plan, rate_hz, n)
    scale = float(np.max(np.abs(reference)))
    exact_err = float(np.max(np.abs(exact.x - reference))) / scale
    result: dict[str, Any] = {"form": name, "scenario": sc.name, "rate_hz": rate_hz, "samples": len(exact.t),
                              "exact": {"seconds": t_exact, "setup_seconds": t_setup,
                                                                  "max_rel_error": exact_err}, "solve_ivp": []}
    for method, rtol, atol in runs:
        z = np.zeros(2 * n)
        xs = [z[:n].copy()]
        t_start = 0.0
        t0 = time.process_time()
        nfev = 0
        for ph in sc.phases:
            u = np.array([ph.external_force, ph.activation])
            steps = int(round(ph.duration * rate_hz))
            t_eval = t_start + np.arange(1, steps + 1) / rate_hz
            bu = b @ u
            sol = solve_ivp(lambda _t, y, bu=bu: a @ y + bu, (t_start, t_eval[-1]), z, method=method,
                            t_eval=t_eval, rtol=rtol, atol=atol, jac=lambda _t, _y: a)
            nfev += int(sol.nfev)
            xs.extend(sol.y[:n].T)
            z = sol.y[:, -1]
            t_start = float(t_eval[-1])
        seconds = time.process_time() - t0
        err = float(np.max(np.abs(np.asarray(xs) - reference))) / scale
        result["solve_ivp"].append({"method": method, "rtol": rtol, "atol": atol, "seconds": seconds,
                                    "ratio_to_exact": seconds / t_exact, "max_rel_error": err, "nfev": nfev})
    return result


def run_benchmark(quick: bool = False) -> dict[str, Any]:
    from .batch import batch_costs, batched_seconds_per_form, history_cost, offline_compare

    runs = (IVP_RUNS[0], *IVP_RUNS[3:5]) if quick else IVP_RUNS
    ivp = ivp_comparison(runs=runs)
    # The batch steps all 54 forms at once: its cost per form against solve_ivp per form.
    per_form = batched_seconds_per_form(ivp["scenario"], ivp["rate_hz"], runs=2 if quick else 5)
    ivp["batched"] = per_form
    for r in ivp["solve_ivp"]:
        r["ratio_to_batched"] = r["seconds"] / per_form["seconds_per_form"]
    return {"step_costs": step_costs(steps=2000 if quick else 20000), "ivp": ivp,
            "batch": batch_costs(sizes=(1, 10, 100) if quick else (1, 10, 100, 500), steps=200 if quick else 2000,
                                 runs=5 if quick else 9, layouts=not quick),
            "offline_compare": offline_compare(runs=1 if quick else 3),
            "history": history_cost(runs=2 if quick else 5, scenario="eccentric_concentric" if quick else "complex")}
