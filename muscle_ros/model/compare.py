"""DES against IDE: static states per phase and the whole-run difference."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Iterable, TypedDict

import numpy as np

from .chain import Chain, form
from .scenario import Scenario
from .simulate import SimulationResult, simulate, simulate_many
from .types import Solver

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


def _comparison(chain: Chain, des: SimulationResult, ide: SimulationResult) -> FormComparison:
    phases: dict[str, PhaseComparison] = {}
    for pd, pi in zip(des.phase_values(), ide.phase_values(), strict=True):
        phases[pd.phase] = PhaseComparison(quantity=pd.quantity, des=pd.value, ide=pi.value,
                                           error_percent=relative_error_percent(pd.value, pi.value))
    return FormComparison(chain.name, phases, max_relative_difference(des, ide), des, ide)


def compare_forms(names: Iterable[str | Chain], scenario: Scenario, rate_hz: float = 1000.0) -> list[FormComparison]:
    """Every form with DES and IDE, all 2·len(names) muscles stepped as one batch."""
    chains = [name if isinstance(name, Chain) else form(name) for name in names]
    if not chains:
        return []
    runs = simulate_many([c for c in chains for _ in Solver], scenario, [s for _ in chains for s in Solver], rate_hz)
    return [_comparison(c, runs[2 * i], runs[2 * i + 1]) for i, c in enumerate(chains)]
