"""IDE coefficients of a chain, derived exactly (sympy, rationals) and rounded last.

Eliminate the inner points x_1..x_{n-1} in the Laplace domain (zero initial
state).  With x_0 clamped the inner points obey  Z(s) Y = e_1 z_0 X_0 + F P,
Z tridiagonal:  Z_ii = m_i s² + z_{i-1} + z_i,  Z_{i,i+1} = -z_i,  z_j = L_j s + K_j.
For a symmetric tridiagonal Z (Usmani 1994), with the continuants
    θ_0 = 1, θ_i = Z_ii θ_{i-1} - z_{i-1}² θ_{i-2}     (leading minors, det Z = θ_N)
    φ_{N+1} = 1, φ_i = Z_ii φ_{i+1} - z_i² φ_{i+2}     (trailing minors)
    G_ij = (Z⁻¹)_ij = θ_{i-1} φ_{j+1} Π_{k=i}^{j-1} z_k / θ_N      (i <= j).
Insertion:  (m_0 s² + z_0 - z_0² G_11) X_0 = -P_zew + P_0 + z_0 e_1ᵀ G F P.
z_0² G_11 = q + rem/θ_N (q constant), so A_2 = m_0, A_1 = L_0, A_0 = K_0 - q and
B_i = -rem(s_i)/θ_N'(s_i) at the simple roots s_i of θ_N; likewise C_ij, E_mi,
F_mji are residues of z_0 G_1· f_j, z_0 G_m1, (G f_j)_m.  Roots and residues are
found with mpmath at 50 digits, then rounded to float.

``Precision.DOUBLE`` instead rounds the exact polynomials to float64 and finds the
roots (numpy companion matrix) and residues (Horner) in float64, as a derivation
in ordinary double arithmetic would (the study's Matlab route).  It exists to
demonstrate what that costs (``muscle-ros reproduce``): the slow roots form a
tight cluster near -10 s⁻¹, and float64 roots/residues of that cluster are
wrong enough to spoil the IDE's statics.  Never use it for simulation.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mpmath as mp
import numpy as np
from numpy.typing import NDArray

from .chain import Chain
from .errors import ModelError
from .types import Parsable

__all__ = ["IdeCoefficients", "Precision", "ide_coefficients", "derive_ide_coefficients", "cache_dir"]

_DPS = 50
_VERSION = 2
Complex = NDArray[np.complex128]


class Precision(Parsable):
    """Arithmetic of the roots and residues: HIGH = 50-digit mpmath (the default),
    DOUBLE = float64 throughout (a demonstration of the study's failure, not for use)."""

    HIGH = "high"
    DOUBLE = "double"


@dataclass(frozen=True)
class IdeCoefficients:
    """A_2 ẍ_0 + A_1 ẋ_0 + A_0 x_0 + ∫ Σ_i B_i e^{s_i(t-τ)} x_0 dτ
         = -P_zew + P_0 + Σ_j ∫ Σ_i C_ij e^{s_i(t-τ)} P_j dτ,
    and the inner points  x_m = ∫ Σ_i E_mi e^{s_i(t-τ)} x_0 dτ + Σ_j ∫ Σ_i F_mji e^{s_i(t-τ)} P_j dτ.

    Index j of C and F runs over the chain's contractile elements in order.
    ``static_stiffness`` = A_0 - Σ B_i/s_i and ``static_gain[m]`` = -Σ_i E_mi/s_i are exact
    (from rationals) so the stepper never forms them from cancelling sums.
    ``b_over_s`` = B_i/s_i rounded from high precision.
    """

    a2: float
    a1: float
    a0: float
    q: float
    s: Complex                  # (N,)
    b: Complex                  # (N,)
    b_over_s: Complex           # (N,)
    c: Complex                  # (N, J)
    e: Complex                  # (n-1, N)
    f: Complex                  # (n-1, J, N)
    static_stiffness: float
    static_gain: NDArray[np.float64]   # (n-1,)
    precision: Precision = Precision.HIGH

    def to_json(self) -> dict[str, Any]:
        def cx(a: Complex) -> Any:
            # shape kept explicitly: an empty axis (no contractile element) must survive
            return {"shape": list(a.shape), "re": a.real.ravel().tolist(), "im": a.imag.ravel().tolist()}

        return {
            "version": _VERSION, "a2": self.a2, "a1": self.a1, "a0": self.a0, "q": self.q,
            "s": cx(self.s), "b": cx(self.b), "b_over_s": cx(self.b_over_s), "c": cx(self.c),
            "e": cx(self.e), "f": cx(self.f), "static_stiffness": self.static_stiffness,
            "static_gain": self.static_gain.tolist(), "precision": self.precision.value,
        }

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> "IdeCoefficients":
        def cx(a: Any) -> Complex:
            shape = tuple(a["shape"])
            re = np.asarray(a["re"], dtype=float).reshape(shape)
            return re + 1j * np.asarray(a["im"], dtype=float).reshape(shape)

        return cls(a2=d["a2"], a1=d["a1"], a0=d["a0"], q=d["q"], s=cx(d["s"]), b=cx(d["b"]),
                   b_over_s=cx(d["b_over_s"]), c=cx(d["c"]), e=cx(d["e"]), f=cx(d["f"]),
                   static_stiffness=d["static_stiffness"],
                   static_gain=np.asarray(d["static_gain"], dtype=float),
                   precision=Precision.parse(d.get("precision", Precision.HIGH.value)))


# sympy is imported where the derivation runs: a node that finds its
# coefficients in the cache starts without paying for the import.
def _poly(expr: Any, s: Any) -> Any:
    import sympy as sp

    return sp.Poly(expr, s, domain="QQ")


def _mpf(r: Any) -> mp.mpf:
    import sympy as sp

    r = sp.Rational(r)
    return mp.mpf(int(r.p)) / mp.mpf(int(r.q))


def _roots(det: Any) -> list[mp.mpc]:
    """Simple roots of det in high precision (Durand-Kerner, then Newton polish)."""
    coeffs = [_mpf(c) for c in det.all_coeffs()]
    lead = coeffs[0]
    coeffs = [c / lead for c in coeffs]
    roots = mp.polyroots(coeffs, maxsteps=500, extraprec=4 * _DPS)
    d1 = [c * (len(coeffs) - 1 - k) for k, c in enumerate(coeffs[:-1])]
    polished = []
    for r in roots:
        for _ in range(5):
            r = r - mp.polyval(coeffs, r) / mp.polyval(d1, r)
        polished.append(mp.mpc(r))
    for i, a in enumerate(polished):
        for b in polished[i + 1:]:
            if abs(a - b) <= mp.mpf(10) ** (-_DPS // 2) * max(abs(a), 1):
                raise ModelError("IDE: det Z(s) has a repeated root; the residue form needs simple roots")
    # real roots first, by real part; complex pairs as (upper, lower)
    def key(z: mp.mpc) -> tuple[float, float]:
        return (float(z.real), -float(z.imag))

    return sorted(polished, key=key)


def _roots_double(det: Any) -> list[complex]:
    """Roots of det from its float64 coefficients (numpy: companion-matrix eigenvalues)."""
    roots = np.roots(np.asarray([float(c) for c in det.all_coeffs()], dtype=float)).astype(np.complex128)
    return sorted((complex(r) for r in roots), key=lambda z: (z.real, -z.imag))


def derive_ide_coefficients(chain: Chain, precision: Precision | str = Precision.HIGH) -> IdeCoefficients:
    """The exact derivation (seconds for the largest presets); see ``ide_coefficients`` for the cache.

    ``precision`` DOUBLE finds roots and residues in float64 and forms the static
    stiffness and gains from those float64 sums (see the module docstring).
    Works at ``_DPS`` digits locally (``mp.workdps``): mpmath's process-wide precision is unchanged.
    """
    precision = Precision.parse(precision)
    with mp.workdps(_DPS):
        return _derive(chain, precision)


def _derive(chain: Chain, precision: Precision) -> IdeCoefficients:
    import sympy as sp

    s = sp.Symbol("s")
    n = chain.n
    nin = n - 1
    m = [sp.Rational(x.numerator, x.denominator) for x in chain.masses_exact]
    kk = [sp.Rational(x.numerator, x.denominator) for x in chain.stiffness_exact]
    beta = sp.Rational(chain.damping_exact.numerator, chain.damping_exact.denominator)
    z = [_poly(beta * k * s + k, s) for k in kk]                    # element impedances
    diag = {i: _poly(m[i] * s**2, s) + z[i - 1] + z[i] for i in range(1, n)}
    one = _poly(1, s)
    theta = {0: one, 1: diag[1]}
    for i in range(2, nin + 1):
        theta[i] = diag[i] * theta[i - 1] - z[i - 1] ** 2 * theta[i - 2]
    phi = {nin + 1: one, nin: diag[nin]}
    for i in range(nin - 1, 0, -1):
        phi[i] = diag[i] * phi[i + 1] - z[i] ** 2 * phi[i + 2]
    det = theta[nin]

    def gnum(i: int, j: int) -> Any:
        """θ_N · G_ij (inner indices 1..N)."""
        i, j = min(i, j), max(i, j)
        out = theta[i - 1] * phi[j + 1]
        for k in range(i, j):
            out = out * z[k]
        return out

    def gf(mm: int, j: int) -> Any:
        """θ_N · (G f_j)_m: P_j acts +1 on point j (inner if j >= 1) and -1 on point j+1."""
        out = -gnum(mm, j + 1)
        if j >= 1:
            out = out + gnum(mm, j)
        return out

    double = precision is Precision.DOUBLE
    ddet = det.diff(s)
    if double:
        roots: list[Any] = _roots_double(det)
        dcoef_f = np.asarray([float(c) for c in ddet.all_coeffs()], dtype=float)
        ddet_at: list[Any] = [complex(np.polyval(dcoef_f, r)) for r in roots]
    else:
        roots = _roots(det)
        dcoef = [_mpf(c) for c in ddet.all_coeffs()]
        ddet_at = [mp.polyval(dcoef, r) for r in roots]

    def residues(num: Any) -> list[Any]:
        if num.degree() >= det.degree():
            raise ModelError("IDE: kernel is not strictly proper")
        if double:
            coef_f = np.asarray([float(c) for c in num.all_coeffs()], dtype=float)
            return [complex(np.polyval(coef_f, r)) / d for r, d in zip(roots, ddet_at, strict=True)]
        coef = [_mpf(c) for c in num.all_coeffs()]
        return [mp.polyval(coef, r) / d for r, d in zip(roots, ddet_at, strict=True)]

    nx = z[0] ** 2 * gnum(1, 1)
    q_exact = sp.Rational(nx.LC(), det.LC())
    rem = nx - det * q_exact
    b = [-r for r in residues(rem)]
    c = [[r for r in residues(z[0] * gf(1, j))] for j in chain.contractile]
    e = [residues(z[0] * gnum(mm, 1)) for mm in range(1, n)]
    f = [[residues(gf(mm, j)) for j in chain.contractile] for mm in range(1, n)]
    if double:      # what a float64 derivation has: the cancelling sums themselves
        k_net: Any = float(kk[0] - q_exact) - sum(complex(bi / r) for bi, r in zip(b, roots, strict=True)).real
        gain: list[Any] = [-sum(complex(ei / r) for ei, r in zip(row, roots, strict=True)).real for row in e]
    else:
        det0 = det.eval(0)
        k_net = kk[0] - nx.eval(0) / det0
        gain = [kk[0] * gnum(mm, 1).eval(0) / det0 for mm in range(1, n)]

    def arr(v: Any) -> Complex:
        return np.vectorize(complex, otypes=[np.complex128])(np.asarray(v, dtype=object)) \
            if len(v) else np.zeros(0, dtype=np.complex128)

    s_arr = arr(roots)
    return IdeCoefficients(
        a2=float(m[0]), a1=float(beta * kk[0]), a0=float(kk[0] - q_exact), q=float(q_exact),
        s=s_arr, b=arr(b), b_over_s=arr([bi / r for bi, r in zip(b, roots, strict=True)]),
        c=arr([list(col) for col in zip(*c, strict=True)]) if c else np.zeros((len(roots), 0), dtype=np.complex128),
        e=arr(e), f=np.asarray([[list(map(complex, row)) for row in fm] for fm in f],
                               dtype=np.complex128).reshape(nin, len(chain.contractile), len(roots)),
        static_stiffness=float(k_net), static_gain=np.asarray([float(g) for g in gain]), precision=precision,
    )


def cache_dir() -> Path:
    root = os.environ.get("MUSCLE_ROS_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "muscle_ros")
    return Path(root) / "ide"


def _key(chain: Chain, precision: Precision = Precision.HIGH) -> str:
    d = chain.to_dict()
    d.pop("name")
    d.pop("max_internal_force")
    d.pop("metadata", None)                 # geometry does not enter the dynamics
    d["version"] = _VERSION
    if precision is not Precision.HIGH:     # a float64 derivation never shares a file with the real one
        d["precision"] = precision.value
    return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:24]


def ide_coefficients(chain: Chain, precision: Precision | str = Precision.HIGH) -> IdeCoefficients:
    """Coefficients of ``chain``, from the on-disk cache when derived before.

    The cache is keyed by ``precision`` too, and a file is only used when the
    precision recorded in it matches: float64 coefficients cannot reach a stepper
    that asked for the 50-digit ones.
    """
    precision = Precision.parse(precision)
    path = cache_dir() / f"{_key(chain, precision)}.json"
    try:
        with path.open() as fh:
            data = json.load(fh)
        if data.get("version") == _VERSION and data.get("precision", Precision.HIGH.value) == precision.value:
            return IdeCoefficients.from_json(data)
    except (OSError, ValueError, KeyError):
        pass
    coef = derive_ide_coefficients(chain, precision)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(json.dumps(coef.to_json()))
        os.replace(tmp, path)
    except OSError:
        pass            # a read-only cache only costs the derivation next time
    return coef
