"""Plots of bag comparisons (matplotlib PNG): a single muscle's re-simulation, a group's."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from ..plots import Gaps
from .single import Comparison
from .group import GroupComparison

# (muscle_ros.plots.Gaps: NaN between samples further apart than 1.5 tick periods, so lines break at
#  skipped or unrecorded ticks instead of ramping across them)

__all__ = ["bag_comparison_figure", "group_comparison_figure", "plot_bag_comparison", "plot_comparison",
           "plot_group_comparison"]


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_comparison(result: "Comparison | GroupComparison", png_path: "str | os.PathLike[str]") -> Path:
    """The plot of ``compare_bag``'s result, whichever kind of recording it was."""
    if isinstance(result, GroupComparison):
        return plot_group_comparison(result, png_path)
    return plot_bag_comparison(result, png_path)


def plot_bag_comparison(cmp: Comparison, png_path: "str | os.PathLike[str]") -> Path:
    """Surface-point displacements and forces over time for both solvers, and their difference (PNG)."""
    return _save(bag_comparison_figure(cmp), png_path)


def _save(fig: Any, png_path: "str | os.PathLike[str]") -> Path:
    out = Path(png_path)
    fig.savefig(out, dpi=110)
    _pyplot().close(fig)
    return out


def bag_comparison_figure(cmp: Comparison) -> Any:
    """The figure of ``plot_bag_comparison`` (the caller saves and closes it)."""
    plt = _pyplot()
    s, t = cmp.summary, cmp.t
    des, ide, rec = cmp.sim["des"], cmp.sim["ide"], cmp.recorded
    g = Gaps(t, 1.0 / s.rate_hz)
    tg = g.t
    fig, axes = plt.subplots(3, 1, figsize=(13, 10), sharex=True, constrained_layout=True)
    ax = axes[0]
    colors = plt.cm.viridis(np.linspace(0, 0.9, s.n_points))
    for j in range(s.n_points):
        ax.plot(tg, g(des["x"][:, j]) * 1e3, color=colors[j], lw=1.6, label=f"x{j} DES")
        ax.plot(tg, g(ide["x"][:, j]) * 1e3, color="k", lw=0.8, ls="--", label="IDE" if j == 0 else None)
    stride = max(1, len(t) // 60)
    ax.plot(t[::stride], rec["x"][::stride, 0] * 1e3, "o", ms=3, mfc="none", color="tab:red",
            label=f"x0 recorded ({s.recorded_solver.upper()})")
    ax.set_ylabel("displacement [mm]")
    ax.set_title(f"{s.form} ({s.n_points} points) at {s.rate_hz:g} Hz — recording "
                 f"{'/'.join(Path(s.bag).parts[-2:])}, node solver {s.recorded_solver.upper()}"
                 + (f"; {g.count} gaps (ticks without applied_input: lines break)" if g.count else ""))
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.grid(alpha=0.3)
    ax = axes[1]
    ax.plot(tg, g(des["p_kurcz"]), color="tab:blue", lw=1.6, label="P_kurcz DES")
    ax.plot(tg, g(ide["p_kurcz"]), color="k", lw=0.8, ls="--", label="P_kurcz IDE")
    ax.plot(tg, g(des["f_origin"]), color="tab:orange", lw=1.6, label="F_origin DES")
    ax.plot(tg, g(ide["f_origin"]), color="k", lw=0.8, ls=":", label="F_origin IDE")
    ax.plot(t[::stride], rec["p_kurcz"][::stride], "o", ms=3, mfc="none", color="tab:red", label="P_kurcz recorded")
    ax.set_ylabel("force [N]")
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.grid(alpha=0.3)
    ax = axes[2]
    floor = 1e-18
    window = max(1, int(round(0.01 * s.rate_hz)))  # 10 ms envelope keeps exact zeros from hiding the trend

    def envelope(y: np.ndarray) -> np.ndarray:
        y = np.abs(y)
        pad = (-len(y)) % window
        blocks = np.concatenate([y, np.zeros(pad)]).reshape(-1, window).max(axis=1)
        return np.maximum(np.repeat(blocks, window)[: len(y)], floor)

    ax.semilogy(tg, g(envelope(np.max(np.abs(des["x"] - ide["x"]), axis=1))), label="max_j |x_j DES − IDE| [m]",
                color="tab:green")
    ax.semilogy(tg, g(envelope(des["p_kurcz"] - ide["p_kurcz"])), label="|P_kurcz DES − IDE| [N]",
                color="tab:blue")
    ax.semilogy(tg, g(envelope(des["f_origin"] - ide["f_origin"])), label="|F_origin DES − IDE| [N]",
                color="tab:orange")
    ax.set_ylabel("|DES − IDE|, max per 10 ms\n(exact 0 drawn at 1e-18)")
    ax.set_xlabel("time since the first recorded step [s]")
    worst = float(s.max_static_rel_error_percent)
    ax.set_title(f"DES vs IDE: max rel. static error {worst:.2e} %, "
                 f"max |ΔP_kurcz| {float(s.des_vs_ide['p_kurcz']['max_abs']):.2e} N", fontsize=10)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.grid(alpha=0.3, which="both")
    return fig


def plot_group_comparison(cmp: GroupComparison, png_path: "str | os.PathLike[str]") -> Path:
    """Per muscle: P_kurcz recorded and re-simulated; |recorded - re-simulation| and |DES - IDE| over time (PNG)."""
    return _save(group_comparison_figure(cmp), png_path)


def group_comparison_figure(cmp: GroupComparison) -> Any:
    """The figure of ``plot_group_comparison`` (the caller saves and closes it)."""
    plt = _pyplot()
    s, t = cmp.summary, cmp.t
    fig, axes = plt.subplots(3, 1, figsize=(13, 10), sharex=True, constrained_layout=True)
    colors = plt.cm.tab10(np.linspace(0, 1, 10))
    stride = max(1, len(t) // 60)
    floor = 1e-18
    g = Gaps(t, 1.0 / s.rate_hz)
    for i, (nm, mu, _sim) in enumerate(zip(cmp.names, s.per_muscle, cmp.sim, strict=False)):  # those kept
        c = colors[i % 10]
        own = cmp.sim[i][mu.solver]
        rec = cmp.recorded[i]
        axes[0].plot(g.t, g(own["p_kurcz"]), color=c, lw=1.4, label=f"{nm} ({mu.form}, {mu.solver.upper()})")
        axes[0].plot(t[::stride], rec["p_kurcz"][::stride], "o", ms=3, mfc="none", color=c)
        diff = np.nanmax(np.abs(np.column_stack([rec["x"] - own["x"], rec["p_kurcz"] - own["p_kurcz"]])), axis=1)
        axes[1].semilogy(g.t, g(np.maximum(np.nan_to_num(diff, nan=floor), floor)), color=c, lw=1.0, label=nm)
        dd = np.max(np.abs(cmp.sim[i]["des"]["x"] - cmp.sim[i]["ide"]["x"]), axis=1)
        axes[2].semilogy(g.t, g(np.maximum(dd, floor)), color=c, lw=1.0, label=nm)
    axes[0].set_ylabel("P_kurcz [N]\n(line: offline, o: recorded)")
    shown = "" if len(cmp.sim) >= s.muscles else f" (the first {len(cmp.sim)} drawn)"
    axes[0].set_title(f"group {s.node}: {s.muscles} muscles{shown} at {s.rate_hz:g} Hz, {s.steps} ticks — "
                      f"{'/'.join(Path(s.bag).parts[-2:])}"
                      + (f"; {g.count} gaps (lines break)" if g.count else ""))
    axes[1].set_ylabel("max(|Δx_j|, |ΔP_kurcz|)\nrecorded − own solver\n(exact 0 drawn at 1e-18)")
    axes[1].set_title(f"recorded vs offline re-simulation: worst max rel {float(s.max_rel_recorded_vs_resim):.2e}",
                      fontsize=10)
    axes[2].set_ylabel("max_j |x_j DES − IDE| [m]")
    axes[2].set_title(f"DES vs IDE: worst max rel {float(s.max_rel_des_vs_ide):.2e}", fontsize=10)
    axes[2].set_xlabel("time since the first recorded tick [s]")
    for ax in axes:
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return fig
