"""Offline comparison of a muscle group node's recording: every muscle, DES and IDE.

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
from dataclasses import asdict, dataclass
from pathlib import Path
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, overload

import numpy as np

from ..recording.errors import RecordingError
from ..recording.node_record import GROUP_KIND, METADATA_NAME, MetaKey
from ..recording.reader import BagReader
from .core import (
    FORCE_FLOOR,
    LENGTHS,
    Metrics,
    Resimulation,
    activation_check,
    add_lengths,
    clean,
    finite_counts,
    find_topic,
    json_field,
    metrics,
    resimulate,
    resimulate_group,
    solver_blocks,
    stamped_messages,
    static_segments,
    worst_static,
)
from .errors import CompareError
from ..recording.needs import missing_applied_input

if TYPE_CHECKING:
    from ..model import Chain

__all__ = ["GroupComparison", "GroupRecording", "GroupSummary", "MuscleSummary", "QUANTITIES", "compare_group_bag",
           "is_group_bag", "load_group_comparison", "read_group_recording"]

APPLIED_FIELDS = ("external_force", "activation", "insertion_displacement", "drive", "step")
QUANTITIES = ("x0", "v0", "p_kurcz", "f_origin", "x", "v", "element_force")
KEPT_SIMS = 12              # muscles whose re-simulation the comparison keeps (for its plot); all are compared
BLOCK_VALUES = 20_000_000   # surface values (ticks x points) re-simulated at once: 160 MB per array
RECORDED_VALUES = 250_000_000   # recorded values read at once: 2 GB; a pass over the bag per block (31 s: 700 x 60 s)
ROLES = ("applied_input", "state", "origin_force", "surface_points", LENGTHS)
_WHAT = "one muscle group per bag expected"


@dataclass(frozen=True)
class MuscleSummary:
    name: str
    form: str
    n_points: int
    solver: str
    drive: str
    first_step: int
    resets: int
    missing_steps: int
    recorded_outputs: dict[str, int]
    recorded_vs_resim: dict[str, Metrics]     # the recording against the muscle's own solver
    des_vs_recorded: dict[str, Metrics]
    ide_vs_recorded: dict[str, Metrics]
    des_vs_ide: dict[str, Metrics]
    static_states: list[dict[str, Any]]
    max_static_rel_error_percent: float
    activation: dict[str, Any] | None = None   # core.activation_check: first_order muscles of a bag with excitation


@dataclass(frozen=True)
class GroupSummary:
    """What ``muscle-ros compare BAG`` reports of a group recording (``to_json``: NaN as strings)."""
    bag: str
    kind: str                      # "group"
    node: str
    muscles: int
    rate_hz: float
    steps: int
    duration_s: float
    max_rel_recorded_vs_resim: float
    max_rel_des_vs_ide: float
    per_muscle: tuple[MuscleSummary, ...]

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        d["per_muscle"] = list(d["per_muscle"])
        return dict(clean(d))


@dataclass(frozen=True)
class GroupComparison:
    summary: GroupSummary
    names: tuple[str, ...]
    t: np.ndarray                                   # s since the first recorded tick
    applied: np.ndarray                             # (N, m, 5)
    recorded: Sequence[dict[str, np.ndarray]]       # per muscle: QUANTITIES, NaN where missing
    sim: tuple[dict[str, dict[str, np.ndarray]], ...]   # the first KEPT_SIMS muscles: solver -> QUANTITIES

    def to_json(self) -> dict[str, Any]:
        return self.summary.to_json()


@dataclass(frozen=True)
class _Setup:
    """What the group's metadata says: its muscles, their chains and the tick rate."""
    meta: dict[str, str]
    muscles: list[dict[str, Any]]
    names: list[str]
    chains: list[Chain]
    rate_hz: float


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


def compare_group_bag(path: "str | os.PathLike[str]") -> GroupComparison:
    """The per-muscle DES/IDE re-simulation of a group recording."""
    return load_group_comparison(path)


# -- the steps of _load ------------------------------------------------------------------------
def _setup(reader: BagReader, path: Path) -> _Setup:
    from ..model import chain_from_dict

    meta = reader.metadata.get(METADATA_NAME)
    if meta is None or meta.get(MetaKey.KIND) != GROUP_KIND:
        raise CompareError(f"{path}: not a muscle group recording (metadata muscle_ros.kind must be 'group')")
    muscles = json_field(meta, MetaKey.MUSCLES, path)
    layout = json_field(meta, MetaKey.APPLIED_INPUT_LAYOUT, path)
    rate_hz = float(json_field(meta, MetaKey.RATE_HZ, path))
    names = [str(mu["name"]) for mu in muscles]
    columns = tuple(layout.get("columns", ()))
    if list(layout.get("rows", [])) != names or columns[:len(APPLIED_FIELDS)] != APPLIED_FIELDS:
        raise CompareError(f"{path}: applied_input_layout {layout} does not match the muscles {names} "
                           f"x {list(APPLIED_FIELDS)}")
    return _Setup(meta, muscles, names, [chain_from_dict(mu["chain"]) for mu in muscles], rate_hz)


def _applied_rows(reader: BagReader, topic: str | None, names: list[str], path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Tick stamps (ns, ascending) and every muscle's applied inputs (N x m x 5)."""
    if topic is None:
        meta = reader.metadata.get(METADATA_NAME) or {}
        raise CompareError(missing_applied_input(path, reader, meta.get(MetaKey.NODE, ""),
                                                 json_field(meta, MetaKey.PARAMETERS, path), group=True))
    total = reader.topics[topic].message_count
    keys = np.empty(total, dtype=np.int64)
    first: list[str] | None = None
    idx = np.zeros(0, dtype=np.intp)
    fields: tuple[str, ...] = APPLIED_FIELDS
    rows: np.ndarray | None = None
    count = 0
    for key, d in stamped_messages(reader, topic):
        if first is None or d["name"] != first:        # the first message's layout (or a changed one)
            if first is None:
                # the five model columns, and the excitation where the bag has it (bags from before it: five)
                fields = APPLIED_FIELDS + (("excitation",) if f"{names[0]}/excitation" in d["name"] else ())
                rows = np.empty((total, len(names) * len(fields)))
            first = list(d["name"])
            idx = _rows(first, [f"{nm}/{f}" for nm in names for f in fields], "muscles/applied_input", path)
        assert rows is not None
        if count == len(keys):               # more messages than the bag's statistics said
            rows, keys = _grown(rows), _grown(keys)
        rows[count] = np.asarray(d["position"], float)[idx]
        keys[count] = key
        count += 1
    if rows is None or count == 0:
        raise CompareError(f"{path}: muscles/applied_input has no messages")
    # by stamp, ascending; a stamp recorded twice: its last message (as a dict by stamp)
    order = np.argsort(keys[:count], kind="stable")
    sk = keys[:count][order]
    last = np.r_[sk[1:] != sk[:-1], True]
    keep = order[last]
    stamps = keys[keep]
    return stamps, rows[keep].reshape(len(stamps), len(names), len(fields))


def _grown(a: np.ndarray) -> np.ndarray:
    """``a`` with room for as many rows again (at least 1024 more)."""
    return np.concatenate([a, np.empty((max(len(a), 1024),) + a.shape[1:], dtype=a.dtype)])


@dataclass(frozen=True)
class _Columns:
    """``fields`` of a JointState topic at the ticks that have it: ``rows`` (indices into the
    ticks) and per field a K x width array, in the layout's column order."""
    ticks: int
    rows: np.ndarray
    values: tuple[np.ndarray, ...]

    def full(self, field: int, cols: "slice | int") -> np.ndarray:
        """Field ``field``, columns ``cols``, at every tick (NaN where the topic has no message)."""
        part = self.values[field][:, cols]
        out = np.full((self.ticks,) + part.shape[1:], np.nan)
        out[self.rows] = part
        return out


def _columns(reader: BagReader, topic: str | None, stamps: np.ndarray, fields: tuple[str, ...],
             layout_names: list[str], path: Path) -> _Columns:
    """``fields`` of a JointState topic at the ticks it has (streamed: one decoded message at a time;
    a message shorter than the layout counts as missing)."""
    width = len(layout_names)
    total = reader.topics[topic].message_count if topic is not None else 0
    values = tuple(np.empty((total, width)) for _ in fields)
    rows = np.empty(total, dtype=np.intp)
    where = {int(s): k for k, s in enumerate(stamps)}
    names: list[str] | None = None
    order = np.zeros(0, dtype=np.intp)
    count = 0
    for key, d in stamped_messages(reader, topic):
        k = where.get(key)
        if k is None:
            continue
        if names is None or d["name"] != names:
            names = list(d["name"])
            order = _rows(names, layout_names, topic or "", path)
        if count == len(rows):               # more messages than the bag's statistics said
            values, rows = tuple(_grown(v) for v in values), _grown(rows)
        for out, f in zip(values, fields, strict=True):
            arr = np.asarray(d[f], float)
            out[count] = arr[order] if len(arr) >= width else np.nan
        rows[count] = k
        count += 1
    return _Columns(len(stamps), rows[:count], tuple(v[:count] for v in values))


class _Block:
    """The recorded columns of muscles ``lo``..``hi`` - 1 (surface points and lengths of those
    muscles only): per muscle its QUANTITIES (and lengths) at every tick, NaN where missing."""

    def __init__(self, lo: int, hi: int, state: _Columns, origin: _Columns, surface: _Columns, offsets: np.ndarray,
                 lengths: _Columns | None, with_lengths: dict[int, int]) -> None:
        self.lo, self.hi = lo, hi
        self._state, self._origin, self._surface, self._offsets = state, origin, surface, offsets
        self._lengths, self._with_lengths = lengths, with_lengths

    def muscle(self, i: int) -> dict[str, np.ndarray]:
        k = i - self.lo
        st, sp = self._state, self._surface
        pts = slice(int(self._offsets[k]), int(self._offsets[k + 1]))
        out = {"x0": st.full(0, k), "v0": st.full(1, k), "p_kurcz": st.full(2, k), "f_origin": self._origin.full(0, k),
               "x": sp.full(0, pts), "v": sp.full(1, pts), "element_force": sp.full(2, pts)}
        j = self._with_lengths.get(i)
        if j is not None and self._lengths is not None:
            cols = slice(3 * j, 3 * j + 3)
            out[LENGTHS] = np.concatenate([self._lengths.full(f, cols) for f in range(3)], axis=1)
        return out


class RecordedMuscles(Sequence[dict[str, np.ndarray]]):
    """Per muscle: the recorded QUANTITIES (and lengths) at every tick, NaN where missing.

    Read from the bag one block of muscles at a time (``_read_blocks``: at most RECORDED_VALUES
    recorded values in memory), the block of the muscle asked for, kept until a muscle of
    another block is asked for; the first KEPT_SIMS muscles' series are kept once built (the
    plot draws them after the comparison has gone through every block)."""

    def __init__(self, reader: BagReader, topics: dict[str, str | None], stamps: np.ndarray, setup: _Setup,
                 path: Path) -> None:
        self._reader, self._topics, self._stamps, self._setup, self._path = reader, topics, stamps, setup, path
        self._geometry = _with_geometry(setup.chains) if topics.get(LENGTHS) is not None else []
        counts = {r: reader.topics[t].message_count if t is not None else 0 for r, t in topics.items()}
        self.blocks = _read_blocks(setup.chains, set(self._geometry), counts)
        self._block: _Block | None = None
        self._kept: dict[int, dict[str, np.ndarray]] = {}
        if self.blocks:                             # a bag that does not fit its layout fails here
            self._load_block(0)

    def __len__(self) -> int:
        return len(self._setup.chains)

    @overload
    def __getitem__(self, i: int) -> dict[str, np.ndarray]: ...

    @overload
    def __getitem__(self, i: slice) -> list[dict[str, np.ndarray]]: ...

    def __getitem__(self, i: "int | slice") -> "dict[str, np.ndarray] | list[dict[str, np.ndarray]]":
        if isinstance(i, slice):
            return [self[k] for k in range(*i.indices(len(self)))]
        if not -len(self) <= i < len(self):
            raise IndexError(i)
        i %= len(self)
        kept = self._kept.get(i)
        if kept is not None:
            return kept
        b = self._block
        if b is None or not b.lo <= i < b.hi:
            b = self._load_block(i)
        out = b.muscle(i)
        if i < KEPT_SIMS:
            self._kept[i] = out
        return out

    def _load_block(self, i: int) -> _Block:
        """The block of muscle ``i``, read (CompareError if the bag does not fit its layout)."""
        lo, hi = next((lo, hi) for lo, hi in self.blocks if lo <= i < hi)
        self._block = None                          # the old block's columns go before the new ones come
        try:
            self._block = _block(self._reader, self._topics, self._stamps, self._setup, self._path, lo, hi,
                                 self._geometry)
        except RecordingError as exc:
            raise CompareError(str(exc)) from None
        return self._block


def _with_geometry(chains: "list[Chain]") -> list[int]:
    """The muscles that ``muscles/lengths`` carries (those whose chain has geometry), in order."""
    from ..model.lengths import has_lengths

    return [i for i, c in enumerate(chains) if has_lengths(c)]


def _read_blocks(chains: "list[Chain]", geometry: set[int], counts: dict[str, int]) -> list[tuple[int, int]]:
    """Muscle ranges read from the bag together: each at most RECORDED_VALUES recorded values
    (per message of its topic: state 3, origin force 1, surface points 3 a point, lengths 9 a muscle)."""
    out, lo, values = [], 0, 0
    for i, c in enumerate(chains):
        v = (3 * counts["state"] + counts["origin_force"] + 3 * c.n * counts["surface_points"]
             + (9 * counts[LENGTHS] if i in geometry else 0))
        if i > lo and values + v > RECORDED_VALUES:
            out.append((lo, i))
            lo, values = i, 0
        values += v
    if chains:
        out.append((lo, len(chains)))
    return out


def _block(reader: BagReader, topics: dict[str, str | None], stamps: np.ndarray, setup: _Setup, path: Path,
           lo: int, hi: int, geometry: list[int]) -> _Block:
    """The recorded columns of muscles lo..hi - 1: one pass over the four recorded topics."""
    names, chains = setup.names, setup.chains
    pvf = ("position", "velocity", "effort")
    state = _columns(reader, topics["state"], stamps, pvf, names[lo:hi], path)
    origin = _columns(reader, topics["origin_force"], stamps, ("effort",), names[lo:hi], path)
    point_names = [f"{names[i]}/x{j}" for i in range(lo, hi) for j in range(chains[i].n)]
    surface = _columns(reader, topics["surface_points"], stamps, pvf, point_names, path)
    offsets = np.concatenate([[0], np.cumsum([c.n for c in chains[lo:hi]])])
    lengths, with_lengths = None, {}
    here = [i for i in geometry if lo <= i < hi]
    if here:                                  # muscles/lengths: the muscles with geometry (none in older bags)
        from ..model.lengths import PART_NAMES

        lengths = _columns(reader, topics[LENGTHS], stamps, pvf, [f"{names[i]}/{p}" for i in here for p in PART_NAMES],
                           path)
        with_lengths = {i: k for k, i in enumerate(here)}
    return _Block(lo, hi, state, origin, surface, offsets, lengths, with_lengths)


def _muscle_summary(mu: dict[str, Any], chain: Chain, applied: np.ndarray, t: np.ndarray, rate_hz: float,
                    rec: dict[str, np.ndarray], rs: Resimulation,
                    path: Path) -> tuple[MuscleSummary, dict[str, dict[str, np.ndarray]]]:
    """One muscle's summary (``applied``: its N x 5 rows) and its re-simulation with x0/v0 added."""
    sim = {s: {**q, "x0": q["x"][:, 0], "v0": q["v"][:, 0]} for s, q in rs.sim.items()}
    solver = str(mu.get("solver", "des"))
    if solver not in sim:
        raise CompareError(f"{path}: muscle {mu['name']!r} has solver {solver!r}; allowed: des, ide")
    segments = static_segments(applied, t, rate_hz, sim, FORCE_FLOOR * chain.max_internal_force)
    quantities = QUANTITIES + ((LENGTHS,) if add_lengths(chain, sim, rec) else ())
    summary = MuscleSummary(
        name=mu["name"], form=chain.name, n_points=chain.n, solver=solver, drive=mu.get("drive", ""),
        first_step=int(round(applied[0, 4])), resets=rs.resets, missing_steps=rs.missing_steps,
        recorded_outputs=finite_counts(rec, ("p_kurcz", "f_origin", "x")),
        recorded_vs_resim={q: metrics(rec[q], sim[solver][q]) for q in quantities},
        **solver_blocks(rec, sim, quantities),
        static_states=segments, max_static_rel_error_percent=worst_static(segments),
        activation=activation_check(dict(mu.get("parameters", {})), rate_hz, applied))
    return summary, sim


def _worst(per_muscle: list[MuscleSummary], key: str) -> float:
    vals = [v["max_rel"] for mu in per_muscle for v in getattr(mu, key).values() if np.isfinite(v["max_rel"])]
    return max(vals, default=float("nan"))


def _load(path: Path, batched: bool) -> GroupComparison:
    reader = BagReader(path)
    setup = _setup(reader, path)
    topics = {r: find_topic(reader, f"muscles/{r}", _WHAT) for r in ROLES}
    stamps, applied = _applied_rows(reader, topics["applied_input"], setup.names, path)
    recorded = RecordedMuscles(reader, topics, stamps, setup, path)
    t = (stamps - stamps[0]) / 1e9
    chains, rate_hz = setup.chains, setup.rate_hz
    per_muscle, sims = [], []
    for lo, hi in _blocks(chains, len(stamps)):
        block = chains[lo:hi]
        resims: list[Resimulation] = (
            resimulate_group(block, rate_hz, applied[:, lo:hi, :]) if batched else
            [resimulate(c, rate_hz, applied[:, lo + k, :]) for k, c in enumerate(block)])
        for i, rs in zip(range(lo, hi), resims, strict=True):
            summary, sim = _muscle_summary(setup.muscles[i], chains[i], applied[:, i, :], t, rate_hz, recorded[i],
                                           rs, path)
            per_muscle.append(summary)
            if i < KEPT_SIMS:
                sims.append(sim)
    group = GroupSummary(
        bag=str(path), kind="group", node=setup.meta.get("node", ""), muscles=len(setup.names), rate_hz=rate_hz,
        steps=len(stamps), duration_s=float(t[-1]),
        max_rel_recorded_vs_resim=_worst(per_muscle, "recorded_vs_resim"),
        max_rel_des_vs_ide=_worst(per_muscle, "des_vs_ide"), per_muscle=tuple(per_muscle))
    return GroupComparison(group, tuple(setup.names), t, applied, recorded, tuple(sims))


def _blocks(chains: list[Chain], ticks: int) -> list[tuple[int, int]]:
    """Muscle ranges re-simulated together: each holds at most BLOCK_VALUES surface values over
    the ticks per quantity and solver (a whole body over a minute would not fit at once)."""
    out, lo, points = [], 0, 0
    for i, c in enumerate(chains):
        if i > lo and (points + c.n) * ticks > BLOCK_VALUES:
            out.append((lo, i))
            lo, points = i, 0
        points += c.n
    if chains:
        out.append((lo, len(chains)))
    return out


@dataclass(frozen=True)
class GroupRecording:
    """A group recording as read, without re-simulation: what ``analysis.fit`` needs."""
    names: tuple[str, ...]
    chains: tuple["Chain", ...]
    rate_hz: float
    stamps: np.ndarray                              # (N,) tick stamps [ns]
    applied: np.ndarray                             # (N, m, 5)
    recorded: Sequence[dict[str, np.ndarray]]       # per muscle: QUANTITIES, NaN where missing


def read_group_recording(path: "str | os.PathLike[str]") -> GroupRecording:
    """Every muscle's chain, applied inputs and recorded outputs of a group bag (CompareError otherwise)."""
    p = Path(path)
    try:
        reader = BagReader(p)
        setup = _setup(reader, p)
        topics = {r: find_topic(reader, f"muscles/{r}", _WHAT) for r in ROLES}
        stamps, applied = _applied_rows(reader, topics["applied_input"], setup.names, p)
        recorded = RecordedMuscles(reader, topics, stamps, setup, p)
    except CompareError:
        raise
    except RecordingError as exc:
        raise CompareError(str(exc)) from None
    return GroupRecording(tuple(setup.names), tuple(setup.chains), setup.rate_hz, stamps, applied, recorded)
