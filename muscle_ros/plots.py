"""Matplotlib figures of simulations and DES/IDE comparisons (PNG, headless)."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from .model.compare import FormComparison
from .model.simulate import SimulationResult
from .model.types import Drive

__all__ = ["plot_simulation", "plot_static_errors", "mark_phases", "Gaps"]

_FLOOR = 1e-16


class Gaps:
    """Where a sampled series has no samples: a NaN is put between two samples further apart than
    ``factor`` sample periods (``period``; default the median spacing), so a plotted line breaks
    there instead of drawing a straight ramp through ticks that were skipped or not recorded.

        g = Gaps(t, 1 / rate_hz)
        ax.plot(g.t, g(y))            # y: (N,) or (N, k), rows at the times t
    """

    def __init__(self, t: np.ndarray, period: float | None = None, factor: float = 1.5) -> None:
        t = np.asarray(t, dtype=float)
        dt = np.diff(t)
        p = float(period) if period else (float(np.median(dt)) if dt.size else 0.0)
        self.after = np.flatnonzero(dt > factor * p) + 1 if dt.size and p > 0 else np.zeros(0, dtype=np.int64)
        self.t = self(t)

    @property
    def count(self) -> int:
        """How many gaps there are."""
        return int(self.after.size)

    def __call__(self, y: np.ndarray) -> np.ndarray:
        """``y`` (rows at the sample times) with a NaN row at every gap."""
        y = np.asarray(y, dtype=float)
        return np.insert(y, self.after, np.nan, axis=0) if self.after.size else y


def mark_phases(ax: "plt.Axes", t: np.ndarray, phase: np.ndarray, names: Sequence[str], label: bool) -> None:
    """Shade alternate phases and name them along the top of ``ax``."""
    for i, name in enumerate(names):
        idx = np.flatnonzero(phase == i)
        if idx.size == 0:
            continue
        t0, t1 = t[max(idx[0] - 1, 0)], t[idx[-1]]
        if i % 2:
            ax.axvspan(t0, t1, color="0.92", zorder=0)
        if i:
            ax.axvline(t0, color="0.6", lw=0.8, zorder=1)
        if label:
            ax.text((t0 + t1) / 2, 1.02, name, transform=ax.get_xaxis_transform(), ha="center", va="bottom",
                    fontsize=9)


def plot_simulation(results: Sequence[SimulationResult], path: str | Path, title: str | None = None) -> Path:
    """Surface-point displacements, forces and inputs over time; several results overlay
    (e.g. DES solid, IDE dashed)."""
    path = Path(path)
    first = results[0]
    fig, axes = plt.subplots(3, 1, figsize=(13, 9), sharex=True, gridspec_kw={"height_ratios": [3, 2, 1.4]})
    styles = ["-", "--", ":", "-."]
    n = first.x.shape[1]
    colors = plt.cm.viridis(np.linspace(0.0, 0.9, n))
    for r, style in zip(results, styles, strict=False):      # up to four results, one style each
        tag = r.solver.value.upper()
        for j in range(n):
            axes[0].plot(r.t, r.x[:, j] * 1e3, style, color=colors[j], lw=1.3,
                         label=f"x{j} {tag}")
        axes[1].plot(r.t, r.p_kurcz, style, color="C3", lw=3.0, alpha=0.55, label=f"P_kurcz (insertion) {tag}")
        axes[1].plot(r.t, r.f_origin, style, color="C0", lw=1.2, label=f"F_origin {tag}")
    axes[0].set_ylabel("displacement x_j [mm]\n(+ towards origin)")
    axes[1].set_ylabel("force [N]")
    ax2 = axes[2]
    ax2.step(first.t, first.external_force, where="post", color="C2", label="external force P_zew [N]")
    ax2.step(first.t, first.activation * 10, where="post", color="C1", label="activation a × 10")
    disp = np.array([d is Drive.DISPLACEMENT for d in first.drive])
    xcmd = np.where(disp, first.insertion_displacement * 1e3, np.nan)
    ax2.plot(first.t, xcmd, color="C4", label="imposed x0 [mm]")
    ax2.set_ylabel("inputs")
    ax2.set_xlabel("time t [s]")
    for k, ax in enumerate(axes):
        mark_phases(ax, first.t, first.phase, first.phase_names, label=(k == 0))
        ax.grid(True, alpha=0.3)
    for ax in axes:
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    solvers = " vs ".join(r.solver.value.upper() for r in results)
    fig.suptitle(title or f"{first.chain}: {solvers} at {first.rate_hz:g} Hz", y=0.995)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_static_errors(comparisons: Sequence[FormComparison], path: str | Path) -> Path:
    """Bar chart, log scale: |DES − IDE|/|DES| [%] of each phase's static state, per form."""
    path = Path(path)
    phases = list(comparisons[0].phases)
    width = 0.8 / len(phases)
    fig, ax = plt.subplots(figsize=(min(16.0, max(8.0, 0.28 * len(comparisons) + 3)), 6))
    x = np.arange(len(comparisons))
    zeros = 0
    for k, ph in enumerate(phases):
        vals = np.array([abs(c.phases[ph]["error_percent"]) for c in comparisons])
        zeros += int(np.sum(vals == 0.0))
        ax.bar(x + (k - (len(phases) - 1) / 2) * width, np.maximum(vals, _FLOOR), width, label=ph)
    ax.set_yscale("log")
    ax.set_ylim(_FLOOR / 2, max(1e-6, ax.get_ylim()[1]))
    ax.axhline(1e-7, color="C3", ls="--", lw=1, label="requirement 1e-7 %")
    ax.set_xticks(x, [c.form for c in comparisons], rotation=90, fontsize=8)
    ax.set_ylabel("|DES − IDE| / |DES| at phase end [%]")
    note = f"; {zeros} exact zeros drawn at {_FLOOR:g} %" if zeros else ""
    ax.set_title(f"Static-state error of the IDE against the DES, {len(comparisons)} forms{note}")
    ax.legend(ncol=len(phases) + 1, fontsize=8, loc="upper left")
    ax.grid(True, axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
