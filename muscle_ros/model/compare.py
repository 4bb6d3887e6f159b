"""DES against IDE: static states per phase and the whole-run difference."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Iterable, TypedDict

import numpy as np
from numpy.typing import NDArray

from .chain import Chain, form
from .scenario import Scenario
from .simulate import SimulationResult, simulate, simulate_many
from .types import Solver

Array = NDArray[np.float64]

__all__ = ["FormComparison", "PhaseComparison", "compare_form", "compare_forms", "relative_error_percent"]


class PhaseComparison(TypedDict):
    """The static state of one phase under each solver (a JSON object in ``to_json``)."""

    quantity: str
    des: float
    ide: float
    error_percent: float


def relative_error_percent(des: float, ide: float) -> float:
    """(DES - IDE)/DES · 100 %, the study's measure (0 where both are 0)."""
    if des == 0.0:
        return 0.0 if ide == 0.0 else float("inf")
    return (des - ide) / des * 100.0


def max_relative_difference(a: SimulationResult, b: SimulationResult) -> float:
    """max over output signals of max_t |a - b| / max_t |a| (signals that are not all zero)."""
    worst = 0.0
    for sa, sb in ((a.x, b.x), (a.v, b.v), (a.element_force, b.element_force),
                   (a.p_kurcz[:, None], b.p_kurcz[:, None]), (a.f_origin[:, None], b.f_origin[:, None])):
        scale = np.max(np.abs(sa), axis=0)          # per signal (column), over the run
        diff = np.max(np.abs(sa - sb), axis=0)
        nonzero = scale > 0.0
        if nonzero.any():
            worst = max(worst, float(np.max(diff[nonzero] / scale[nonzero])))
    return worst


def _signals(r: SimulationResult) -> tuple[Array, ...]:
    return r.x, r.v, r.element_force, r.p_kurcz, r.f_origin


def _batched_max_relative_differences(pairs: list[tuple[SimulationResult, SimulationResult]],
                                      chunk_rows: int = 256) -> list[float] | None:
    """``max_relative_difference`` of every pair at once when all signals are columns of one
    history array (``simulate_many``'s results): the same numbers, without reading strided
    columns of a wide array one by one.  None when the results are laid out otherwise."""
    hist = pairs[0][0].x.base if pairs else None
    if not (isinstance(hist, np.ndarray) and hist.ndim == 2 and hist.dtype == np.float64
            and hist.flags.c_contiguous):
        return None
    h0, row = hist.ctypes.data, hist.strides[0]
    width = hist.shape[1]
    cd: list[Any] = []
    ci: list[Any] = []
    starts = []
    for a, b in pairs:
        starts.append(sum(len(c) for c in cd))
        for sa, sb in zip(_signals(a), _signals(b), strict=True):
            cols = []
            for arr in (sa, sb):
                if arr.base is not hist or arr.strides[0] != row or (arr.ndim == 2 and arr.strides[1] != 8):
                    return None
                c0 = (arr.ctypes.data - h0) // 8
                cols.append(np.arange(c0, c0 + (arr.shape[1] if arr.ndim == 2 else 1)))
            if cols[0].size != cols[1].size or cols[0][-1] >= width or cols[1][-1] >= width:
                return None
            cd.append(cols[0])
            ci.append(cols[1])
    col_d, col_i = np.concatenate(cd), np.concatenate(ci)
    scale = np.zeros(col_d.size)
    diff = np.zeros(col_d.size)
    for r0 in range(0, hist.shape[0], chunk_rows):
        block = hist[r0:r0 + chunk_rows]
        da, db = np.take(block, col_d, axis=1), np.take(block, col_i, axis=1)
        np.maximum(scale, np.max(np.abs(da), axis=0), out=scale)
        np.maximum(diff, np.max(np.abs(da - db), axis=0), out=diff)
    ratio = np.zeros(col_d.size)
    np.divide(diff, scale, out=ratio, where=scale > 0.0)
    return [float(v) for v in np.maximum.reduceat(ratio, np.asarray(starts))]


@dataclass(frozen=True)
class FormComparison:
    form: str
    phases: dict[str, PhaseComparison]     # phase -> quantity, des, ide, error_percent
    max_rel_dynamic_error: float
    des: SimulationResult
    ide: SimulationResult

    def to_json(self) -> dict[str, Any]:
        return {"form": self.form, "phases": self.phases, "max_rel_dynamic_error": self.max_rel_dynamic_error}

    @property
    def max_static_error_percent(self) -> float:
        return max(abs(p["error_percent"]) for p in self.phases.values())


def compare_form(chain: Chain, scenario: Scenario, rate_hz: float = 1000.0) -> FormComparison:
    """One form, each solver through its own Stepper."""
    des = simulate(chain, scenario, Solver.DES, rate_hz)
    ide = simulate(chain, scenario, Solver.IDE, rate_hz)
    return _comparison(chain, des, ide)


def _comparison(chain: Chain, des: SimulationResult, ide: SimulationResult,
                max_rel: float | None = None) -> FormComparison:
    phases: dict[str, PhaseComparison] = {}
    for pd, pi in zip(des.phase_values(), ide.phase_values(), strict=True):
        phases[pd.phase] = PhaseComparison(quantity=pd.quantity, des=pd.value, ide=pi.value,
                                           error_percent=relative_error_percent(pd.value, pi.value))
    return FormComparison(chain.name, phases, max_relative_difference(des, ide) if max_rel is None else max_rel,
                          des, ide)


def compare_forms(names: Iterable[str | Chain], scenario: Scenario, rate_hz: float = 1000.0) -> list[FormComparison]:
    """Every form with DES and IDE, all 2·len(names) muscles stepped as one batch."""
    chains = [name if isinstance(name, Chain) else form(name) for name in names]
    if not chains:
        return []
    runs = simulate_many([c for c in chains for _ in Solver], scenario, [s for _ in chains for s in Solver], rate_hz)
    pairs = [(runs[2 * i], runs[2 * i + 1]) for i in range(len(chains))]
    worst = _batched_max_relative_differences(pairs) or [max_relative_difference(a, b) for a, b in pairs]
    return [_comparison(c, a, b, w) for c, (a, b), w in zip(chains, pairs, worst, strict=True)]
