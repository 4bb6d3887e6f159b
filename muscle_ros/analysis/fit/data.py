"""Measured data for a fit: the inputs of every step and what was measured after it.

Sources: a bag recorded by a muscle node (``applied_input`` and the outputs at every tick;
a step index that does not increase is a reset, a jump holds the row's inputs over the
unrecorded steps, as ``resim`` replays it), a muscle group bag (``muscle`` picks one), or a
CSV: the columns ``muscle-ros simulate --out`` writes, or the minimal set

    t                       s, a uniform grid (the step rate is 1/Δt)
    activation              a ∈ [0, 1]
    external_force          P_zew [N], the input in force drive
    insertion_displacement  x_0 [m], the imposed input in displacement drive
    drive                   0 = force, 1 = displacement (optional when only one of the two
                            inputs above is given)
    reset                   optional, 1 = back to rest before this row's step
    p_kurcz, x0, f_origin   measured: contractile force [N], insertion displacement [m],
                            origin force [N]; at least one

The muscle is at rest one step before the first row; every row holds the inputs held over
the step that ends at its ``t`` and the measurements at ``t``.  In force drive P_kurcz = −P_zew
and in displacement drive x_0 is the command, whatever the parameters: those samples carry no
information and are not fitted (``informative``).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from enum import Enum
from pathlib import Path
from typing import Mapping

import numpy as np
from numpy.typing import NDArray

from ...model import Chain, Drive
from .errors import FitError

__all__ = ["Signal", "FitData", "load_data", "from_csv", "from_bag", "from_steps", "MEASURED_COLUMNS"]

Array = NDArray[np.float64]
FORCE, DISPLACEMENT = 0, 1


class Signal(Enum):
    """A measured quantity and its unit."""

    P_KURCZ = "p_kurcz"
    X0 = "x0"
    F_ORIGIN = "f_origin"

    @property
    def unit(self) -> str:
        return "m" if self is Signal.X0 else "N"


MEASURED_COLUMNS = tuple(s.value for s in Signal)


@dataclass(frozen=True)
class FitData:
    """``S`` steps of inputs and ``M`` observations (after steps ``observed``)."""

    source: str
    kind: str                          # "csv", "bag", "group bag"
    rate_hz: float
    drive: NDArray[np.int8]            # (S,) FORCE / DISPLACEMENT
    external_force: Array              # (S,)
    activation: Array                  # (S,)
    insertion_displacement: Array      # (S,) command at the step's end
    reset: NDArray[np.bool_]           # (S,) back to rest before the step
    observed: NDArray[np.intp]         # (M,) the step after which each observation was taken
    t: Array                           # (M,) time of each observation [s]
    measured: Mapping[Signal, Array]   # (M,) each; NaN = not measured at that tick
    chain: Chain | None = None         # the chain the bag's node ran (for the report)
    muscle: str = ""

    @property
    def steps(self) -> int:
        return len(self.drive)

    @property
    def duration_s(self) -> float:
        return self.steps / self.rate_hz

    def drives(self) -> tuple[Drive, ...]:
        return tuple(Drive.DISPLACEMENT if d else Drive.FORCE for d in self.drive)

    def informative(self, signal: Signal) -> NDArray[np.bool_]:
        """(M,) the observations of ``signal`` that depend on the parameters and were measured."""
        obs_drive = self.drive[self.observed]
        ok = np.isfinite(self.measured[signal])
        if signal is Signal.P_KURCZ:
            return ok & (obs_drive == DISPLACEMENT)
        if signal is Signal.X0:
            return ok & (obs_drive == FORCE)
        return ok


def _rows(mask: NDArray[np.bool_], word: str = "row") -> str:
    """'rows 3, 4, ... (12 in all)': where ``mask`` holds (data rows counted from 0 after the header)."""
    idx = np.flatnonzero(mask)
    shown = ", ".join(str(int(i)) for i in idx[:5])
    return f"{word}{'s' if len(idx) > 1 else ''} {shown}{', ...' if len(idx) > 5 else ''} ({len(idx)} in all)"


def from_steps(source: str, kind: str, rate_hz: float, drive: NDArray[np.int8], external_force: Array,
               activation: Array, insertion_displacement: Array, reset: NDArray[np.bool_],
               observed: NDArray[np.intp], measured: Mapping[Signal, Array], chain: Chain | None = None,
               muscle: str = "", t: Array | None = None) -> FitData:
    """A FitData after checking the inputs (FitError naming the column and rows); ``t`` defaults to
    the end of each observed step, counted from rest."""
    inputs = {"external_force": external_force, "activation": activation,
              "insertion_displacement": insertion_displacement}
    for name, col in inputs.items():
        bad = ~np.isfinite(col)
        if bad.any():
            raise FitError(name, f"NaN or Inf input at {_rows(bad, 'step')}", "finite inputs on every row")
    if np.any((activation < 0) | (activation > 1)):
        raise FitError("activation", f"outside [0, 1] at {_rows((activation < 0) | (activation > 1))}",
                       "0 <= a <= 1")
    measured = {s: np.asarray(v, float) for s, v in measured.items()}
    if not measured:
        raise FitError("data", "no measured column", f"at least one of {', '.join(MEASURED_COLUMNS)}")
    times = (observed + 1) / rate_hz if t is None else np.asarray(t, float)
    return FitData(source, kind, float(rate_hz), drive.astype(np.int8), external_force.astype(float),
                   activation.astype(float), insertion_displacement.astype(float), reset.astype(bool),
                   observed.astype(np.intp), times, measured, chain, muscle)


# -- CSV ---------------------------------------------------------------------------------------
def _read_csv(path: Path) -> dict[str, Array]:
    try:
        with path.open() as fh:
            header = fh.readline().strip()
    except OSError as exc:
        raise FitError("data", f"cannot read {path}: {exc.strerror}", "a CSV file or a bag") from None
    names = [h.strip() for h in header.split(",")]
    if len(names) < 2 or any(not n for n in names):
        raise FitError("data", f"{path}: the first line is not a header of column names", "t, activation, ...")
    try:
        data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2, dtype=float)
    except ValueError as exc:
        raise FitError("data", f"{path}: not a numeric CSV ({exc})", "numbers under a header row") from None
    if data.shape[0] == 0 or data.shape[1] != len(names):
        raise FitError("data", f"{path}: {data.shape[1] if data.size else 0} columns of numbers under "
                       f"{len(names)} names", "one number per header column on every row")
    return {n: data[:, k] for k, n in enumerate(names)}


def _drive_column(cols: dict[str, Array]) -> NDArray[np.int8]:
    has_f, has_x = "external_force" in cols, "insertion_displacement" in cols
    rows = len(cols["t"])
    if "drive" in cols:
        d = cols["drive"]
        bad = ~np.isin(d, (0.0, 1.0))
        if bad.any():
            raise FitError("drive", f"values other than 0/1 at {_rows(bad)}", "0 = force, 1 = displacement")
        drive = d.astype(np.int8)
    elif has_f and has_x:
        raise FitError("drive", "no drive column but both external_force and insertion_displacement",
                       "a drive column (0 = force, 1 = displacement), or only the one input column")
    elif has_f:
        drive = np.zeros(rows, np.int8)
    elif has_x:
        drive = np.ones(rows, np.int8)
    else:
        raise FitError("drive", "neither external_force nor insertion_displacement is given",
                       "external_force (force drive) and/or insertion_displacement (displacement drive)")
    for code, need, other, what in ((FORCE, "external_force", "insertion_displacement", "x_0 is the output x0"),
                                    (DISPLACEMENT, "insertion_displacement", "external_force",
                                     "the force is the output p_kurcz")):
        rows_d = drive == code
        label = "force" if code == FORCE else "displacement"
        if rows_d.any() and need not in cols:
            raise FitError("drive", f"{label} drive at {_rows(rows_d)} but no {need} column",
                           f"an {need} column for {label}-drive rows")
        if other in cols:
            bad = rows_d & (cols[other] != 0) & np.isfinite(cols[other])
            if bad.any():
                raise FitError(other, f"non-zero in {label}-drive {_rows(bad)} ({what} there, not an input)",
                               f"0 (or the drive column saying which rows are {label} drive)")
    return drive


def from_csv(path: "str | os.PathLike[str]") -> FitData:
    p = Path(path)
    cols = _read_csv(p)
    for need in ("t", "activation"):
        if need not in cols:
            raise FitError(need, f"no {need!r} column in {p} (columns: {', '.join(cols)})",
                           "t, activation, external_force and/or insertion_displacement, drive, p_kurcz/x0/f_origin")
    for name, col in cols.items():
        bad = ~np.isfinite(col)
        if bad.any():
            raise FitError(name, f"NaN or Inf at {_rows(bad)} of {p}", "finite numbers on every row (drop the rows)")
    t = cols["t"]
    if len(t) < 3:
        raise FitError("data", f"too short: {len(t)} rows in {p}", "many samples over the exertion")
    dt = np.diff(t)
    h = float(np.median(dt))
    if not h > 0 or np.max(np.abs(dt - h)) > 1e-6 * h:
        raise FitError("t", f"not a uniform increasing grid (steps {dt.min():.6g} .. {dt.max():.6g} s)",
                       "one sample per step of a fixed rate (resample the data)")
    rate = 1.0 / h
    if abs(rate - round(rate)) <= 1e-9 * rate:      # the grid's rate as written (t = k/rate rounds in the file)
        rate = float(round(rate))
    drive = _drive_column(cols)
    rows = len(t)
    zeros = np.zeros(rows)
    measured = {s: cols[s.value] for s in Signal if s.value in cols}
    if not measured:
        raise FitError("data", f"no measured column in {p} (columns: {', '.join(cols)})",
                       f"at least one of {', '.join(MEASURED_COLUMNS)}")
    reset = cols["reset"] != 0 if "reset" in cols else np.zeros(rows, bool)
    return from_steps(str(p), "csv", rate, drive, cols.get("external_force", zeros), cols["activation"],
                      cols.get("insertion_displacement", zeros), reset, np.arange(rows), measured, t=t)


# -- bags --------------------------------------------------------------------------------------
def _expand(applied: NDArray[np.float64]) -> tuple[NDArray[np.intp], NDArray[np.bool_], NDArray[np.intp]]:
    """Per recorded row: the dense step it ends, resets, the row of every dense step (resim's rules)."""
    steps = np.rint(applied[:, 4]).astype(np.int64)
    N = len(steps)
    reset_row = np.zeros(N, bool)
    reset_row[1:] = steps[1:] <= steps[:-1]
    prev = np.zeros(N, np.int64)
    prev[1:] = np.where(reset_row[1:], 0, steps[:-1])
    repeat = np.ones(N, np.int64)
    repeat[1:] = np.maximum(steps[1:] - prev[1:], 1)
    source_row = np.repeat(np.arange(N), repeat)
    ends = np.cumsum(repeat) - 1
    reset = np.zeros(len(source_row), bool)
    reset[(ends - repeat + 1)[reset_row]] = True
    return ends.astype(np.intp), reset, source_row.astype(np.intp)


def _bag_data(source: str, kind: str, chain: Chain, rate_hz: float, applied: NDArray[np.float64],
              recorded: Mapping[str, Array], muscle: str = "") -> FitData:
    if len(applied) and int(round(applied[0, 4])) > 1:
        raise FitError("data", f"{source}: the recording starts at step {int(round(applied[0, 4]))}; the "
                       "state before it is unknown", "a recording from the node's first step (or after a reset)")
    ends, reset, src = _expand(applied)
    rows = applied[src]
    drive = np.where(rows[:, 3] < 0.5, FORCE, DISPLACEMENT).astype(np.int8)
    measured = {Signal.P_KURCZ: recorded["p_kurcz"], Signal.F_ORIGIN: recorded["f_origin"],
                Signal.X0: recorded["x0"] if "x0" in recorded else recorded["x"][:, 0]}
    return from_steps(source, kind, rate_hz, drive, rows[:, 0].copy(), rows[:, 1].copy(), rows[:, 2].copy(),
                      reset, ends, measured, chain, muscle)


def from_bag(path: "str | os.PathLike[str]", muscle: str | None = None) -> FitData:
    """A single-muscle bag, or one muscle (``muscle``; required when there are several) of a group bag."""
    from ...resim.single import read_recording
    from ...resim.errors import CompareError
    from ...resim.group import is_group_bag, read_group_recording

    try:
        if is_group_bag(path):
            g = read_group_recording(path)
            if muscle is None and len(g.names) == 1:
                muscle = g.names[0]
            if muscle not in g.names:
                raise FitError("--muscle", f"{muscle!r} is not a muscle of the group bag {path}"
                               if muscle else f"the group bag {path} holds {len(g.names)} muscles",
                               ", ".join(g.names))
            i = g.names.index(muscle)
            return _bag_data(str(path), "group bag", g.chains[i], g.rate_hz, g.applied[:, i, :], g.recorded[i], muscle)
        if muscle:
            raise FitError("--muscle", f"{path} is a single-muscle recording", "no --muscle for a single node's bag")
        r = read_recording(path)
    except CompareError as exc:
        raise FitError("data", str(exc), "a bag recorded by a muscle node or group node") from None
    return _bag_data(str(path), "bag", r.chain, r.rate_hz, r.applied, r.recorded)


def load_data(path: "str | os.PathLike[str]", muscle: str | None = None) -> FitData:
    """A CSV file (``.csv``) or a bag (directory or ``.mcap``)."""
    p = Path(path)
    if not p.exists():
        raise FitError("data", f"no file or bag {p}", "a bag directory, a .mcap file or a .csv file")
    if p.suffix == ".csv":
        if muscle:
            raise FitError("--muscle", "a CSV holds one muscle", "no --muscle for a CSV")
        return from_csv(p)
    return from_bag(p, muscle)
