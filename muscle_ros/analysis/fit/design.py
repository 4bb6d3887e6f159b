"""Which exertion would make the free parameters identifiable: ``muscle-ros fit --design``.

For every scenario of config/scenarios the sensitivity matrix J (``sim.sensitivity`` at the
fitted values, the same measured signals and noise weights as the fit) gives the Fisher
information JᵀJ of that exertion; alone and added to the data's own, its inverse gives the
predicted standard errors and correlations.  A set of parameters is identifiable when every
parameter moves the signals and no two are correlated beyond ``CORRELATION_LIMIT``.
Correlations do not depend on the noise level; the predicted standard errors assume the
noise σ the fit estimated.  The recommended exertion is the one that makes the set identifiable
with the smallest largest-relative-SE × √duration (a longer exertion is not better just for being longer).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from ...model import Chain, Drive, Scenario, scenario_names
from .data import FitData, Signal, from_steps
from .params import FreeParameter
from .sim import sensitivity
from .solve import CORRELATION_LIMIT, EXCITATION_LIMIT

__all__ = ["Identifiability", "DesignRow", "Design", "identifiability", "design"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Identifiability:
    relative_se: tuple[float, ...]      # predicted SE / |value| per parameter (inf: not determined)
    max_correlation: float              # largest |ρ| over the pairs (0 for one parameter)
    pair: tuple[str, str] | None        # the pair with that correlation
    excited: tuple[bool, ...]

    @property
    def identifiable(self) -> bool:
        return all(self.excited) and self.max_correlation <= CORRELATION_LIMIT


@dataclass(frozen=True)
class DesignRow:
    scenario: str
    duration_s: float
    alone: Identifiability
    combined: Identifiability           # the data plus this exertion


@dataclass(frozen=True)
class Design:
    data: Identifiability
    rows: tuple[DesignRow, ...]
    recommended: str | None             # the exertion to add (None: none separates them)
    noise_known: bool = True            # weights are 1/σ from a fit (else the standard errors mean nothing)

    def summary(self, params: Sequence[FreeParameter]) -> str:
        """One paragraph: what the data leave open and what to measure next."""
        if self.data.identifiable:
            head = "Every free parameter is identifiable from this data."
        elif not all(self.data.excited):
            dead = [p.name for p, e in zip(params, self.data.excited, strict=True) if not e]
            head = f"The data do not excite {', '.join(dead)}."
        else:
            assert self.data.pair is not None
            head = (f"The data do not separate {self.data.pair[0]} and {self.data.pair[1]} "
                    f"(correlation {self.data.max_correlation:.4f}).")
        if self.recommended is None:
            return head + " No exertion of config/scenarios separates them with the measured signals."
        row = next(r for r in self.rows if r.scenario == self.recommended)
        verb = "Adding" if not self.data.identifiable else "To narrow them further, add"
        text = (f"{head} {verb} the exertion '{row.scenario}' ({row.duration_s:g} s, config/scenarios/"
                f"{row.scenario}.yaml): with it the largest correlation would be {row.combined.max_correlation:.3f}")
        if not self.noise_known:
            return text + "."
        return (text + " and the standard errors " +
                ", ".join(f"{p.name} {100 * s:.3g} %" for p, s in zip(params, row.combined.relative_se, strict=True))
                + " of the values.")


def identifiability(fisher: Array, values: Sequence[float], names: Sequence[str],
                    column_rms: Array) -> Identifiability:
    """Predicted relative SEs and the largest correlation of the information matrix ``fisher``."""
    excited = tuple(bool(r > EXCITATION_LIMIT) for r in column_rms)
    p = len(values)
    cov = np.linalg.pinv(fisher, rcond=1e-15)
    se = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    rel = tuple(float(s / abs(v)) if e else float("inf") for s, v, e in zip(se, values, excited, strict=True))
    best, pair = 0.0, None
    for i in range(p):
        for j in range(i + 1, p):
            c = abs(cov[i, j]) / (se[i] * se[j]) if se[i] > 0 and se[j] > 0 else 1.0
            if c > best:
                best, pair = float(min(c, 1.0)), (names[i], names[j])
    return Identifiability(rel, best, pair, excited)


def _information(base: Chain, params: Sequence[FreeParameter], values: Sequence[float], data: FitData,
                 weights: Mapping[Signal, float]) -> tuple[Array, Array]:
    """(JᵀJ, RMS of each relative column in units of the signals' RMS) of ``data`` with ``weights``."""
    sen = sensitivity(base, params, values, data)
    blocks, rel = [], []
    for s, w in weights.items():
        m = data.informative(s)
        if m.any():
            blocks.append(sen.jacobian[s][m] * w)
            rms = float(np.sqrt(np.mean(sen.values[s][m] ** 2)))
            rel.append(sen.jacobian[s][m] * np.asarray(values) / (rms if rms > 0 else 1.0))
    p = len(params)
    if not blocks:
        return np.zeros((p, p)), np.zeros(p)
    j = np.vstack(blocks)
    col = np.sqrt(np.mean(np.vstack(rel) ** 2, axis=0))
    return j.T @ j, col


def _scenario_data(scenario: Scenario, rate_hz: float, signals: Sequence[Signal]) -> FitData:
    smp = scenario.sample(rate_hz)
    drive = np.array([d is Drive.DISPLACEMENT for d in smp.drive], dtype=np.int8)
    zeros = {s: np.zeros(smp.steps) for s in signals}
    return from_steps(scenario.name, "scenario", rate_hz, drive, smp.external_force, smp.activation,
                      smp.insertion_displacement, smp.reset, np.arange(smp.steps), zeros)


def design(base: Chain, params: Sequence[FreeParameter], values: Sequence[float], data: FitData,
           weights: Mapping[Signal, float], scenarios: Sequence[str] | None = None, noise_known: bool = True) -> Design:
    """Identifiability of ``params`` from ``data`` and from each scenario, alone and added to the data.

    ``weights``: 1/σ per signal (``Fit.weights``); ``noise_known=False`` for any other scale (the
    correlations still hold, the standard errors are then left out of the summary)."""
    names = [p.name for p in params]
    f_data, col_data = _information(base, params, values, data, weights)
    ident_data = identifiability(f_data, values, names, col_data)
    rows = []
    for name in scenarios or scenario_names():
        scn = Scenario.load(name)
        f_s, col_s = _information(base, params, values, _scenario_data(scn, data.rate_hz, list(weights)), weights)
        rows.append(DesignRow(name, scn.duration, identifiability(f_s, values, names, col_s),
                              identifiability(f_data + f_s, values, names, np.maximum(col_data, col_s))))
    good = [r for r in rows if r.combined.identifiable]
    recommended = None
    if good:
        # per unit of experiment time: SE x sqrt(duration) (a repeated exertion shrinks SE as 1/sqrt(time))
        recommended = min(good, key=lambda r: (max(r.combined.relative_se) * np.sqrt(r.duration_s),
                                               r.duration_s)).scenario
    return Design(ident_data, tuple(rows), recommended, noise_known)
