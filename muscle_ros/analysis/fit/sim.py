"""The exact simulator at the observations, and its sensitivity to the free parameters.

``predict`` steps the production DES ``Stepper`` (``model.run_samples``: the same exact
zero-order-hold map every command and node uses) through the data's inputs.

``Sensitivity`` gives the outputs and their derivatives dy/dθ in one pass.  The DES is
ż = A z + B u, y = C z + D u; its forward sensitivities S_i = ∂z/∂θ_i obey
Ṡ_i = A S_i + A_i' z + B_i' u, ∂y/∂θ_i = C S_i + C_i' z + D_i' u — again a linear
time-invariant system, block lower triangular in (z, S_1..S_p).  Its exact zero-order-hold
discretisation (``model.lti.discretise`` of the augmented generator) is therefore the exact
derivative of the discretised map, expm's Fréchet derivative included, so the Jacobian is
that of the exact simulator (not a finite difference).  Every matrix is affine in each one
parameter, so A_i' = (A(θ + θ_i e_i) − A(θ))/θ_i exactly up to rounding.
Displacement drive imposes x_0 (and sets v_0 to the ramp rate) before every step, so the
sensitivities of x_0 are zero there and those of v_0 are −∂x_0/∂θ · rate.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
from numpy.typing import NDArray

from ...model import Chain, Drive, make_stepper, run_samples
from ...model.des import des_models
from ...model.lti import ContinuousModel, discretise
from .data import FitData, Signal
from .params import FreeParameter, apply_values

__all__ = ["Sensitivity", "central_differences", "predict", "sensitivity"]

Array = NDArray[np.float64]
def predict(chain: Chain, data: FitData) -> dict[Signal, Array]:
    """The DES outputs at every observation of ``data`` (all three signals)."""
    st = make_stepper(chain, "des", data.rate_hz)
    res = run_samples(st, data.drives(), data.external_force, data.activation, data.insertion_displacement,
                      data.reset)
    k = data.observed + 1                          # run_samples' row 0 is the rest state
    return {Signal.X0: res["x"][k, 0], Signal.P_KURCZ: res["p_kurcz"][k], Signal.F_ORIGIN: res["f_origin"][k]}


@dataclass(frozen=True)
class Sensitivity:
    """Outputs (M,) and their derivatives (M, p) by the parameters, per signal."""

    values: dict[Signal, Array]
    jacobian: dict[Signal, Array]


def _augmented(models: dict[Drive, ContinuousModel], dmodels: Sequence[dict[Drive, ContinuousModel]], n: int,
               rate_hz: float) -> dict[Drive, Array]:
    """Per drive: the map [w; u] -> [w'; y'] of the augmented system (w = z, S_1..S_p; y = 3 outputs x (1+p))."""
    maps: dict[Drive, Array] = {}
    rows = [0, 3 * n, 3 * n + 1]
    for drive, m in models.items():
        a, b, c, d = m.a, m.b, m.c[rows], m.d[rows]
        nz, p = a.shape[0], len(dmodels)
        big_a = np.zeros((nz * (1 + p), nz * (1 + p)))
        big_b = np.zeros((nz * (1 + p), b.shape[1]))
        big_c = np.zeros((3 * (1 + p), nz * (1 + p)))
        big_d = np.zeros((3 * (1 + p), b.shape[1]))
        for blk in range(1 + p):
            s = slice(blk * nz, (blk + 1) * nz)
            big_a[s, s] = a
            big_c[3 * blk:3 * blk + 3, s] = c
        big_b[:nz] = b
        big_d[:3] = d
        for i, dm in enumerate(dmodels):
            s = slice((i + 1) * nz, (i + 2) * nz)
            q = dm[drive]
            big_a[s, :nz] = q.a
            big_b[s] = q.b
            big_c[3 * (i + 1):3 * (i + 2), :nz] = q.c[rows]
            big_d[3 * (i + 1):3 * (i + 2)] = q.d[rows]
        phi, gamma = discretise(big_a, big_b, 1.0 / rate_hz)
        top = np.hstack([phi, gamma])
        bottom = np.hstack([big_c @ phi, big_c @ gamma + big_d])
        maps[drive] = np.ascontiguousarray(np.vstack([top, bottom]))
    return maps


def _diff(hi: ContinuousModel, lo: ContinuousModel, scale: float) -> ContinuousModel:
    """(model(θ + θ_i e_i) − model(θ)) / θ_i: the exact derivative of an affine model."""
    return ContinuousModel((hi.a - lo.a) / scale, (hi.b - lo.b) / scale, (hi.c - lo.c) / scale,
                           (hi.d - lo.d) / scale, lo.ix0, lo.iv0)


def sensitivity(base: Chain, params: Sequence[FreeParameter], values: Sequence[float], data: FitData) -> Sensitivity:
    """Outputs and d(outputs)/dθ at ``values`` of ``params`` (θ in the parameters' own units)."""
    chain = apply_values(base, params, values)
    models = des_models(chain)
    dmodels = []
    for i, v in enumerate(values):
        up = list(values)
        up[i] = 2.0 * v
        hi = des_models(apply_values(base, params, up))
        dmodels.append({drv: _diff(hi[drv], models[drv], v) for drv in models})
    n, p = chain.n, len(params)
    nz = models[Drive.FORCE].a.shape[0]
    maps = _augmented(models, dmodels, n, data.rate_hz)
    width = nz * (1 + p)
    ix0 = models[Drive.FORCE].ix0 + nz * np.arange(1 + p)
    iv0 = models[Drive.FORCE].iv0 + nz * np.arange(1 + p)
    out_x0 = width + 3 * np.arange(1 + p)
    buf = np.zeros(width + 2)
    res = np.zeros(width + 3 * (1 + p))
    history = np.zeros((data.steps, 3 * (1 + p)))
    rate = data.rate_hz
    fmap, dmap = maps[Drive.FORCE], maps[Drive.DISPLACEMENT]
    cmd = np.zeros(1 + p)
    for k in range(data.steps):
        if data.reset[k]:
            buf[:] = 0.0
        buf[width + 1] = data.activation[k]
        if data.drive[k] == 0:
            buf[width] = data.external_force[k]
            np.dot(fmap, buf, out=res)
        else:
            buf[width] = 0.0
            cmd[0] = data.insertion_displacement[k]
            buf[iv0] = (cmd - buf[ix0]) * rate
            np.dot(dmap, buf, out=res)
            res[ix0] = cmd
            res[out_x0] = cmd
        buf[:width] = res[:width]
        history[k] = res[width:]
    obs = history[data.observed]
    vals = {Signal.X0: obs[:, 0], Signal.P_KURCZ: obs[:, 1], Signal.F_ORIGIN: obs[:, 2]}
    jac = {Signal.X0: obs[:, 3::3], Signal.P_KURCZ: obs[:, 4::3], Signal.F_ORIGIN: obs[:, 5::3]}
    return Sensitivity(vals, jac)


def central_differences(base: Chain, params: Sequence[FreeParameter], values: Sequence[float], data: FitData,
                        rel: float = 1e-6) -> dict[Signal, NDArray[np.float64]]:
    """d(outputs)/dθ by central differences (step ``rel`` θ_i), one column per parameter: the check
    of ``sensitivity``'s exact derivative (tests, bench/fit.py)."""
    cols: dict[Signal, list[NDArray[np.float64]]] = {s: [] for s in Signal}
    for i, v in enumerate(values):
        h = rel * v
        up, dn = list(values), list(values)
        up[i] += h
        dn[i] -= h
        pu, pd = predict(apply_values(base, params, up), data), predict(apply_values(base, params, dn), data)
        for s in Signal:
            cols[s].append((pu[s] - pd[s]) / (2 * h))
    return {s: np.column_stack(c) for s, c in cols.items()}
