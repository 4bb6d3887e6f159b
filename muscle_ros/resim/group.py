"""Offline comparison of a muscle group node's recording (issue 7): every muscle, DES and IDE.

The group node's ``muscle_ros`` metadata holds per muscle its chain, solver, drive and
parameters, and the layout of ``muscles/applied_input`` (JointState, names
``<muscle>/<field>``, m x 5 muscle-major).  Every muscle's applied rows are replayed
through DES and IDE exactly as for a single muscle (drive code, step index, resets,
unrecorded steps; ``resim.resimulate_group``: one BatchStepper per solver) and compared, per muscle, with the
recorded ``muscles/state`` (x_0, v_0, P_kurcz), ``muscles/origin_force`` and
``muscles/surface_points`` (x, v, element force).  ``recorded_vs_resim`` is the
recording against the re-simulation with the muscle's own solver (the node's claim
of exactness); ``des_vs_ide`` is the solver difference.  Numerics via
muscle_ros.model only; no rclpy.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..recording.errors import RecordingError
from ..recording.node_record import GROUP_KIND, METADATA_NAME, MetaKey
from .errors import CompareError
from ..recording.reader import BagReader
from .core import (Resimulation, clean, find_topic, json_field, metrics, resimulate, resimulate_group, stamp_values,
                    static_segments)

__all__ = ["GroupComparison", "QUANTITIES", "compare_group_bag", "is_group_bag", "load_group_comparison",
           "plot_group_comparison"]

APPLIED_FIELDS = ("external_force", "activation", "insertion_displacement", "drive", "step")
QUANTITIES = ("x0", "v0", "p_kurcz", "f_origin", "x", "v", "element_force")
_WHAT = "one muscle group per bag expected"


@dataclass(frozen=True)
class GroupComparison:
    summary: dict[str, Any]
    names: tuple[str, ...]
    t: np.ndarray                                   # s since the first recorded tick
    applied: np.ndarray                             # (N, m, 5)
    recorded: tuple[dict[str, np.ndarray], ...]     # per muscle: QUANTITIES, NaN where missing
    sim: tuple[dict[str, dict[str, np.ndarray]], ...]   # per muscle: solver -> QUANTITIES


def is_group_bag(path: "str | os.PathLike[str]") -> bool:
    try:
        meta = BagReader(path).metadata.get(METADATA_NAME) or {}
    except RecordingError:
        return False
    return meta.get(MetaKey.KIND) == GROUP_KIND


def _rows(names: list[str], layout: list[str], what: str, path: Path) -> np.ndarray:
    """Index of every layout entry in a message's ``name`` list."""
    where = {nm: k for k, nm in enumerate(names)}
    missing = [nm for nm in layout if nm not in where]
    if missing:
        raise CompareError(f"{path}: {what} names lack {missing[:5]} (has {names[:5]}...)")
    return np.array([where[nm] for nm in layout], dtype=np.intp)


def load_group_comparison(path: "str | os.PathLike[str]", *, batched: bool = True) -> GroupComparison:
    """``batched=False`` re-simulates every muscle with its own single-muscle Steppers instead."""
    try:
        return _load(Path(path), batched)
    except CompareError:
        raise
    except RecordingError as exc:
        raise CompareError(str(exc)) from None


def _load(path: Path, batched: bool) -> GroupComparison:
    from ..model import chain_from_dict

    reader = BagReader(path)
    meta = reader.metadata.get(METADATA_NAME)
    if meta is None or meta.get(MetaKey.KIND) != GROUP_KIND:
        raise CompareError(f"{path}: not a muscle group recording (metadata muscle_ros.kind must be 'group')")
    muscles = json_field(meta, MetaKey.MUSCLES, path)
    layout = json_field(meta, MetaKey.APPLIED_INPUT_LAYOUT, path)
    rate_hz = float(json_field(meta, MetaKey.RATE_HZ, path))
    names = [str(mu["name"]) for mu in muscles]
    if list(layout.get("rows", [])) != names or tuple(layout.get("columns", ())) != APPLIED_FIELDS:
        raise CompareError(f"{path}: applied_input_layout {layout} does not match the muscles {names} "
                           f"x {list(APPLIED_FIELDS)}")
    chains = [chain_from_dict(mu["chain"]) for mu in muscles]
    m = len(names)
    topics = {r: find_topic(reader, f"muscles/{r}", _WHAT)
              for r in ("applied_input", "state", "origin_force", "surface_points")}
    if topics["applied_input"] is None:
        raise CompareError(f"{path}: no muscles/applied_input topic; topics are {sorted(reader.topics)}")
    raw = stamp_values(reader, topics["applied_input"], lambda d: (d["name"], d["position"]))
    if not raw:
        raise CompareError(f"{path}: muscles/applied_input has no messages")
    stamps = np.array(sorted(raw), dtype=np.int64)
    want = [f"{nm}/{f}" for nm in names for f in APPLIED_FIELDS]
    idx = _rows(list(raw[int(stamps[0])][0]), want, "muscles/applied_input", path)
    applied = np.array([np.asarray(raw[int(s)][1], float)[idx] for s in stamps]).reshape(len(stamps), m, 5)
    N = len(stamps)
    offsets = np.concatenate([[0], np.cumsum([c.n for c in chains])])
    nan_p = np.full(int(offsets[-1]), np.nan)

    def columns(topic: str | None, fields: tuple[str, ...], layout_names: list[str], width: int) -> list[np.ndarray]:
        vals = stamp_values(reader, topic, lambda d: d)
        out = [np.full((N, width), np.nan) for _ in fields]
        if not vals:
            return out
        order = _rows(list(next(iter(vals.values()))["name"]), layout_names, topic or "", path)
        for k, s in enumerate(stamps):
            d = vals.get(int(s))
            if d is None:
                continue
            for o, f in zip(out, fields, strict=False):
                arr = np.asarray(d[f], float)
                if len(arr) >= width:
                    o[k] = arr[order]
        return out

    x0, v0, pk = columns(topics["state"], ("position", "velocity", "effort"), names, m)
    (fo,) = columns(topics["origin_force"], ("effort",), names, m)
    point_names = [f"{nm}/x{j}" for nm, c in zip(names, chains, strict=False) for j in range(c.n)]
    px, pv, pf = columns(topics["surface_points"], ("position", "velocity", "effort"), point_names, len(nan_p))
    t = (stamps - stamps[0]) / 1e9
    resims: list[Resimulation] = (resimulate_group(chains, rate_hz, applied) if batched else
                                  [resimulate(c, rate_hz, applied[:, i, :]) for i, c in enumerate(chains)])
    recorded, sims, per_muscle = [], [], []
    for i, (mu, chain) in enumerate(zip(muscles, chains, strict=False)):
        lo, hi = int(offsets[i]), int(offsets[i + 1])
        rec = {"x0": x0[:, i], "v0": v0[:, i], "p_kurcz": pk[:, i], "f_origin": fo[:, i],
               "x": px[:, lo:hi], "v": pv[:, lo:hi], "element_force": pf[:, lo:hi]}
        rs = resims[i]
        sim = {s: {**q, "x0": q["x"][:, 0], "v0": q["v"][:, 0]} for s, q in rs.sim.items()}
        solver = str(mu.get("solver", "des"))
        if solver not in sim:
            raise CompareError(f"{path}: muscle {mu['name']!r} has solver {solver!r}; allowed: des, ide")

        def block(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> dict[str, Any]:
            return {q: metrics(a[q], b[q]) for q in QUANTITIES}

        segments = static_segments(applied[:, i, :], t, rate_hz, sim)
        per_muscle.append({
            "name": mu["name"], "form": chain.name, "n_points": chain.n, "solver": solver,
            "drive": mu.get("drive", ""), "first_step": int(round(applied[0, i, 4])),
            "resets": rs.resets, "missing_steps": rs.missing_steps,
            "recorded_outputs": {q: int(np.isfinite(rec[q]).all(axis=-1).sum() if rec[q].ndim > 1
                                        else np.isfinite(rec[q]).sum()) for q in ("p_kurcz", "f_origin", "x")},
            "recorded_vs_resim": block(rec, sim[solver]),
            "des_vs_recorded": block(rec, sim["des"]),
            "ide_vs_recorded": block(rec, sim["ide"]),
            "des_vs_ide": block(sim["des"], sim["ide"]),
            "static_states": segments,
            "max_static_rel_error_percent": max((abs(v) for s in segments for v in s["rel_error_percent"].values()),
                                                default=0.0),
        })
        recorded.append(rec)
        sims.append(sim)

    def worst(key: str) -> float:
        vals = [v["max_rel"] for mu in per_muscle for v in mu[key].values() if np.isfinite(v["max_rel"])]
        return max(vals, default=float("nan"))

    summary = {
        "bag": str(path), "kind": "group", "node": meta.get("node", ""), "muscles": m, "rate_hz": rate_hz,
        "steps": N, "duration_s": float(t[-1]),
        "max_rel_recorded_vs_resim": worst("recorded_vs_resim"), "max_rel_des_vs_ide": worst("des_vs_ide"),
        "per_muscle": per_muscle,
    }
    return GroupComparison(clean(summary), tuple(names), t, applied, tuple(recorded), tuple(sims))


def compare_group_bag(path: "str | os.PathLike[str]") -> dict[str, Any]:
    """JSON-able per-muscle summary of the DES/IDE re-simulation of a group recording."""
    return load_group_comparison(path).summary


def plot_group_comparison(result: "dict[str, Any] | GroupComparison", png_path: "str | os.PathLike[str]") -> Path:
    """Per muscle: P_kurcz recorded and re-simulated; |recorded - re-simulation| and |DES - IDE| over time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cmp = result if isinstance(result, GroupComparison) else load_group_comparison(result["bag"])
    s, t = cmp.summary, cmp.t
    fig, axes = plt.subplots(3, 1, figsize=(13, 10), sharex=True, constrained_layout=True)
    colors = plt.cm.tab10(np.linspace(0, 1, 10))
    stride = max(1, len(t) // 60)
    floor = 1e-18
    for i, (nm, mu) in enumerate(zip(cmp.names, s["per_muscle"], strict=False)):
        c = colors[i % 10]
        own = cmp.sim[i][mu["solver"]]
        rec = cmp.recorded[i]
        axes[0].plot(t, own["p_kurcz"], color=c, lw=1.4, label=f"{nm} ({mu['form']}, {mu['solver'].upper()})")
        axes[0].plot(t[::stride], rec["p_kurcz"][::stride], "o", ms=3, mfc="none", color=c)
        diff = np.nanmax(np.abs(np.column_stack([rec["x"] - own["x"], rec["p_kurcz"] - own["p_kurcz"]])), axis=1)
        axes[1].semilogy(t, np.maximum(np.nan_to_num(diff, nan=floor), floor), color=c, lw=1.0, label=nm)
        dd = np.max(np.abs(cmp.sim[i]["des"]["x"] - cmp.sim[i]["ide"]["x"]), axis=1)
        axes[2].semilogy(t, np.maximum(dd, floor), color=c, lw=1.0, label=nm)
    axes[0].set_ylabel("P_kurcz [N]\n(line: offline, o: recorded)")
    axes[0].set_title(f"group {s['node']}: {s['muscles']} muscles at {s['rate_hz']:g} Hz, {s['steps']} ticks — "
                      f"{'/'.join(Path(s['bag']).parts[-2:])}")
    axes[1].set_ylabel("max(|Δx_j|, |ΔP_kurcz|)\nrecorded − own solver\n(exact 0 drawn at 1e-18)")
    axes[1].set_title(f"recorded vs offline re-simulation: worst max rel {float(s['max_rel_recorded_vs_resim']):.2e}",
                      fontsize=10)
    axes[2].set_ylabel("max_j |x_j DES − IDE| [m]")
    axes[2].set_title(f"DES vs IDE: worst max rel {float(s['max_rel_des_vs_ide']):.2e}", fontsize=10)
    axes[2].set_xlabel("time since the first recorded tick [s]")
    for ax in axes:
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    out = Path(png_path)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
