"""How long one calibration takes, and the sensitivity Jacobian against finite differences.

``python -m muscle_ros.bench.fit`` fits max_internal_force, stiffness and damping_factor of
M1_I_A1 to 10 s of 1 kHz synthetic data (force drive then displacement drive, noisy x0, p_kurcz
and f_origin) with each Jacobian and prints the wall time, evaluations, estimates and the largest
difference of the two Jacobians at the start (figures in docs/calibration.md).
"""

from __future__ import annotations

import json
import os
import time
from typing import Any

import numpy as np

from ..analysis.fit import Jacobian, Signal, apply_values, central_differences, fit, from_steps, parse_free, predict
from ..analysis.fit import sensitivity
from ..analysis.fit import start_values
from ..model import Scenario, form, simulate

__all__ = ["bench_data", "run"]

SCENARIO = {"name": "bench10", "phases": [
    {"name": "load", "drive": "force", "duration": 1.5, "external_force": 5.0, "activation": 0.0},
    {"name": "half", "drive": "force", "duration": 1.5, "external_force": 5.0, "activation": 0.5},
    {"name": "full", "drive": "force", "duration": 1.0, "external_force": 8.0, "activation": 1.0},
    {"name": "ramp", "drive": "displacement", "duration": 2.0, "displacement": 0.0, "reset": True,
     "velocity": -0.005, "activation": 1.0},
    {"name": "hold", "drive": "displacement", "duration": 2.0, "velocity": 0.0, "activation": 0.6},
    {"name": "back", "drive": "displacement", "duration": 2.0, "velocity": 0.004, "activation": 0.2}]}
NOISE = {Signal.X0: 2e-6, Signal.P_KURCZ: 0.02, Signal.F_ORIGIN: 0.02}


def bench_data(truth_values: tuple[float, float, float] = (25.0, 1.3, 0.12), seed: int = 0) -> Any:
    base = form("M1_I_A1")
    params = parse_free("max_internal_force,stiffness,damping_factor", base)
    scn = Scenario.from_dict(SCENARIO)
    r = simulate(apply_values(base, params, truth_values), scn)
    smp = scn.sample(1000.0)
    rng = np.random.default_rng(seed)
    clean = {Signal.X0: r.x[1:, 0], Signal.P_KURCZ: r.p_kurcz[1:], Signal.F_ORIGIN: r.f_origin[1:]}
    meas = {s: v + NOISE[s] * rng.standard_normal(len(v)) for s, v in clean.items()}
    drive = np.array([d.value == "displacement" for d in smp.drive], np.int8)
    data = from_steps("bench10", "csv", 1000.0, drive, smp.external_force, smp.activation, smp.insertion_displacement,
                      smp.reset, np.arange(smp.steps), meas)
    return base, params, data


def run() -> dict[str, Any]:
    base, params, data = bench_data()
    out: dict[str, Any] = {"steps": data.steps, "load_average": os.getloadavg()[0]}
    for jac in Jacobian:
        t0 = time.perf_counter()
        f = fit(base, params, data, jacobian=jac)
        out[jac.value] = {"seconds": time.perf_counter() - t0, "evaluations": f.iterations,
                          "jacobians": f.jacobian_evaluations,
                          "estimates": {e.name: [e.value, e.se] for e in f.estimates}}
    v0 = start_values(params, base)
    t0 = time.perf_counter()
    sen = sensitivity(base, params, v0, data)
    out["sensitivity_pass_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    predict(base, data)
    out["simulation_pass_s"] = time.perf_counter() - t0
    fd = central_differences(base, params, v0, data)
    worst = max(float(np.max(np.abs(fd[s][:, i] - sen.jacobian[s][:, i])) / np.max(np.abs(fd[s][:, i])))
                for s in Signal for i in range(len(v0)))
    out["sensitivity_vs_central_fd_max_rel"] = worst
    return out


if __name__ == "__main__":
    print(json.dumps(run(), indent=2))
