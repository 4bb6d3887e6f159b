"""Shared by the single-muscle and the group bag comparison: replaying applied inputs offline.

``resimulate`` feeds one muscle's recorded ``applied_input`` rows (external_force,
activation, insertion_displacement, drive code, step index; in step order) to a DES
and an IDE ``Stepper``: a step index that does not increase is a reset, a step index
that jumps holds the row's inputs over the steps that were not recorded.
``resimulate_group`` does the same for the m muscles of a group recording with one
``BatchStepper`` per solver (bitwise equal to the Steppers; one batched step per recorded
tick), falling back to ``resimulate`` per muscle when the muscles lost different ticks.
``static_segments`` picks the last sample of every stretch of constant inputs (the
static states of the study's error measure).  Plus the bag helpers both use.
Numerics via muscle_ros.model only; no rclpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterator, Sequence

import numpy as np

from ..recording.cdr_decode import decode_cdr
from ..recording.errors import RecordingError
from ..recording.node_record import json_value
from .errors import CompareError
from ..recording.reader import BagReader

__all__ = ["FORCE_FLOOR", "LENGTHS", "MIN_SEGMENT_S", "SOLVERS", "Metrics", "Resimulation", "activation_check",
           "add_lengths", "resimulate", "resimulate_activation", "resimulate_group", "static_segments", "metrics",
           "clean", "json_field", "stamp_values", "stamped_messages", "find_topic", "finite_counts", "solver_blocks",
           "worst_static"]

MIN_SEGMENT_S = 0.2
FORCE_FLOOR = 1e-12           # x F_max: a static force below it is round-off (static_segments)
SOLVERS = ("des", "ide")


@dataclass(frozen=True)
class Resimulation:
    sim: dict[str, dict[str, np.ndarray]]   # solver -> p_kurcz (N,), f_origin (N,), x, v, element_force (N, n)
    resets: int
    missing_steps: int


def resimulate(chain: Any, rate_hz: float, applied: np.ndarray) -> Resimulation:
    """DES and IDE outputs after each of the N applied-input rows (N x 5) of one muscle."""
    from ..model import Drive, make_stepper

    steppers = {s: make_stepper(chain, s, rate_hz) for s in SOLVERS}
    N, n = len(applied), chain.n
    sim = {s: {"p_kurcz": np.empty(N), "f_origin": np.empty(N), "x": np.empty((N, n)), "v": np.empty((N, n)),
               "element_force": np.empty((N, n))} for s in steppers}
    resets = gaps = 0
    prev = 0
    for k in range(N):
        pz, a, xc, drv, step = applied[k, :5]
        step_i = int(round(step))
        drive = Drive.FORCE if drv < 0.5 else Drive.DISPLACEMENT
        if k and step_i <= prev:
            resets += 1
            for st in steppers.values():
                st.reset()
            prev = 0
        missing = step_i - prev - 1 if k else 0
        if missing > 0:  # steps whose applied_input was not recorded: hold these inputs over them
            gaps += missing
        for name, st in steppers.items():
            for _ in range(max(missing, 0) + 1):
                st.step(pz, a, xc, drive)
            out = sim[name]
            out["p_kurcz"][k] = st.p_kurcz
            out["f_origin"][k] = st.f_origin
            out["x"][k] = st.x
            out["v"][k] = st.v
            out["element_force"][k] = st.element_force
        prev = step_i
    return Resimulation(sim, resets, gaps)


def resimulate_activation(params: Any, rate_hz: float, excitation: np.ndarray, steps: np.ndarray) -> np.ndarray:
    """The activation a first_order muscle's dynamics (``params``: signals.ActivationParams) gives
    for recorded excitations ``excitation`` (N,) at the step indices ``steps`` (N,): a step index
    that does not increase is a reset (back to a = 0), one that jumps holds the row's u over the
    steps not recorded, as ``resimulate`` does for the model.  The same ``ActivationDynamics`` the
    node runs, so an exact recording is reproduced bit for bit."""
    from ..signals.activation import ActivationDynamics

    dyn = ActivationDynamics([params], rate_hz)
    out = np.empty(len(excitation))
    u = np.zeros(1)
    prev = 0
    for k in range(len(excitation)):
        step_i = int(round(float(steps[k])))
        if k and step_i <= prev:
            dyn.reset()
            prev = 0
        missing = step_i - prev - 1 if k else 0
        u[0] = excitation[k]
        for _ in range(max(missing, 0) + 1):
            dyn.step(u)
        out[k] = dyn.activation[0]
        prev = step_i
    return out


def activation_check(parameters: dict[str, Any], rate_hz: float, applied: np.ndarray) -> dict[str, Any] | None:
    """For a muscle with activation_dynamics first_order and an excitation column (applied_input's
    sixth): the recorded activation against ``resimulate_activation`` of the recorded excitation
    (``metrics``; 0 on an exact recording).  None otherwise (no dynamics, or a bag from before them)."""
    from ..signals.activation import ActivationKind, ActivationParams

    kind = str(parameters.get("activation_dynamics", ActivationKind.NONE.value))
    if kind != ActivationKind.FIRST_ORDER.value or applied.shape[1] < 6:
        return None
    ap = ActivationParams(ActivationKind.FIRST_ORDER,
                          float(parameters.get("activation_time_constant", 0.010)),
                          float(parameters.get("deactivation_time_constant", 0.040)),
                          float(parameters.get("activation_shape_factor", 0.0)))
    a = resimulate_activation(ap, rate_hz, applied[:, 5], applied[:, 4])
    return {"activation_dynamics": kind, "activation_vs_excitation": metrics(applied[:, 1], a)}


def resimulate_group(chains: Sequence[Any], rate_hz: float, applied: np.ndarray) -> list[Resimulation]:
    """``resimulate`` for every muscle of ``applied`` (N x m x 5), batched."""
    from ..model.batch import BatchStepper

    N, m = applied.shape[0], applied.shape[1]
    steps = np.rint(applied[:, :, 4]).astype(np.int64)
    reset = np.zeros((N, m), dtype=bool)
    reset[1:] = steps[1:] <= steps[:-1]
    missing = np.zeros((N, m), dtype=np.int64)
    missing[1:] = steps[1:] - np.where(reset[1:], 0, steps[:-1]) - 1
    if np.any(missing.min(axis=1) != missing.max(axis=1)):     # muscles lost different ticks: one by one
        return [resimulate(c, rate_hz, applied[:, i, :]) for i, c in enumerate(chains)]
    extra: list[int] = [int(e) for e in np.maximum(missing[:, 0], 0)]
    ext, act, xcmd = (np.ascontiguousarray(applied[:, :, k]) for k in range(3))
    drive = np.where(applied[:, :, 3] < 0.5, 0, 1).astype(np.int8)
    any_reset: list[bool] = [bool(r.any()) for r in reset]
    offsets = np.concatenate([[0], np.cumsum([c.n for c in chains])]).astype(np.intp)
    total = int(offsets[-1])
    sims: dict[str, dict[str, np.ndarray]] = {}
    for solver in SOLVERS:
        b = BatchStepper.build(chains, [solver] * m, rate_hz)
        out = {"p_kurcz": np.empty((N, m)), "f_origin": np.empty((N, m)), "x": np.empty((N, total)),
               "v": np.empty((N, total)), "element_force": np.empty((N, total))}
        for k in range(N):
            if any_reset[k]:
                b.reset(reset[k])
            for _ in range(int(extra[k]) + 1):
                b.step(ext[k], act[k], xcmd[k], drive[k])
            out["p_kurcz"][k] = b.p_kurcz
            out["f_origin"][k] = b.f_origin
            out["x"][k] = b.surface_x
            out["v"][k] = b.surface_v
            out["element_force"][k] = b.surface_f
        sims[solver] = out
    result = []
    for i in range(m):
        lo, hi = int(offsets[i]), int(offsets[i + 1])
        sim = {s: {"p_kurcz": q["p_kurcz"][:, i].copy(), "f_origin": q["f_origin"][:, i].copy(),
                   "x": q["x"][:, lo:hi].copy(), "v": q["v"][:, lo:hi].copy(),
                   "element_force": q["element_force"][:, lo:hi].copy()} for s, q in sims.items()}
        result.append(Resimulation(sim, int(reset[:, i].sum()), int(np.maximum(missing[:, i], 0).sum())))
    return result


def static_segments(applied: np.ndarray, t: np.ndarray, rate_hz: float,
                    sim: dict[str, dict[str, np.ndarray]], force_floor: float = 0.0) -> list[dict[str, Any]]:
    """DES vs IDE at the last sample of every stretch of constant inputs lasting >= MIN_SEGMENT_S.
    ``force_floor``: forces both solvers put at or below it are zero (round-off of an unloaded
    state, where a relative error is noise: -8.7e-19 N against -4.3e-19 N would read 50 %)."""
    from ..model.compare import relative_error_percent

    def force_percent(des: float, ide: float) -> float:
        if abs(des) <= force_floor and abs(ide) <= force_floor:
            return 0.0
        return relative_error_percent(des, ide)

    N = len(applied)
    change = np.any(np.diff(applied[:, :4], axis=0) != 0, axis=1)
    ends = [int(e) for e in np.nonzero(change)[0]] + [N - 1]
    segments = []
    start = 0
    d, i = sim["des"], sim["ide"]
    for e in ends:
        if (e - start + 1) / rate_hz >= MIN_SEGMENT_S:
            segments.append({
                "t_end_s": float(t[e]),
                "inputs": {"external_force": float(applied[e, 0]), "activation": float(applied[e, 1]),
                           "insertion_displacement": float(applied[e, 2]),
                           "drive": "force" if applied[e, 3] < 0.5 else "displacement"},
                "des": {"p_kurcz": float(d["p_kurcz"][e]), "f_origin": float(d["f_origin"][e]),
                        "x0": float(d["x"][e, 0])},
                "ide": {"p_kurcz": float(i["p_kurcz"][e]), "f_origin": float(i["f_origin"][e]),
                        "x0": float(i["x"][e, 0])},
                "rel_error_percent": {
                    "p_kurcz": force_percent(float(d["p_kurcz"][e]), float(i["p_kurcz"][e])),
                    "f_origin": force_percent(float(d["f_origin"][e]), float(i["f_origin"][e])),
                    "x0": relative_error_percent(float(d["x"][e, 0]), float(i["x"][e, 0])),
                },
            })
        start = e + 1
    return segments


def metrics(a: np.ndarray, b: np.ndarray) -> dict[str, float]:
    """max |a - b| and that over max |a|, over the samples where both are finite."""
    diff = a - b
    if diff.size and np.isfinite(diff).all():     # both finite everywhere (NaN and inf carry into diff)
        d, scale = float(np.max(np.abs(diff))), float(np.max(np.abs(a)))
    else:
        ok = np.isfinite(a) & np.isfinite(b)
        if not ok.any():
            return {"max_abs": float("nan"), "max_rel": float("nan")}
        d, scale = float(np.max(np.abs(a[ok] - b[ok]))), float(np.max(np.abs(a[ok])))
    return {"max_abs": d, "max_rel": d / scale if scale > 0 else (0.0 if d == 0 else float("inf"))}


def clean(x: Any) -> Any:
    """JSON-safe: NaN/inf as strings."""
    if isinstance(x, float) and not math.isfinite(x):
        return str(x)
    if isinstance(x, dict):
        return {k: clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [clean(v) for v in x]
    return x


def json_field(meta: dict[str, str], key: str, path: Path) -> Any:
    """``recording.node_record.json_value`` as a CompareError naming the bag."""
    try:
        return json_value(meta, key)
    except RecordingError as exc:
        raise CompareError(f"{path}: {exc}") from None


def stamp_values(reader: BagReader, topic: str | None, extract: Callable[[dict[str, Any]], Any]) -> dict[int, Any]:
    """Decoded values of ``topic`` by the tick's stamp: the header stamp (every output of a tick
    carries it), else the publish time (the node's own recording writes the stamp there too;
    ``muscle-ros record`` writes the DDS source time, which differs between topics)."""
    return {key: extract(d) for key, d in stamped_messages(reader, topic)}


def stamped_messages(reader: BagReader, topic: str | None) -> Iterator[tuple[int, dict[str, Any]]]:
    """``(tick stamp, decoded message)`` of every message of ``topic`` in bag order (the stamp as
    ``stamp_values`` takes it); nothing for no topic."""
    if topic is None:
        return
    msgtype = reader.topics[topic].msgtype
    for m in reader.messages([topic]):
        d = decode_cdr(m.data, msgtype)
        st = d.get("header", {}).get("stamp") if isinstance(d, dict) else None
        yield (int(st["sec"]) * 1_000_000_000 + int(st["nanosec"]) if st else m.publish_time), d


def find_topic(reader: BagReader, suffix: str, what: str = "one muscle per bag expected") -> str | None:
    found = [t for t in reader.topics if t == suffix or t.endswith("/" + suffix)]
    if len(found) > 1:
        raise CompareError(f"{reader.path}: several {suffix} topics {found}; {what}")
    return found[0] if found else None


Metrics = dict[str, float]          # max_abs, max_rel (metrics)


def finite_counts(recorded: dict[str, np.ndarray], quantities: tuple[str, ...]) -> dict[str, int]:
    """Per quantity: the ticks with a finite recorded value (all points finite for vectors)."""
    return {q: int(np.isfinite(recorded[q]).all(axis=-1).sum() if recorded[q].ndim > 1
                   else np.isfinite(recorded[q]).sum()) for q in quantities}


def solver_blocks(recorded: dict[str, np.ndarray], sim: dict[str, dict[str, np.ndarray]],
                  quantities: tuple[str, ...]) -> dict[str, dict[str, Metrics]]:
    """des_vs_recorded, ide_vs_recorded and des_vs_ide: quantity -> metrics."""
    def block(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> dict[str, Metrics]:
        return {q: metrics(a[q], b[q]) for q in quantities}

    return {"des_vs_recorded": block(recorded, sim["des"]), "ide_vs_recorded": block(recorded, sim["ide"]),
            "des_vs_ide": block(sim["des"], sim["ide"])}


def worst_static(segments: list[dict[str, Any]]) -> float:
    return max((abs(v) for s in segments for v in s["rel_error_percent"].values()), default=0.0)


LENGTHS = "lengths"     # N x 9: the parts' position, velocity, effort (a bag with a lengths topic)


def add_lengths(chain: Any, sim: dict[str, dict[str, np.ndarray]], recorded: dict[str, np.ndarray]) -> bool:
    """With a recorded lengths topic: every solver's re-simulated parts (model.lengths) into ``sim``."""
    from ..model.lengths import has_lengths, lengths_series

    if LENGTHS not in recorded or not has_lengths(chain):
        return False
    for q in sim.values():
        q[LENGTHS] = lengths_series(chain, q["x"], q["v"], q["element_force"], q["p_kurcz"])
    return True
