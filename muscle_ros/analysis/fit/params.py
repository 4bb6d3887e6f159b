"""The free parameters of a fit and how their values make a chain.

A free parameter is one number of the chain: ``max_internal_force`` (F_max [N]),
``stiffness`` (one scale factor on every K_j of the starting chain, 1 = unchanged),
``stiffness[j]`` (K_j [N/m] of element j alone) or ``damping_factor`` (L_j/K_j [s]).
Masses, contractile set and weights stay fixed.  Every output of the chain is affine
in each one parameter alone (K_j, L_j = c·K_j and P_j = a·F_max·w_j enter the
matrices linearly), which the sensitivity computation uses.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, replace
from enum import Enum
from fractions import Fraction
from typing import Sequence

from ...model import Chain
from .errors import FitError

__all__ = ["Kind", "FreeParameter", "parse_free", "apply_values", "start_values", "ALLOWED_FREE"]

ALLOWED_FREE = "max_internal_force, stiffness (one scale on every K_j), stiffness[j] (element j), damping_factor"
_ELEMENT = re.compile(r"^stiffness\[(\d+)\]$")


class Kind(Enum):
    MAX_INTERNAL_FORCE = "max_internal_force"
    STIFFNESS_SCALE = "stiffness"
    STIFFNESS_ELEMENT = "stiffness[j]"
    DAMPING_FACTOR = "damping_factor"


@dataclass(frozen=True)
class FreeParameter:
    """One fitted number; ``element`` for ``stiffness[j]``."""

    name: str
    kind: Kind
    unit: str
    element: int | None = None

    def value(self, chain: Chain, base: Chain) -> float:
        """This parameter's value in ``chain`` (the stiffness scale relative to ``base``)."""
        if self.kind is Kind.MAX_INTERNAL_FORCE:
            return chain.max_internal_force
        if self.kind is Kind.DAMPING_FACTOR:
            return chain.damping_factor
        if self.kind is Kind.STIFFNESS_ELEMENT:
            assert self.element is not None
            return chain.stiffness[self.element]
        return chain.stiffness[0] / base.stiffness[0]


def parse_free(spec: str | Sequence[str], chain: Chain) -> tuple[FreeParameter, ...]:
    """``"max_internal_force,stiffness[1]"`` (or a list) for ``chain``; FitError naming a bad entry."""
    names = [s.strip() for s in (spec.split(",") if isinstance(spec, str) else spec) if s.strip()]
    if not names:
        raise FitError("--free", "no free parameter given", ALLOWED_FREE)
    out: list[FreeParameter] = []
    for name in names:
        m = _ELEMENT.match(name)
        if name == "max_internal_force":
            p = FreeParameter(name, Kind.MAX_INTERNAL_FORCE, "N")
        elif name == "stiffness":
            p = FreeParameter(name, Kind.STIFFNESS_SCALE, "x")
        elif name == "damping_factor":
            p = FreeParameter(name, Kind.DAMPING_FACTOR, "s")
        elif m is not None:
            j = int(m.group(1))
            if j >= chain.n:
                raise FitError("--free", f"{name}: {chain.name} has elements 0..{chain.n - 1}", ALLOWED_FREE)
            p = FreeParameter(name, Kind.STIFFNESS_ELEMENT, "N/m", j)
        else:
            raise FitError("--free", f"unknown free parameter {name!r}", ALLOWED_FREE)
        out.append(p)
    if len({p.name for p in out}) != len(out):
        raise FitError("--free", f"a parameter is named twice in {names}", "each parameter once")
    kinds = {p.kind for p in out}
    if Kind.STIFFNESS_SCALE in kinds and Kind.STIFFNESS_ELEMENT in kinds:
        raise FitError("--free", "stiffness (the scale of every K_j) together with stiffness[j]",
                       "either the one scale or per-element stiffnesses")
    if Kind.MAX_INTERNAL_FORCE in kinds and not chain.contractile:
        raise FitError("--free", f"max_internal_force: {chain.name} has no contractile element", ALLOWED_FREE)
    return tuple(out)


def start_values(params: Sequence[FreeParameter], base: Chain) -> tuple[float, ...]:
    return tuple(p.value(base, base) for p in params)


def _exact(value: float) -> Fraction:
    return Fraction(repr(float(value)))


def apply_values(base: Chain, params: Sequence[FreeParameter], values: Sequence[float],
                 name: str | None = None) -> Chain:
    """``base`` with every free parameter set to its value (a new Chain; ConfigError if unphysical)."""
    stiffness = list(base.stiffness_exact)
    damping = base.damping_exact
    fmax = base.max_internal_force
    for p, v in zip(params, values, strict=True):
        if p.kind is Kind.MAX_INTERNAL_FORCE:
            fmax = float(v)
        elif p.kind is Kind.DAMPING_FACTOR:
            damping = _exact(v)
        elif p.kind is Kind.STIFFNESS_SCALE:
            stiffness = [_exact(float(k) * float(v)) for k in base.stiffness_exact]
        else:
            assert p.element is not None
            stiffness[p.element] = _exact(v)
    return replace(base, name=name or base.name, stiffness_exact=tuple(stiffness), damping_exact=damping,
                   max_internal_force=fmax, metadata={})
