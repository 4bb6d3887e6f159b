"""Offline comparison of a muscle node's recording: re-simulate with DES and IDE.

``compare_bag`` rebuilds the chain and step rate from the bag's ``muscle_ros`` metadata,
feeds the recorded ``applied_input`` (the inputs every step used, in step order) to a DES
and an IDE stepper, and reports the differences of both to the recorded outputs and to
each other (max over time, and the study's relative error (DES - IDE)/DES·100 % at the
last sample of every stretch of constant inputs, i.e. the static states).  It returns a
JSON-able dict; ``plot_bag_comparison`` draws surface-point displacements and forces for
both solvers and their difference.  A muscle group recording (metadata kind 'group') is
handed to ``group_compare``; the replay of applied inputs both share is ``resim``.
Numerics via muscle_ros.model only; no rclpy.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..recording.errors import RecordingError
from .errors import CompareError
from ..recording.reader import BagReader
from .core import clean, find_topic, json_field, metrics, resimulate, static_segments, stamp_values

__all__ = ["compare_bag", "plot_bag_comparison", "load_comparison", "Comparison"]

OUTPUTS = ("applied_input", "contractile_force", "origin_force", "surface_points")


@dataclass(frozen=True)
class Comparison:
    summary: dict[str, Any]
    t: np.ndarray                 # s since the first recorded step
    applied: np.ndarray           # (N, 5): P_zew, a, x_0 command, drive, step
    recorded: dict[str, np.ndarray]   # p_kurcz (N,), f_origin (N,), x (N, n); NaN where missing
    sim: dict[str, dict[str, np.ndarray]]  # solver -> p_kurcz, f_origin, x


_CACHE: dict[tuple[tuple[str, float], ...], Comparison] = {}


def _topic(reader: BagReader, suffix: str) -> str | None:
    return find_topic(reader, suffix)


def load_comparison(path: "str | os.PathLike[str]") -> Comparison:
    try:
        return _load(Path(path))
    except CompareError:
        raise
    except RecordingError as exc:
        raise CompareError(str(exc)) from None


def _load(path: Path) -> Comparison:
    from ..model import chain_from_dict

    reader = BagReader(path)
    key = tuple((str(p.resolve()), p.stat().st_mtime) for p in reader.mcap_paths)  # every file of a split bag
    if key in _CACHE:
        return _CACHE[key]
    meta = reader.metadata.get("muscle_ros")
    if meta is None:
        raise CompareError(f"{path}: no 'muscle_ros' metadata record; not a muscle node recording "
                           f"(metadata records: {sorted(reader.metadata)})")
    if meta.get("kind") == "group":
        raise CompareError(f"{path}: a muscle group recording; use muscle_ros.resim.group")
    chain = chain_from_dict(json_field(meta, "chain", path))
    params = json_field(meta, "parameters", path)
    rate_hz = float(params.get("rate_hz", 1000.0))
    recorded_solver = str(params.get("solver", "des"))
    topics = {name: _topic(reader, name) for name in OUTPUTS}
    if topics["applied_input"] is None:
        raise CompareError(f"{path}: no applied_input topic; topics are {sorted(reader.topics)}")
    applied_by_stamp = stamp_values(reader, topics["applied_input"], lambda d: np.asarray(d["position"], float))
    stamps = np.array(sorted(applied_by_stamp), dtype=np.int64)
    if len(stamps) == 0:
        raise CompareError(f"{path}: applied_input has no messages")
    applied = np.array([applied_by_stamp[s] for s in stamps])
    if applied.ndim != 2 or applied.shape[1] < 5:
        raise CompareError(f"{path}: applied_input.position must hold 5 values "
                           "(external_force, activation, insertion_displacement, drive, step)")
    n = chain.n
    pk_rec = stamp_values(reader, topics["contractile_force"], lambda d: d["wrench"]["force"]["x"])
    fo_rec = stamp_values(reader, topics["origin_force"], lambda d: d["wrench"]["force"]["x"])
    x_rec = stamp_values(reader, topics["surface_points"], lambda d: np.asarray(d["position"], float))
    N = len(stamps)
    nan_x = np.full(n, np.nan)
    recorded = {
        "p_kurcz": np.array([pk_rec.get(s, np.nan) for s in stamps], float),
        "f_origin": np.array([fo_rec.get(s, np.nan) for s in stamps], float),
        "x": np.array([x_rec.get(s, nan_x) if len(x_rec.get(s, nan_x)) == n else nan_x for s in stamps], float),
    }
    rs = resimulate(chain, rate_hz, applied)
    sim = rs.sim
    t = (stamps - stamps[0]) / 1e9

    def block(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> dict[str, Any]:
        return {q: metrics(a[q], b[q]) for q in ("p_kurcz", "f_origin", "x")}

    segments = static_segments(applied, t, rate_hz, sim)
    summary = {
        "bag": str(path),
        "node": meta.get("node", ""),
        "form": chain.name,
        "n_points": n,
        "rate_hz": rate_hz,
        "recorded_solver": recorded_solver,
        "steps": N,
        "duration_s": float(t[-1]) if N else 0.0,
        "first_step": int(round(applied[0, 4])),
        "resets": rs.resets,
        "missing_steps": rs.missing_steps,
        "recorded_outputs": {q: int(np.isfinite(recorded[q]).all(axis=-1).sum() if recorded[q].ndim > 1
                                    else np.isfinite(recorded[q]).sum()) for q in recorded},
        "des_vs_recorded": block(recorded, sim["des"]),
        "ide_vs_recorded": block(recorded, sim["ide"]),
        "des_vs_ide": block(sim["des"], sim["ide"]),
        "static_states": segments,
        "max_static_rel_error_percent": max((abs(v) for s in segments for v in s["rel_error_percent"].values()),
                                            default=0.0),
    }
    result = Comparison(clean(summary), t, applied, recorded, sim)
    _CACHE.clear()
    _CACHE[key] = result
    return result


def compare_bag(path: "str | os.PathLike[str]") -> dict[str, Any]:
    """JSON-able summary of the DES/IDE re-simulation of a muscle (or muscle group) recording."""
    from .group import compare_group_bag, is_group_bag

    if is_group_bag(path):
        return compare_group_bag(path)
    return load_comparison(path).summary


def plot_bag_comparison(result: "dict[str, Any] | Comparison", png_path: "str | os.PathLike[str]") -> Path:
    """Surface-point displacements and forces over time for both solvers, and their difference
    (a group recording: ``group_compare.plot_group_comparison``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .group import GroupComparison, plot_group_comparison

    if isinstance(result, GroupComparison) or (isinstance(result, dict) and result.get("kind") == "group"):
        return plot_group_comparison(result, png_path)
    cmp = result if isinstance(result, Comparison) else load_comparison(result["bag"])
    s, t = cmp.summary, cmp.t
    des, ide, rec = cmp.sim["des"], cmp.sim["ide"], cmp.recorded
    fig, axes = plt.subplots(3, 1, figsize=(13, 10), sharex=True, constrained_layout=True)
    ax = axes[0]
    colors = plt.cm.viridis(np.linspace(0, 0.9, s["n_points"]))
    for j in range(s["n_points"]):
        ax.plot(t, des["x"][:, j] * 1e3, color=colors[j], lw=1.6, label=f"x{j} DES")
        ax.plot(t, ide["x"][:, j] * 1e3, color="k", lw=0.8, ls="--", label="IDE" if j == 0 else None)
    stride = max(1, len(t) // 60)
    ax.plot(t[::stride], rec["x"][::stride, 0] * 1e3, "o", ms=3, mfc="none", color="tab:red",
            label=f"x0 recorded ({s['recorded_solver'].upper()})")
    ax.set_ylabel("displacement [mm]")
    ax.set_title(f"{s['form']} ({s['n_points']} points) at {s['rate_hz']:g} Hz — recording "
                 f"{'/'.join(Path(s['bag']).parts[-2:])}, node solver {s['recorded_solver'].upper()}")
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.grid(alpha=0.3)
    ax = axes[1]
    ax.plot(t, des["p_kurcz"], color="tab:blue", lw=1.6, label="P_kurcz DES")
    ax.plot(t, ide["p_kurcz"], color="k", lw=0.8, ls="--", label="P_kurcz IDE")
    ax.plot(t, des["f_origin"], color="tab:orange", lw=1.6, label="F_origin DES")
    ax.plot(t, ide["f_origin"], color="k", lw=0.8, ls=":", label="F_origin IDE")
    ax.plot(t[::stride], rec["p_kurcz"][::stride], "o", ms=3, mfc="none", color="tab:red", label="P_kurcz recorded")
    ax.set_ylabel("force [N]")
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.grid(alpha=0.3)
    ax = axes[2]
    floor = 1e-18
    window = max(1, int(round(0.01 * s["rate_hz"])))  # 10 ms envelope keeps exact zeros from hiding the trend

    def envelope(y: np.ndarray) -> np.ndarray:
        y = np.abs(y)
        pad = (-len(y)) % window
        blocks = np.concatenate([y, np.zeros(pad)]).reshape(-1, window).max(axis=1)
        return np.maximum(np.repeat(blocks, window)[: len(y)], floor)

    ax.semilogy(t, envelope(np.max(np.abs(des["x"] - ide["x"]), axis=1)), label="max_j |x_j DES − IDE| [m]",
                color="tab:green")
    ax.semilogy(t, envelope(des["p_kurcz"] - ide["p_kurcz"]), label="|P_kurcz DES − IDE| [N]", color="tab:blue")
    ax.semilogy(t, envelope(des["f_origin"] - ide["f_origin"]), label="|F_origin DES − IDE| [N]",
                color="tab:orange")
    ax.set_ylabel("|DES − IDE|, max per 10 ms\n(exact 0 drawn at 1e-18)")
    ax.set_xlabel("time since the first recorded step [s]")
    worst = float(s["max_static_rel_error_percent"])
    ax.set_title(f"DES vs IDE: max rel. static error {worst:.2e} %, "
                 f"max |ΔP_kurcz| {float(s['des_vs_ide']['p_kurcz']['max_abs']):.2e} N", fontsize=10)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.grid(alpha=0.3, which="both")
    out = Path(png_path)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
