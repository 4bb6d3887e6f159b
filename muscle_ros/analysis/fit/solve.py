"""Weighted least squares of the exact simulator to the data, and what the data say about the result.

Residuals r = (y_model − y_measured)/σ_s over the informative samples of every measured
signal s (``FitData.informative``).  σ_s is unknown: a first fit weights every signal by its
RMS (a unit-free start), then σ_s is estimated from that signal's residuals and the fit is
repeated with those weights (one signal: one fit, the weight does not move the minimum).
The parameters are fitted as θ/θ_start with positive bounds (scipy ``least_squares``, trust
region reflective); the Jacobian is the sensitivity system of ``sim`` (``jacobian="fd"``:
scipy's 2-point finite differences, kept for the measurement in docs/calibration.md).

At the minimum: covariance s²(JᵀJ)⁻¹ (s² = RSS/(N − p)), standard errors, 95 % intervals
θ ± t_{0.975, N−p}·SE, the correlation matrix, and per signal the residual RMS and the
Ljung–Box test of its whiteness — the standard errors assume white residuals.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from enum import Enum
from typing import Mapping, Sequence

import numpy as np
from numpy.typing import NDArray
from scipy import optimize, stats

from ...model import Chain
from .data import FitData, Signal
from .errors import FitError
from .params import FreeParameter, apply_values, start_values
from .sim import predict, sensitivity

__all__ = ["Jacobian", "Estimate", "SignalFit", "Fit", "fit", "initial_weights", "whiteness", "CORRELATION_LIMIT",
           "MIN_SAMPLES", "EXCITATION_LIMIT"]

Array = NDArray[np.float64]
CORRELATION_LIMIT = 0.99      # |ρ| above: the two parameters are not separately identifiable from the data
EXCITATION_LIMIT = 1e-9       # a 100 % change moves the prediction by less than this RMS (units of the signal RMS)
MIN_SAMPLES = 50              # informative samples at least, and 10 per free parameter
LB_LAGS = 20                  # Ljung-Box lags
ROUNDING = 1e-9               # residual RMS below this fraction of the signal RMS: noise-free data


class Jacobian(str, Enum):
    SENSITIVITY = "sensitivity"
    FD = "fd"


@dataclass(frozen=True)
class Estimate:
    name: str
    unit: str
    start: float
    value: float
    se: float
    ci_low: float
    ci_high: float

    @property
    def relative_se(self) -> float:
        return self.se / abs(self.value) if self.value else math.inf


@dataclass(frozen=True)
class SignalFit:
    """One measured signal: samples fitted, residual RMS (= the estimated noise σ), whiteness."""

    signal: Signal
    samples: int
    data_rms: float
    residual_rms: float
    lag1_autocorrelation: float
    ljung_box_q: float
    ljung_box_p: float
    white: bool
    rounding_level: bool            # residuals at rounding level: noise-free data, whiteness meaningless


@dataclass(frozen=True)
class Fit:
    base: Chain
    chain: Chain                     # the fitted chain
    params: tuple[FreeParameter, ...]
    estimates: tuple[Estimate, ...]
    correlation: Array               # (p, p)
    signals: tuple[SignalFit, ...]
    weights: dict[Signal, float]     # 1/σ_s, σ_s = the residual RMS of signal s (floored at rounding level)
    dof: int
    cost: float                      # ½ Σ r² at the minimum (weighted)
    iterations: int                  # residual evaluations (all stages)
    jacobian_evaluations: int        # Jacobians (sensitivity passes, or p extra residuals each for fd)
    jacobian: Jacobian
    seconds: float
    status: str
    warnings: tuple[str, ...]
    prediction: dict[Signal, Array]  # model outputs at every observation
    fisher: Array                    # (p, p) JᵀJ of the residuals over σ_s, θ in own units


def whiteness(r: Array, lags: int = LB_LAGS) -> tuple[float, float, float]:
    """(lag-1 autocorrelation, Ljung-Box Q, its p-value) of the residual series ``r``."""
    n = len(r)
    lags = max(1, min(lags, n // 5))
    e = r - r.mean()
    denom = float(e @ e)
    if denom == 0.0 or n < 10:
        return 0.0, 0.0, 1.0
    acf = np.array([float(e[:-k] @ e[k:]) / denom for k in range(1, lags + 1)])
    q = float(n * (n + 2) * np.sum(acf ** 2 / (n - np.arange(1, lags + 1))))
    return float(acf[0]), q, float(stats.chi2.sf(q, lags))


def _masks(data: FitData, signals: Sequence[Signal]) -> dict[Signal, NDArray[np.bool_]]:
    out = {s: data.informative(s) for s in signals if s in data.measured}
    return {s: m for s, m in out.items() if m.any()}


def initial_weights(data: FitData, signals: Sequence[Signal] = tuple(Signal)) -> dict[Signal, float]:
    """1/RMS of every informative measured signal (a signal zero throughout is left out)."""
    w = {}
    for s, m in _masks(data, signals).items():
        rms = float(np.sqrt(np.mean(data.measured[s][m] ** 2)))
        if rms > 0:
            w[s] = 1.0 / rms
    return w


def _check_length(masks: dict[Signal, NDArray[np.bool_]], p: int, data: FitData) -> None:
    total = sum(int(m.sum()) for m in masks.values())
    need = max(MIN_SAMPLES, 10 * p)
    if total < need:
        raise FitError("data", f"too short: {total} informative samples in {data.source} (p_kurcz in displacement "
                       f"drive, x0 in force drive, f_origin; {data.steps} steps in all)",
                       f"at least {need} for {p} free parameter(s)")


def _stack(values: Mapping[Signal, Array], masks: dict[Signal, NDArray[np.bool_]], w: dict[Signal, float]) -> Array:
    return np.concatenate([values[s][m] * w[s] for s, m in masks.items()])


def _excitation(base: Chain, params: Sequence[FreeParameter], data: FitData,
                masks: dict[Signal, NDArray[np.bool_]], w: dict[Signal, float]) -> None:
    """FitError naming every parameter whose change does not move the prediction (not excited)."""
    v0 = start_values(params, base)
    sen = sensitivity(base, params, v0, data)
    cols = np.vstack([sen.jacobian[s][m] * w[s] for s, m in masks.items()]) * np.asarray(v0)
    rms = np.sqrt(np.mean(cols ** 2, axis=0))         # per 100 % change, in units of each signal's RMS
    dead = [p.name for p, r in zip(params, rms, strict=True) if not r > EXCITATION_LIMIT]
    if dead:
        raise FitError("--free", f"{', '.join(dead)} not excited by this data: a 100 % change moves the fitted "
                       f"signals ({', '.join(s.value for s in masks)}) by "
                       f"{', '.join(f'{r:.1e}' for p, r in zip(params, rms, strict=True) if p.name in dead)} of their "
                       "RMS; `muscle-ros fit --design` names an exertion that excites it",
                       "free parameters the data depend on")


def _solve(base: Chain, params: Sequence[FreeParameter], data: FitData, masks: dict[Signal, NDArray[np.bool_]],
           w: dict[Signal, float], x0: Array, jacobian: Jacobian) -> optimize.OptimizeResult:
    scale = np.asarray(start_values(params, base))
    meas = _stack(data.measured, masks, w)

    def resid(x: Array) -> Array:
        return _stack(predict(apply_values(base, params, x * scale), data), masks, w) - meas

    def jac(x: Array) -> Array:
        sen = sensitivity(base, params, x * scale, data)
        return np.vstack([sen.jacobian[s][m] * w[s] for s, m in masks.items()]) * scale

    return optimize.least_squares(resid, x0, jac=jac if jacobian is Jacobian.SENSITIVITY else "2-point",
                                  bounds=(np.full(len(params), 1e-6), np.full(len(params), np.inf)),
                                  method="trf", x_scale=1.0, xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=200)


def fit(base: Chain, params: Sequence[FreeParameter], data: FitData, signals: Sequence[Signal] = tuple(Signal),
        jacobian: Jacobian = Jacobian.SENSITIVITY, name: str | None = None) -> Fit:
    """Fit ``params`` of ``base`` to ``data`` (FitError for data that cannot determine them)."""
    t0 = time.perf_counter()
    params = tuple(params)
    p = len(params)
    masks = _masks(data, signals)
    if not masks:
        raise FitError("data", f"no informative measured samples in {data.source}: measured "
                       f"{', '.join(s.value for s in data.measured) or 'nothing'}; p_kurcz counts only in "
                       "displacement drive and x0 only in force drive", "p_kurcz, x0 or f_origin where they vary")
    w = initial_weights(data, signals)
    masks = {s: m for s, m in masks.items() if s in w}
    if not masks:
        raise FitError("data", "every measured signal is zero throughout", "data with some excitation")
    _check_length(masks, p, data)
    _excitation(base, params, data, masks, w)
    x = np.ones(p)
    sol = _solve(base, params, data, masks, w, x, jacobian)
    evals, jevals = int(sol.nfev), int(sol.njev or 0)
    if len(masks) > 1:                       # re-weight by each signal's own noise estimate
        pred = predict(apply_values(base, params, sol.x * np.asarray(start_values(params, base))), data)
        for s, m in masks.items():
            sig = float(np.sqrt(np.mean((pred[s][m] - data.measured[s][m]) ** 2)))
            w[s] = 1.0 / max(sig, ROUNDING * (1.0 / w[s]))
        sol = _solve(base, params, data, masks, w, sol.x, jacobian)
        evals += int(sol.nfev)
        jevals += int(sol.njev or 0)
    return _summarise(base, params, data, masks, w, sol, jacobian, (evals, jevals), time.perf_counter() - t0, name)


def _summarise(base: Chain, params: tuple[FreeParameter, ...], data: FitData, masks: dict[Signal, NDArray[np.bool_]],
               w: dict[Signal, float], sol: optimize.OptimizeResult, jacobian: Jacobian, evals: tuple[int, int],
               seconds: float, name: str | None) -> Fit:
    p = len(params)
    values = np.asarray(sol.x) * np.asarray(start_values(params, base))
    chain = apply_values(base, params, values, name=name)
    sen = sensitivity(base, params, values, data)
    jw = np.vstack([sen.jacobian[s][m] * w[s] for s, m in masks.items()])      # (N, p), own units
    r = _stack(sen.values, masks, w) - _stack(data.measured, masks, w)
    n = len(r)
    dof = n - p
    s2 = float(r @ r) / dof
    cov = np.linalg.pinv(jw.T @ jw, rcond=1e-15) * s2
    se = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    tq = float(stats.t.ppf(0.975, dof))
    starts = start_values(params, base)
    estimates = tuple(Estimate(q.name, q.unit, float(s0), float(v), float(e), float(v - tq * e), float(v + tq * e))
                      for q, s0, v, e in zip(params, starts, values, se, strict=True))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(se, se)
    corr = np.where(np.isfinite(corr), corr, 0.0)
    np.fill_diagonal(corr, 1.0)
    signal_fits = []
    noise_w: dict[Signal, float] = {}         # 1/σ_s from the residuals: what --design assumes
    for s, m in masks.items():
        res = sen.values[s][m] - data.measured[s][m]
        data_rms = float(np.sqrt(np.mean(data.measured[s][m] ** 2)))
        rms = float(np.sqrt(np.mean(res ** 2)))
        lag1, q, pval = whiteness(res)
        rounding = rms <= ROUNDING * data_rms
        signal_fits.append(SignalFit(s, int(m.sum()), data_rms, rms, lag1, q, pval, rounding or pval >= 0.01, rounding))
        noise_w[s] = 1.0 / max(rms, ROUNDING * data_rms)
    jn = np.vstack([sen.jacobian[s][m] * noise_w[s] for s, m in masks.items()])
    warnings = _warnings(params, estimates, corr, signal_fits, sol)
    return Fit(base, chain, params, estimates, corr, tuple(signal_fits), noise_w, dof, float(sol.cost), evals[0],
               evals[1], jacobian, seconds, str(sol.message), tuple(warnings), sen.values, jn.T @ jn)


def _warnings(params: Sequence[FreeParameter], estimates: Sequence[Estimate], corr: Array,
              signal_fits: Sequence[SignalFit], sol: optimize.OptimizeResult) -> list[str]:
    out = []
    p = len(params)
    for i in range(p):
        for j in range(i + 1, p):
            if abs(corr[i, j]) > CORRELATION_LIMIT:
                out.append(f"{params[i].name} and {params[j].name} are not separately identifiable from this data "
                           f"(correlation {corr[i, j]:+.4f}): the data determine a combination of them; see "
                           "--design for an exertion that separates them")
    for e in estimates:
        if e.relative_se > 0.1:
            out.append(f"{e.name} is poorly determined (standard error {100 * e.relative_se:.3g} % of its value)")
    for sf in signal_fits:
        if not sf.white:
            out.append(f"{sf.signal.value} residuals are not white (Ljung-Box p = {sf.ljung_box_p:.2g}, lag-1 "
                       f"autocorrelation {sf.lag1_autocorrelation:+.3f}): the model does not explain all of the data "
                       "or the noise is coloured; the standard errors are then too small")
    if not sol.success:
        out.append(f"the optimiser stopped without converging: {sol.message}")
    if any(np.isclose(v, 1e-6) for v in np.asarray(sol.x)):
        out.append("a parameter ended at its lower bound (1e-6 of its start)")
    return out
