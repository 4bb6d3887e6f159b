"""What a fit says, as text, JSON, a custom chain YAML and a plot of data vs fit with residuals."""

from __future__ import annotations

import math
import os
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ...model import Chain
from .data import FitData
from .design import Design
from .solve import CORRELATION_LIMIT, Fit

__all__ = ["to_json", "to_text", "chain_yaml", "write_chain", "plot_fit"]


def _num(x: float) -> Any:
    return x if math.isfinite(x) else str(x)


def _design_json(design: Design, fit: Fit) -> dict[str, Any]:
    def ident(i: Any) -> dict[str, Any]:
        return {"identifiable": i.identifiable, "max_correlation": i.max_correlation,
                "pair": list(i.pair) if i.pair else None,
                "relative_se": {p.name: _num(v) for p, v in zip(fit.params, i.relative_se, strict=True)},
                "excited": {p.name: e for p, e in zip(fit.params, i.excited, strict=True)}}

    return {"data": ident(design.data), "recommended": design.recommended, "summary": design.summary(fit.params),
            "scenarios": [{"scenario": r.scenario, "duration_s": r.duration_s, "alone": ident(r.alone),
                           "with_data": ident(r.combined)} for r in design.rows]}


def to_json(fit: Fit, data: FitData, design: Design | None = None, out: str | None = None) -> dict[str, Any]:
    d: dict[str, Any] = {
        "data": {"source": data.source, "kind": data.kind, "muscle": data.muscle, "rate_hz": data.rate_hz,
                 "steps": data.steps, "duration_s": data.duration_s, "resets": int(data.reset.sum()),
                 "recorded_chain": data.chain.name if data.chain else None},
        "start_form": fit.base.name,
        "solver": "des",
        "jacobian": fit.jacobian.value,
        "parameters": [{"name": e.name, "unit": e.unit, "start": e.start, "value": e.value, "se": e.se,
                        "relative_se": _num(e.relative_se), "ci95": [e.ci_low, e.ci_high]} for e in fit.estimates],
        "correlation": {"names": [p.name for p in fit.params], "matrix": fit.correlation.tolist()},
        "residuals": [{"signal": s.signal.value, "unit": s.signal.unit, "samples": s.samples, "data_rms": s.data_rms,
                       "rms": s.residual_rms, "lag1_autocorrelation": s.lag1_autocorrelation,
                       "ljung_box_q": s.ljung_box_q, "ljung_box_p": s.ljung_box_p, "white": s.white,
                       "rounding_level": s.rounding_level} for s in fit.signals],
        "dof": fit.dof,
        "evaluations": fit.iterations,
        "jacobian_evaluations": fit.jacobian_evaluations,
        "seconds": fit.seconds,
        "optimizer": fit.status,
        "warnings": list(fit.warnings),
        "chain": chain_dict(fit.chain),
    }
    if out:
        d["chain_yaml"] = out
    if design is not None:
        d["design"] = _design_json(design, fit)
    return d


def to_text(fit: Fit, data: FitData, design: Design | None = None, out: str | None = None) -> str:
    lines = [f"fit of {data.source} ({data.kind}{', muscle ' + data.muscle if data.muscle else ''}): "
             f"{data.steps} steps at {data.rate_hz:g} Hz ({data.duration_s:g} s, {int(data.reset.sum())} resets); "
             f"start {fit.base.name}, DES, {fit.jacobian.value} Jacobian, {fit.iterations} simulations + "
             f"{fit.jacobian_evaluations} Jacobians, "
             f"{fit.seconds:.2f} s",
             "",
             f"  {'parameter':<20} {'start':>12} {'value':>16} {'std error':>11} {'rel':>9}   95 % interval"]
    for e in fit.estimates:
        lines.append(f"  {e.name + ' [' + e.unit + ']':<20} {e.start:>12.6g} {e.value:>16.10g} {e.se:>11.3g} "
                     f"{100 * e.relative_se:>8.2g}%   [{e.ci_low:.8g}, {e.ci_high:.8g}]")
    lines += ["", "  residuals (model - data) per signal:"]
    for s in fit.signals:
        if s.rounding_level:
            verdict = "at rounding level (noise-free data; whiteness not meaningful)"
        else:
            verdict = "white" if s.white else "NOT white"
            verdict += f" (Ljung-Box p = {s.ljung_box_p:.3g}, lag-1 autocorrelation {s.lag1_autocorrelation:+.3f})"
        lines.append(f"    {s.signal.value:<9} {s.samples:>7} samples  RMS {s.residual_rms:.4g} {s.signal.unit} "
                     f"(data RMS {s.data_rms:.4g})  {verdict}")
    if len(fit.params) > 1:
        names = [p.name for p in fit.params]
        width = max(len(n) for n in names)
        lines += ["", f"  correlation (|rho| > {CORRELATION_LIMIT}: not separately identifiable):"]
        for n, row in zip(names, fit.correlation, strict=True):
            lines.append(f"    {n:<{width}} " + " ".join(f"{v:+8.4f}" for v in row))
    if fit.warnings:
        lines += [""] + [f"  warning: {w}" for w in fit.warnings]
    if design is not None:
        lines += ["", "  design (which exertion of config/scenarios determines the free parameters):"]
        lines.append(f"    {'exertion':<22} {'s':>4} {'alone: max|rho|':>16} {'with data: max|rho|':>20}  "
                     "with data: relative SE")
        for r in design.rows:
            rel = ", ".join(f"{100 * v:.2g}%" for v in r.combined.relative_se)
            alone = f"{r.alone.max_correlation:.4f}" if all(r.alone.excited) else "not excited"
            lines.append(f"    {r.scenario:<22} {r.duration_s:>4g} {alone:>16} {r.combined.max_correlation:>20.4f}  "
                         f"{rel}")
        lines.append("    " + design.summary(fit.params))
    if out:
        lines += ["", f"  fitted chain written to {out} (use it wherever a form name goes)"]
    return "\n".join(lines)


def _plain(x: Fraction) -> float | int:
    f = float(x)
    return int(f) if f.is_integer() and abs(f) < 2 ** 53 else f


def chain_dict(chain: Chain) -> dict[str, Any]:
    """A custom chain mapping (``model.chain_from_dict`` reads it back) with plain numbers."""
    d: dict[str, Any] = {"name": chain.name, "masses": [_plain(m) for m in chain.masses_exact],
                         "stiffness": [_plain(k) for k in chain.stiffness_exact],
                         "damping_factor": _plain(chain.damping_exact), "contractile": list(chain.contractile),
                         "max_internal_force": chain.max_internal_force}
    total = sum((chain.masses_exact[j] for j in chain.contractile), Fraction(0))
    if chain.contractile and any(w != chain.masses_exact[j] / total
                                 for j, w in zip(chain.contractile, chain.weights_exact, strict=True)):
        d["weights"] = [_plain(w) for w in chain.weights_exact]
    return d


def chain_yaml(fit: Fit, data: FitData) -> str:
    head = [f"# Fitted by `muscle-ros fit` from {data.source} ({data.steps} steps at {data.rate_hz:g} Hz),",
            f"# starting from {fit.base.name}; free: {', '.join(p.name for p in fit.params)}."]
    for e in fit.estimates:
        head.append(f"#   {e.name} = {e.value:.10g} {e.unit} +- {e.se:.3g} (95 % [{e.ci_low:.8g}, {e.ci_high:.8g}])")
    head.append("# A custom chain: pass this file wherever a form name goes (simulate, info, compare, node, group).")
    return "\n".join(head) + "\n" + yaml.safe_dump(chain_dict(fit.chain), sort_keys=False)


def write_chain(fit: Fit, data: FitData, path: "str | os.PathLike[str]") -> Path:
    p = Path(path)
    p.write_text(chain_yaml(fit, data))
    return p


def plot_fit(fit: Fit, data: FitData, path: "str | os.PathLike[str]") -> Path:
    """Per fitted signal: data and fit over time (top), residuals (bottom)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sigs = [s.signal for s in fit.signals]
    fig, axes = plt.subplots(2 * len(sigs), 1, figsize=(10, 3.2 * len(sigs) + 1), sharex=True, squeeze=False,
                             gridspec_kw={"height_ratios": [2, 1] * len(sigs)})
    t = data.t
    for k, s in enumerate(sigs):
        sf = fit.signals[k]
        m = data.informative(s)
        meas = np.where(m, data.measured[s], np.nan)
        pred = np.where(m, fit.prediction[s], np.nan)
        top, bot = axes[2 * k, 0], axes[2 * k + 1, 0]
        top.plot(t, meas, ".", ms=1.5, color="0.35", label="data")
        top.plot(t, pred, "-", lw=1.0, color="C3", label=f"fit ({fit.chain.name})")
        top.set_ylabel(f"{s.value} [{s.unit}]")
        top.legend(loc="best", fontsize=8)
        top.grid(alpha=0.3)
        bot.plot(t, pred - meas, ".", ms=1.5, color="C0")
        bot.axhline(0.0, color="k", lw=0.6)
        bot.set_ylabel(f"residual [{s.unit}]")
        bot.set_title(f"RMS {sf.residual_rms:.3g} {s.unit}" +
                      ("" if sf.rounding_level else f", Ljung-Box p = {sf.ljung_box_p:.2g}"), fontsize=8, loc="right")
        bot.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("t [s]")
    est = "; ".join(f"{e.name} = {e.value:.6g} ± {e.se:.2g} {e.unit}" for e in fit.estimates)
    fig.suptitle(f"{Path(data.source).name}: fit from {fit.base.name}\n{est}", fontsize=9)
    fig.tight_layout()
    p = Path(path)
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return p
