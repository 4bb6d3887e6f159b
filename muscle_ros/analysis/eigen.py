"""Tables 3 and 4 of the study: eigenvalues, stiffness ratios, and why the slow pairs cannot be exact.

With L = β K (β = 0.1 s) the chain is proportionally damped: M ẍ + β K ẋ + K x = 0
decouples into modes K φ = ω² M φ, each obeying  s² + β ω² s + ω² = 0.  When
ω² > 4/β² = 400 s⁻² both roots are real, s_fast ≈ -β ω² and s_slow = ω²/s_fast in
(-2/β, -1/β) = (-20, -10) s⁻¹; complex roots need ω² < 400 and then have
|s| = ω and Re s = -β ω²/2.  The IDE exponents are the same construction for the
inner points with x_0 clamped.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from fractions import Fraction
from typing import Sequence

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import eigh

from ..model.chain import Chain, form, form_names
from ..model.des import chain_matrices, des_eigenvalues
from ..model.ide import ide_eigenvalues
from ..model.ide_coefficients import ide_coefficients
from .study import StudyData

__all__ = ["ModeRoots", "EigenComparison", "Table4", "RatioRow", "mode_roots", "geometry_chain",
           "characteristic_polynomial_roots_float64",
           "compare_eigenvalues", "table_4", "table_3", "stiffness_ratio"]

Complex = NDArray[np.complex128]


def stiffness_ratio(ev: Complex) -> float:
    """max |Re λ| / min |Re λ| (the study's Table 3 measure)."""
    re = np.abs(np.asarray(ev).real)
    return float(re.max() / re.min())


@dataclass(frozen=True)
class ModeRoots:
    """ω² of each undamped mode and the two roots of s² + β ω² s + ω² = 0."""

    omega2: tuple[float, ...]
    fast: tuple[float, ...]
    slow: tuple[float, ...]


def mode_roots(chain: Chain, clamp_insertion: bool = False) -> ModeRoots:
    """Modes of the chain (DES), or of its inner points with x_0 clamped (the IDE's det Z)."""
    m, _, k, _ = chain_matrices(chain)
    if clamp_insertion:
        m, k = m[1:, 1:], k[1:, 1:]
    w2 = eigh(k, m, eigvals_only=True)
    beta = chain.damping_factor
    disc = np.sqrt((beta * w2) ** 2 - 4.0 * w2 + 0j)
    r1 = (-beta * w2 - disc) / 2.0
    # the slow root from the product s_fast s_slow = ω² (no cancellation)
    fast = r1.real
    slow = w2 / fast
    return ModeRoots(tuple(map(float, w2)), tuple(map(float, fast)), tuple(map(float, slow)))


def characteristic_polynomial_roots_float64(chain: Chain, clamp_insertion: bool = False) -> Complex:
    """Roots, in float64, of the exact characteristic polynomial det(M s² + L s + K) (or of the
    IDE's det Z, insertion clamped): exact rational coefficients (sympy) rounded to float64,
    then numpy's companion-matrix roots — a symbolic-toolbox-then-``roots`` route."""
    import sympy as sp

    s = sp.Symbol("s")
    m = [sp.Rational(x.numerator, x.denominator) for x in chain.masses_exact]
    k = [sp.Rational(x.numerator, x.denominator) for x in chain.stiffness_exact]
    beta = sp.Rational(chain.damping_exact.numerator, chain.damping_exact.denominator)
    z = [sp.Poly(beta * kj * s + kj, s, domain="QQ") for kj in k]
    first = 1 if clamp_insertion else 0
    theta_prev, theta = sp.Poly(1, s, domain="QQ"), None
    for i in range(first, chain.n):                       # continuant of the tridiagonal Z(s)
        diag = sp.Poly(m[i] * s ** 2, s, domain="QQ") + z[i] + (z[i - 1] if i >= 1 else 0)
        if theta is None:
            theta_prev, theta = theta_prev, diag
        else:
            theta_prev, theta = theta, diag * theta - z[i - 1] ** 2 * theta_prev
    assert theta is not None
    roots = np.roots(np.asarray([float(c) for c in theta.all_coeffs()], dtype=float))
    return _sorted(roots.astype(np.complex128))


def geometry_chain(chain: Chain, study: StudyData) -> Chain:
    """``chain`` with its tendon end masses from the study's geometry instead of Table 1's rounding.

    Each tendon half weighs ρ π d²/4 · (L_mt - L_b)/2; the end points 0 (when element 0 is
    passive, type I) and n-1 carry one half each in Table 1 (0.000816 kg).
    """
    g = study.geometry
    half = (Fraction(str(study.tendon_density)) * Fraction(np.pi) * Fraction(str(g.tendon_diameter)) ** 2 / 4
            * (Fraction(str(g.musculotendon_length)) - Fraction(str(g.belly_length))) / 2)
    masses = list(chain.masses_exact)
    ends = [chain.n - 1] + ([0] if 0 not in chain.contractile else [])
    for j in ends:
        masses[j] = half
    total = sum((masses[j] for j in chain.contractile), Fraction(0))
    weights = tuple(masses[j] / total for j in chain.contractile)
    return replace(chain, name=f"{chain.name} (geometry tendon masses)", masses_exact=tuple(masses),
                   weights_exact=weights)


@dataclass(frozen=True)
class EigenComparison:
    """One column of Table 4: the study's values against ours, in the same (sorted) order."""

    study: Complex
    ours: Complex
    ours_geometry: Complex

    @staticmethod
    def _rel(a: Complex, b: Complex) -> NDArray[np.float64]:
        return np.abs(a - b) / np.abs(b)

    @property
    def rel_error(self) -> NDArray[np.float64]:
        return self._rel(self.ours, self.study)

    @property
    def rel_error_geometry(self) -> NDArray[np.float64]:
        return self._rel(self.ours_geometry, self.study)

    @property
    def fast(self) -> NDArray[np.bool_]:
        """Entries outside the slow cluster near -1/β (|λ| > 100 s⁻¹)."""
        return np.abs(self.study) > 100.0


def _sorted(ev: Complex) -> Complex:
    ev = np.asarray(ev, dtype=np.complex128)
    return ev[np.lexsort((-ev.imag, ev.real))]


def compare_eigenvalues(study: Complex, ours: Complex, ours_geometry: Complex) -> EigenComparison:
    if len(study) != len(ours):
        raise ValueError(f"{len(study)} study eigenvalues against {len(ours)} of ours")
    return EigenComparison(_sorted(study), _sorted(ours), _sorted(ours_geometry))


@dataclass(frozen=True)
class Table4:
    form: str
    des: EigenComparison
    ide: EigenComparison
    des_modes: ModeRoots
    ide_modes: ModeRoots
    tendon_half_mass: float          # [kg], from the geometry
    table_1_tendon_mass: float       # [kg]
    des_float64_roots: Complex       # float64 roots of det(M s² + L s + K)
    ide_float64_roots: Complex       # float64 roots of det Z (x_0 clamped)


def table_4(study: StudyData) -> Table4:
    chain = form(study.table_4_form)
    geo = geometry_chain(chain, study)
    des = compare_eigenvalues(study.table_4_des, des_eigenvalues(chain), des_eigenvalues(geo))
    ide = compare_eigenvalues(study.table_4_ide, ide_eigenvalues(ide_coefficients(chain)),
                              ide_eigenvalues(ide_coefficients(geo)))
    return Table4(form=chain.name, des=des, ide=ide, des_modes=mode_roots(chain),
                  ide_modes=mode_roots(chain, clamp_insertion=True),
                  tendon_half_mass=geo.masses[-1], table_1_tendon_mass=chain.masses[-1],
                  des_float64_roots=characteristic_polynomial_roots_float64(chain),
                  ide_float64_roots=characteristic_polynomial_roots_float64(chain, clamp_insertion=True))


@dataclass(frozen=True)
class RatioRow:
    form: str
    des_ratio: float
    ide_ratio: float
    low: float
    high: float

    @property
    def des_in_range(self) -> bool:
        return self.low <= self.des_ratio <= self.high

    @property
    def ide_in_range(self) -> bool:
        return self.low <= self.ide_ratio <= self.high


def table_3(study: StudyData, names: Sequence[str] | None = None) -> list[RatioRow]:
    rows = []
    for name in names or form_names():
        chain = form(name)
        low, high = study.table_3_range(name)
        rows.append(RatioRow(name, stiffness_ratio(des_eigenvalues(chain)),
                             stiffness_ratio(ide_eigenvalues(ide_coefficients(chain))), low, high))
    return rows
