"""Offline comparison of a single muscle node's recording: re-simulate with DES and IDE.

``load_comparison`` rebuilds the chain and step rate from the bag's ``muscle_ros`` metadata,
feeds the recorded ``applied_input`` (the inputs every step used, in step order) to a DES
and an IDE stepper, and reports the differences of both to the recorded outputs and to
each other (max over time, and the study's relative error (DES - IDE)/DES·100 % at the
last sample of every stretch of constant inputs, i.e. the static states).  It returns a
frozen ``Comparison`` (its ``summary`` typed, ``to_json()`` for ``muscle-ros compare --json``,
the time series for ``plots.plot_bag_comparison``).  A muscle group recording (metadata kind
'group') is ``group``'s; ``resim.compare_bag`` picks the one a bag needs; the replay of applied
inputs and the metric helpers both share are ``core``'s.  Numerics via muscle_ros.model only;
no rclpy.
"""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..recording.errors import RecordingError
from ..recording.reader import BagReader
from .core import FORCE_FLOOR, LENGTHS, Metrics, activation_check, add_lengths, clean, finite_counts, find_topic, \
    json_field, resimulate, solver_blocks, stamp_values, static_segments, worst_static
from .errors import CompareError
from ..recording.needs import COMPARED_OUTPUTS, missing_applied_input, missing_metadata

if TYPE_CHECKING:
    from ..model import Chain

__all__ = ["BagSummary", "Comparison", "Recording", "load_comparison", "read_recording"]

OUTPUTS = (*COMPARED_OUTPUTS, LENGTHS)         # lengths: when the bag has the topic
QUANTITIES = ("p_kurcz", "f_origin", "x")


@dataclass(frozen=True)
class BagSummary:
    """What ``muscle-ros compare BAG`` reports of a single-muscle recording (NaN kept as floats;
    ``to_json`` writes them as strings)."""
    bag: str
    node: str
    form: str
    n_points: int
    rate_hz: float
    recorded_solver: str
    steps: int
    duration_s: float
    first_step: int
    resets: int
    missing_steps: int
    recorded_outputs: dict[str, int]          # quantity -> steps with a finite recorded value
    des_vs_recorded: dict[str, Metrics]       # quantity -> metrics
    ide_vs_recorded: dict[str, Metrics]
    des_vs_ide: dict[str, Metrics]
    static_states: list[dict[str, Any]]       # core.static_segments
    max_static_rel_error_percent: float
    # first_order activation dynamics: the recorded activation against the dynamics re-run on the
    # recorded excitation (core.activation_check); None without dynamics or excitation column
    activation: dict[str, Any] | None = None

    def vs_recorded(self, solver: str) -> dict[str, Metrics]:
        """The re-simulation with ``solver`` against the recording."""
        return self.des_vs_recorded if solver == "des" else self.ide_vs_recorded

    def to_json(self) -> dict[str, Any]:
        return dict(clean(asdict(self)))


@dataclass(frozen=True)
class Comparison:
    summary: BagSummary
    t: np.ndarray                 # s since the first recorded step
    applied: np.ndarray           # (N, 5 or 6): P_zew, a, x_0 command, drive, step[, excitation]
    recorded: dict[str, np.ndarray]   # p_kurcz (N,), f_origin (N,), x (N, n); NaN where missing
    sim: dict[str, dict[str, np.ndarray]]  # solver -> p_kurcz, f_origin, x

    def to_json(self) -> dict[str, Any]:
        return self.summary.to_json()


def load_comparison(path: "str | os.PathLike[str]") -> Comparison:
    """The comparison of a single-muscle recording (CompareError for anything else)."""
    try:
        return _load(Path(path))
    except CompareError:
        raise
    except RecordingError as exc:
        raise CompareError(str(exc)) from None


# -- the steps of _load ------------------------------------------------------------------------
def _muscle_metadata(reader: BagReader, path: Path) -> dict[str, str]:
    """The bag's ``muscle_ros`` metadata record, which must be a single muscle's."""
    meta = reader.metadata.get("muscle_ros")
    if meta is None:
        raise CompareError(missing_metadata(path, reader))
    if meta.get("kind") == "group":
        raise CompareError(f"{path}: a muscle group recording; use muscle_ros.resim.group")
    return meta


def _output_topics(reader: BagReader, path: Path, meta: dict[str, str]) -> dict[str, str | None]:
    """The node's output topics in the bag by contract name (applied_input required)."""
    topics = {name: find_topic(reader, name) for name in OUTPUTS}
    if topics["applied_input"] is None:
        raise CompareError(missing_applied_input(path, reader, meta.get("node", ""),
                                                 json_field(meta, "parameters", path), group=False))
    return topics


def _applied_rows(reader: BagReader, topic: str, path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Tick stamps (ns, ascending) and the applied inputs (N x 5) every tick used."""
    by_stamp = stamp_values(reader, topic, lambda d: np.asarray(d["position"], float))
    stamps = np.array(sorted(by_stamp), dtype=np.int64)
    if len(stamps) == 0:
        raise CompareError(f"{path}: applied_input has no messages")
    applied = np.array([by_stamp[s] for s in stamps])
    if applied.ndim != 2 or applied.shape[1] < 5:
        raise CompareError(f"{path}: applied_input.position must hold 5 values "
                           "(external_force, activation, insertion_displacement, drive, step)")
    return stamps, applied


def _recorded_outputs(reader: BagReader, topics: dict[str, str | None], stamps: np.ndarray,
                      n: int) -> dict[str, np.ndarray]:
    """The recorded P_kurcz, F_origin and surface displacements at every tick (NaN where missing)."""
    pk = stamp_values(reader, topics["contractile_force"], lambda d: d["wrench"]["force"]["x"])
    fo = stamp_values(reader, topics["origin_force"], lambda d: d["wrench"]["force"]["x"])
    xs = stamp_values(reader, topics["surface_points"], lambda d: np.asarray(d["position"], float))
    nan_x = np.full(n, np.nan)
    out = {
        "p_kurcz": np.array([pk.get(s, np.nan) for s in stamps], float),
        "f_origin": np.array([fo.get(s, np.nan) for s in stamps], float),
        "x": np.array([xs.get(s, nan_x) if len(xs.get(s, nan_x)) == n else nan_x for s in stamps], float),
    }
    if topics.get(LENGTHS) is not None:       # bags from before the lengths output have none
        ls = stamp_values(reader, topics[LENGTHS], lambda d: np.concatenate(
            [np.asarray(d[f], float) for f in ("position", "velocity", "effort")]))
        nan_l = np.full(9, np.nan)
        out[LENGTHS] = np.array([ls.get(s, nan_l) if len(ls.get(s, nan_l)) == 9 else nan_l for s in stamps], float)
    return out


def _load(path: Path) -> Comparison:
    from ..model import chain_from_dict

    reader = BagReader(path)
    meta = _muscle_metadata(reader, path)
    chain: Chain = chain_from_dict(json_field(meta, "chain", path))
    params = json_field(meta, "parameters", path)
    rate_hz = float(params.get("rate_hz", 1000.0))
    topics = _output_topics(reader, path, meta)
    stamps, applied = _applied_rows(reader, str(topics["applied_input"]), path)
    recorded = _recorded_outputs(reader, topics, stamps, chain.n)
    rs = resimulate(chain, rate_hz, applied)
    quantities = QUANTITIES + ((LENGTHS,) if add_lengths(chain, rs.sim, recorded) else ())
    t = (stamps - stamps[0]) / 1e9
    segments = static_segments(applied, t, rate_hz, rs.sim, FORCE_FLOOR * chain.max_internal_force)
    summary = BagSummary(
        bag=str(path), node=meta.get("node", ""), form=chain.name, n_points=chain.n, rate_hz=rate_hz,
        recorded_solver=str(params.get("solver", "des")), steps=len(stamps), duration_s=float(t[-1]),
        first_step=int(round(applied[0, 4])), resets=rs.resets, missing_steps=rs.missing_steps,
        recorded_outputs=finite_counts(recorded, quantities), **solver_blocks(recorded, rs.sim, quantities),
        static_states=segments, max_static_rel_error_percent=worst_static(segments),
        activation=activation_check(params, rate_hz, applied))
    return Comparison(summary, t, applied, recorded, rs.sim)


@dataclass(frozen=True)
class Recording:
    """A single-muscle recording as read, without re-simulation: what ``analysis.fit`` needs."""
    chain: "Chain"
    rate_hz: float
    stamps: np.ndarray            # (N,) tick stamps [ns], ascending
    applied: np.ndarray           # (N, 5): P_zew, a, x_0 command, drive, step
    recorded: dict[str, np.ndarray]   # p_kurcz (N,), f_origin (N,), x (N, n); NaN where missing


def read_recording(path: "str | os.PathLike[str]") -> Recording:
    """The chain, rate, applied inputs and recorded outputs of a single-muscle bag (CompareError otherwise)."""
    from ..model import chain_from_dict

    p = Path(path)
    try:
        reader = BagReader(p)
        meta = _muscle_metadata(reader, p)
        chain: Chain = chain_from_dict(json_field(meta, "chain", p))
        rate_hz = float(json_field(meta, "parameters", p).get("rate_hz", 1000.0))
        topics = _output_topics(reader, p, meta)
        stamps, applied = _applied_rows(reader, str(topics["applied_input"]), p)
        return Recording(chain, rate_hz, stamps, applied, _recorded_outputs(reader, topics, stamps, chain.n))
    except CompareError:
        raise
    except RecordingError as exc:
        raise CompareError(str(exc)) from None
