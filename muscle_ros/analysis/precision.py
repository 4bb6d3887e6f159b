"""Figures 9-12: DES-vs-IDE static errors, and what caused the study's.

Three IDE variants against the DES, on the complex exertion:
  * ``ours``      50-digit roots/residues, memory kernel of x_0 integrated by parts
                  (A_0 and the fast B_i/s_i replaced by the exact static stiffness);
  * ``naive``     50-digit roots/residues rounded to float64, the equation as written:
                  A_0 x_0 + Σ B_i y_i formed in float64 (the cancellation the README blamed);
  * ``double``    roots and residues computed in float64 (the study's route), as written.
A run "diverges" when its insertion displacement grows beyond 10x the DES's largest
(force-drive phases; displacement drive imposes x_0), or any output is not finite.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from typing import Sequence

import numpy as np

from ..model.chain import Chain, form
from ..model.compare import relative_error_percent
from ..model.ide import ide_models
from ..model.ide_coefficients import IdeCoefficients, Precision, ide_coefficients
from ..model.lti import Stepper
from ..model.scenario import Scenario
from ..model.simulate import SimulationResult, simulate
from ..model.types import Solver

__all__ = ["Variant", "VariantResult", "FormErrors", "ClusterError", "ide_variant_stepper", "form_errors",
           "all_form_errors", "cluster_root_error", "static_cancellation_percent", "ROUNDING_PERCENT",
           "is_rounding", "rounding_percent", "stable_percent", "stable_percent_text"]


class Variant(str, Enum):
    OURS = "ours"
    NAIVE = "naive"
    DOUBLE = "double"

    @property
    def precision(self) -> Precision:
        return Precision.DOUBLE if self is Variant.DOUBLE else Precision.HIGH

    @property
    def by_parts(self) -> bool:
        return self is Variant.OURS

    @property
    def label(self) -> str:
        return {Variant.OURS: "50-digit, by parts (ours)", Variant.NAIVE: "50-digit, as written",
                Variant.DOUBLE: "float64 roots/residues, as written (study)"}[self]


#: A static error [%] below its bound is float64 rounding of the stepping, and its value depends on the
#: BLAS kernel (OpenBLAS picks one per CPU at run time: OPENBLAS_CORETYPE=Haswell instead of the kernel
#: chosen on the test machine's AMD EPYC moved M1_I_A1 "as written" from 7.5e-09 to 8.0e-08 %, "ours" of
#: every form within 1e-13 … 2e-12 %, the worst "as written" from 1.6e-06 to 1.4e-06 %).  The report gives
#: the bound for such a value and the others to one significant digit (the float64-roots errors of M2
#: carry some of that rounding too: 4.3e-08 / 4.0e-08 % for M2_I_C2), so its bytes do not depend on the
#: kernel; the measured values stay in ``Reproduction.summary``.  "As written" is bounded per model
#: (the largest value seen over three kernels: M1 1.7e-07, M2 1.3e-08, M3 1.6e-06 %, each ~6x below).
ROUNDING_PERCENT = {Variant.OURS: 1e-11, Variant.NAIVE: 1e-5, Variant.DOUBLE: 0.0}     # over all forms
_NAIVE_BY_MODEL = {"M1": 1e-6, "M2": 1e-7, "M3": 1e-5}


def rounding_percent(variant: Variant, form_name: str = "") -> float:
    """The rounding bound of ``variant``'s static error for ``form_name`` ('' = any form)."""
    if variant is Variant.NAIVE and form_name:
        return _NAIVE_BY_MODEL.get(form_name.split("_")[0], ROUNDING_PERCENT[variant])
    return ROUNDING_PERCENT[variant]


def stable_percent(value: float, variant: Variant, form_name: str = "") -> float:
    """What the report shows of a static error: its rounding bound below it, else one significant digit."""
    bound = rounding_percent(variant, form_name)
    if abs(value) < bound:
        return bound
    return float(f"{abs(value):.0e}")


def stable_percent_text(value: float, variant: Variant, diverges: bool = False, form_name: str = "") -> str:
    """``stable_percent`` as text: 'diverges', '< 1e-11' (a rounding-level value) or '3e-10'."""
    if diverges:
        return "diverges"
    bound = rounding_percent(variant, form_name)
    if abs(value) < bound:
        return f"< {bound:.0e}"
    return f"{abs(value):.0e}"


def is_rounding(value: float, variant: Variant, form_name: str = "") -> bool:
    """Whether ``value`` is below its rounding bound (the report shows the bound)."""
    return abs(value) < rounding_percent(variant, form_name)


def ide_variant_stepper(chain: Chain, variant: Variant, rate_hz: float = 1000.0) -> Stepper:
    coef = ide_coefficients(chain, variant.precision)
    return Stepper(chain, Solver.IDE, rate_hz, ide_models(chain, coef, by_parts=variant.by_parts),
                   {"solver": "ide", "variant": variant.value})


@dataclass(frozen=True)
class VariantResult:
    variant: Variant
    phase_error_percent: dict[str, float]       # phase -> (DES - IDE)/DES [%]
    diverges: bool
    static_stiffness: float                     # the K_s this variant's IDE has [N/m]

    @property
    def max_error_percent(self) -> float:
        return max(abs(v) for v in self.phase_error_percent.values())


@dataclass(frozen=True)
class FormErrors:
    form: str
    static_stiffness: float                     # exact [N/m]
    variants: dict[Variant, VariantResult]


def _diverges(des: SimulationResult, ide: SimulationResult) -> bool:
    x = ide.x[:, 0]
    if not (bool(np.all(np.isfinite(x))) and bool(np.all(np.isfinite(ide.p_kurcz)))):
        return True
    return float(np.abs(x).max()) > 10.0 * float(np.abs(des.x[:, 0]).max())


def form_errors(name: str, scenario: Scenario, rate_hz: float = 1000.0,
                variants: Sequence[Variant] = tuple(Variant)) -> FormErrors:
    chain = form(name)
    des = simulate(chain, scenario, Solver.DES, rate_hz)
    dv = des.phase_values()
    out: dict[Variant, VariantResult] = {}
    with np.errstate(over="ignore", invalid="ignore"):
        for variant in variants:
            ide = simulate(chain, scenario, Solver.IDE, rate_hz, stepper=ide_variant_stepper(chain, variant, rate_hz))
            errs = {a.phase: relative_error_percent(a.value, b.value)
                    for a, b in zip(dv, ide.phase_values(), strict=True)}
            coef = ide_coefficients(chain, variant.precision)
            out[variant] = VariantResult(variant, errs, _diverges(des, ide), _naive_stiffness(coef)
                                         if variant is not Variant.OURS else coef.static_stiffness)
    return FormErrors(name, ide_coefficients(chain).static_stiffness, out)


def all_form_errors(names: Sequence[str], scenario: Scenario, rate_hz: float = 1000.0) -> list[FormErrors]:
    return [form_errors(n, scenario, rate_hz) for n in names]


def _naive_stiffness(coef: IdeCoefficients) -> float:
    """A_0 - Σ B_i/s_i formed in float64 from the (rounded) coefficients."""
    return float(coef.a0 - np.sum(coef.b / coef.s).real)


def static_cancellation_percent(chain: Chain) -> float:
    """Relative error [%] of the static stiffness A_0 - Σ B_i/s_i formed naively in float64
    from the 50-digit coefficients rounded to float64, against the exact rational value."""
    coef = ide_coefficients(chain)
    return abs(_naive_stiffness(coef) - coef.static_stiffness) / abs(coef.static_stiffness) * 100.0


@dataclass(frozen=True)
class ClusterError:
    """The slow cluster of det Z's roots near -1/β and what float64 makes of it."""

    roots: int                  # how many roots have |s| < 100 s⁻¹
    spread: float               # max - min of their real parts [1/s]
    root_error: float           # largest distance of an exact slow root to the nearest float64 root [1/s]
    max_b: float                # largest |B_i| at the slow roots, 50-digit [N/(m s)]
    max_b_float64: float        # the same from the float64 derivation
    complex_float64: int        # float64 slow roots with an imaginary part (the exact ones are all real)


def cluster_root_error(chain: Chain) -> ClusterError:
    """Compare the slow roots/residues of the 50-digit and the float64 derivation."""
    hi = ide_coefficients(chain)
    lo = ide_coefficients(chain, Precision.DOUBLE)
    slow = np.abs(hi.s) < 100.0
    slow_lo = np.abs(lo.s) < 100.0
    spread = float(hi.s[slow].real.max() - hi.s[slow].real.min()) if slow.any() else 0.0
    worst = max((float(np.min(np.abs(lo.s - r))) for r in hi.s[slow]), default=0.0)
    return ClusterError(int(slow.sum()), spread, worst, float(np.abs(hi.b[slow]).max(initial=0.0)),
                        float(np.abs(lo.b[slow_lo]).max(initial=0.0)),
                        int(np.sum(np.abs(lo.s[slow_lo].imag) > 0.0)))
