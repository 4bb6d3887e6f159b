"""Figures of the reproduction report (matplotlib, PNG, headless)."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from ..model.simulate import SimulationResult
from ..plots import mark_phases
from .eigen import RatioRow, Table4
from .precision import FormErrors, Variant, is_rounding, stable_percent
from .study import StudyData
from .transition import Transition

__all__ = ["plot_table4", "plot_table3", "plot_static_errors", "plot_runs", "plot_transitions"]

_MODS = ("A1", "A2", "A3", "B1", "B2", "B3", "C1", "C2", "C3")
_FLOOR = 1e-14


def _save(fig: "plt.Figure", path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def plot_table4(t4: Table4, path: Path) -> Path:
    """Where the eigenvalues of a chain with L = 0.1 K may lie, and the study's slow values."""
    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(13, 5.2))
    th = np.linspace(0, 2 * np.pi, 400)
    for ax in (ax0, ax1):
        ax.plot(-10 + 10 * np.cos(th), 10 * np.sin(th), color="0.6", lw=1.2,
                label="possible complex roots (ω² < 400): circle |s + 10| = 10")
        ax.plot([-40, -10], [0, 0], color="0.3", lw=3, alpha=0.5, label="possible real roots: s < −10 (ω² > 400)")
    for col, marker, name in ((t4.des, "o", "DES"), (t4.ide, "s", "IDE")):
        ax1.plot(col.study.real, col.study.imag, marker, mfc="none", ms=11, mew=1.6, ls="none",
                 color="C3" if name == "DES" else "C1", label=f"study, {name} (Table 4)")
        ax1.plot(col.ours.real, col.ours.imag, marker, ms=5, ls="none",
                 color="C0" if name == "DES" else "C2", label=f"ours, {name}")
    ax0.set_xlim(-24, 2)
    ax0.set_ylim(-11, 11)
    ax0.set_aspect("equal")
    ax0.set_title("s² + 0.1ω²s + ω² = 0: where a root can lie")
    ax1.set_xlim(-10.15, -9.97)
    ax1.set_ylim(-0.018, 0.018)
    ax1.axvline(-10, color="C3", ls=":", lw=1)
    ax1.set_title(f"{t4.form}: the slow cluster (zoom; dotted: Re s = −10)")
    for ax in (ax0, ax1):
        ax.set_xlabel("Re s [1/s]")
        ax.set_ylabel("Im s [1/s]")
        ax.grid(True, alpha=0.3)
    ax1.legend(fontsize=8, loc="upper left")
    ax0.legend(fontsize=8, loc="lower left")
    return _save(fig, path)


def plot_table3(rows: Sequence[RatioRow], path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(14, 5.2))
    x = np.arange(len(rows))
    for i, r in enumerate(rows):
        ax.plot([i - 0.45, i + 0.45], [r.low, r.low], color="0.5", lw=1)
        ax.plot([i - 0.45, i + 0.45], [r.high, r.high], color="0.5", lw=1)
        ax.fill_between([i - 0.45, i + 0.45], r.low, r.high, color="0.88", zorder=0)
    des = np.array([r.des_ratio for r in rows])
    ide = np.array([r.ide_ratio for r in rows])
    out = np.array([not r.des_in_range for r in rows])
    ax.plot(x, des, "o", mfc="none", color="C0", ms=8, label="over the DES eigenvalues")
    ax.plot(x[out], des[out], "x", color="C3", ms=10, mew=2, label="DES ratio outside the Table 3 range")
    ax.plot(x, ide, ".", color="C2", ms=7, label="over the IDE exponents s_i")
    ax.set_yscale("log")
    ax.set_xticks(x, [r.form for r in rows], rotation=90, fontsize=7)
    ax.set_ylabel("max |Re λ| / min |Re λ|")
    ax.set_title(f"Table 3: stiffness ratio against the study's ranges (grey); DES in range "
                 f"{sum(r.des_in_range for r in rows)}/{len(rows)}, "
                 f"IDE {sum(r.ide_in_range for r in rows)}/{len(rows)}")
    ax.legend(fontsize=8, loc="lower left")
    ax.grid(True, axis="y", alpha=0.3)
    return _save(fig, path)


def plot_static_errors(errors: Sequence[FormErrors], study: StudyData, path: Path) -> Path:
    """Per model type, the largest static error of each IDE variant per modification."""
    by_model: dict[str, dict[str, FormErrors]] = {}
    for fe in errors:
        model = "_".join(fe.form.split("_")[:2])
        by_model.setdefault(model, {})[fe.form.split("_")[2]] = fe
    models = [m for m in ("M1_I", "M1_II", "M2_I", "M2_II", "M3_I", "M3_II") if m in by_model]
    fig, axes = plt.subplots(len(models), 1, figsize=(12, 2.6 * len(models)), sharex=True, squeeze=False)
    width = 0.27
    top = 1e12
    for ax, model in zip(axes[:, 0], models, strict=True):
        outcome = study.outcomes.get(model)
        for k, variant in enumerate(Variant):
            vals, div, bound = [], [], []
            for mod in _MODS:
                of_mod = by_model[model].get(mod)
                vr = of_mod.variants.get(variant) if of_mod else None
                vals.append(np.nan if vr is None else
                            (top if vr.diverges else max(stable_percent(vr.max_error_percent, variant, model), _FLOOR)))
                div.append(bool(vr and vr.diverges))
                bound.append(bool(vr and not vr.diverges and is_rounding(vr.max_error_percent, variant, model)))
            xs = np.arange(len(_MODS)) + (k - 1) * width
            colour = f"C{[2, 0, 3][k]}"
            bars = ax.bar(xs, vals, width, color=colour, label=variant.label)
            for b, d, at_bound in zip(bars, div, bound, strict=True):
                if d:
                    b.set_hatch("//")
                    ax.text(b.get_x() + width / 2, 1e8, "div", rotation=90, ha="center", va="center", fontsize=7,
                            color="white")
                elif at_bound:               # an upper bound, not a value: drawn hollow
                    b.set_facecolor("white")
                    b.set_edgecolor(colour)
                    b.set_hatch("..")
        if outcome is not None:
            for i, mod in enumerate(_MODS):
                label = outcome.outcome(mod)
                short = {"divergent": "DIV", "mismatch": "MIS", "large": "LARGE"}.get(label, "")
                if short:
                    ax.text(i, 3e13, short, ha="center", va="bottom", fontsize=8, color="C3", weight="bold")
        ax.set_yscale("log")
        ax.set_ylim(_FLOOR / 3, 1e16)
        ax.axhline(1e-9, color="0.5", ls=":", lw=1, label="1e-9 % (the study's M2 error)")
        ax.set_ylabel(f"{model}\nmax |err| [%]")
        ax.grid(True, axis="y", alpha=0.3)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=9, ncol=4, loc="upper center", bbox_to_anchor=(0.5, 0.925))
    axes[-1, 0].set_xticks(np.arange(len(_MODS)), _MODS)
    fig.suptitle("Static error |DES − IDE|/|DES| [%], worst phase of the complex exertion\nred: the study's "
                 "statement (LARGE error / DIV = divergent / MIS = convergent, not coinciding); hatched 'div': our "
                 "run diverges (bar drawn at 1e12)\nhollow dotted bars: upper bounds — the value is float64 "
                 "rounding below it and depends on the BLAS kernel", fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.89))
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def plot_runs(runs: Sequence[tuple[str, SimulationResult, SimulationResult]], path: Path, what: str,
              ncols: int = 1) -> Path:
    """Panels of DES (solid) and IDE (dashed) runs: ``what`` = "x" (every point) or "force"."""
    rows = int(np.ceil(len(runs) / ncols))
    fig, axes = plt.subplots(rows, ncols, figsize=(7.2 * ncols if ncols > 1 else 13, 3.0 * rows), squeeze=False)
    for ax, (title, des, ide) in zip(axes.ravel()[:len(runs)], runs, strict=True):
        if what == "x":
            n = des.x.shape[1]
            colors = plt.cm.viridis(np.linspace(0.0, 0.9, n))
            for j in range(n):
                ax.plot(des.t, des.x[:, j] * 1e3, "-", color=colors[j], lw=1.3, label=f"x{j}")
                ax.plot(ide.t, ide.x[:, j] * 1e3, "--", color="k", lw=0.6)
            ax.set_ylabel("x_j [mm]")
        else:
            ax.plot(des.t, des.p_kurcz, "-", color="C3", lw=2.2, alpha=0.6, label="P_kurcz (insertion)")
            ax.plot(des.t, des.f_origin, "-", color="C0", lw=1.2, label="F_origin")
            ax.plot(ide.t, ide.p_kurcz, "--", color="k", lw=0.7, label="IDE (dashed)")
            ax.plot(ide.t, ide.f_origin, "--", color="k", lw=0.7)
            ax.set_ylabel("force [N]")
        mark_phases(ax, des.t, des.phase, des.phase_names, label=len(des.phase_names) > 1)
        ax.set_title(title, fontsize=10, pad=14 if len(des.phase_names) > 1 else 4)
        ax.set_xlabel("t [s]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="best", ncol=2)
    for ax in axes.ravel()[len(runs):]:
        ax.set_visible(False)
    return _save(fig, path)


def plot_transitions(transitions: Sequence[Transition], path: Path) -> Path:
    """P_kurcz in the 20 ms after the insertion stops (log time), against its value before."""
    fig, axes = plt.subplots(2, 3, figsize=(14, 7), squeeze=False)
    for ax, tr in zip(axes.ravel()[:len(transitions)], transitions, strict=True):
        t = tr.trace_t[1:]
        ax.semilogx(t * 1e3, tr.trace_p[1:], color="C3", lw=1.6, label="P_kurcz after the stop")
        ax.axhline(tr.values.before, color="0.3", ls="--", lw=1, label=f"before the stop {tr.values.before:.3f} N")
        ax.axhline(tr.values.end, color="C0", ls=":", lw=1.2, label=f"end of hold {tr.values.end:.3f} N")
        if tr.values.at_0plus is not None:
            ax.plot([t[0] * 1e3 / 2], [tr.values.at_0plus], "v", color="C1",
                    label=f"0+ (damper jump) {tr.values.at_0plus:.2f} N")
        ax.set_title(f"{tr.form}: |P| {tr.change(tr.values.end)} "
                     f"({abs(tr.values.end) - abs(tr.values.before):+.3f} N)", fontsize=10)
        ax.set_xlabel("time after the stop [ms] (log)")
        ax.set_ylabel("P_kurcz [N]")
        ax.grid(True, alpha=0.3, which="both")
        ax.legend(fontsize=7, loc="best")
    return _save(fig, path)
