"""The integro-differential equation (IDE) of the insertion point, stepped exactly.

    A_2 ẍ_0 + A_1 ẋ_0 + A_0 x_0 + Σ_i B_i y_i = -P_zew + P_0 + Σ_i Ĉ_i c_i
    y_i = ∫_0^t e^{s_i(t-τ)} x_0(τ) dτ,   c_i = ∫_0^t e^{s_i(t-τ)} a(τ) dτ,
    Ĉ_i = Σ_j C_ij p_j  (P_j = p_j a, p_j = F_max w_j).

Each memory term is a state advanced by exact recursion: ẏ_i = s_i y_i + x_0.
A_0 ≈ -5·10^8 N/m cancels against Σ B_i y_i ≈ +5·10^8 x_0 down to a static
stiffness of ~10^3 N/m.  Integrating the x_0-kernel by parts removes that
cancellation exactly: with ŷ_i = y_i + x_0/s_i,

    A_0 x_0 + Σ B_i y_i = K_s x_0 + Σ_i B_i ŷ_i,    K_s = A_0 - Σ B_i/s_i  (exact rational)
    dŷ_i/dt = s_i ŷ_i + ẋ_0/s_i                      (ŷ_i(0) = 0 from rest)

so the stepper carries ŷ_i (memory of ẋ_0) and never forms the cancelling sum.
Inner points: x_m = Σ_i E_mi y_i + Σ_i F̂_mi c_i = Σ E_mi ŷ_i + g_m x_0 + Σ F̂_mi c_i,
ẋ_m = Σ E_mi s_i ŷ_i + Σ F̂_mi (s_i c_i + a), g_m = -Σ E_mi/s_i exact.
State w = [x_0, v_0, ŷ_1..ŷ_N, c_1..c_N]; complex-conjugate modes are realified.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .chain import Chain
from .des import output_matrices
from .errors import ModelError
from .ide_coefficients import IdeCoefficients, ide_coefficients
from .lti import ContinuousModel, Stepper
from .types import Drive, Solver

__all__ = ["ide_models", "ide_stepper", "ide_eigenvalues"]

Array = NDArray[np.float64]


def _realify(s: NDArray[np.complex128]) -> NDArray[np.complex128]:
    """T with mode coordinates = T @ real coordinates (pairs as Re, Im)."""
    n = len(s)
    t = np.zeros((n, n), dtype=np.complex128)
    used: set[int] = set()
    for i in range(n):
        if i in used:
            continue
        if abs(s[i].imag) <= 1e-12 * max(1.0, abs(s[i])):
            t[i, i] = 1.0
            used.add(i)
            continue
        cand = [j for j in range(n) if j not in used and j != i]
        j = min(cand, key=lambda k: abs(s[k] - np.conj(s[i])))
        if abs(s[j] - np.conj(s[i])) > 1e-8 * abs(s[i]):
            raise ModelError("IDE: complex root without its conjugate")
        t[i, i], t[i, j] = 1.0, 1j        # mode i  = u + i w
        t[j, i], t[j, j] = 1.0, -1j       # mode j  = u - i w
        used |= {i, j}
    return t


def ide_models(chain: Chain, coef: IdeCoefficients | None = None,
               by_parts: bool = True) -> dict[Drive, ContinuousModel]:
    """The IDE as LTI models, one per drive.

    ``by_parts=False`` keeps the plain memory states y_i (ẏ_i = s_i y_i + x_0) and
    forms A_0 x_0 + Σ B_i y_i in float64, as the equation is written; it exists to
    measure what integrating by parts buys (``muscle-ros reproduce``).
    """
    coef = coef or ide_coefficients(chain)
    n, nm = chain.n, len(coef.s)
    p_all = np.asarray(chain.internal_force_weights())
    p = p_all[list(chain.contractile)]
    c_hat = coef.c @ p if p.size else np.zeros(nm, dtype=np.complex128)          # (N,)
    f_hat = coef.f.transpose(0, 2, 1) @ p if p.size else np.zeros((n - 1, nm), dtype=np.complex128)
    s = coef.s
    iy, ic = slice(2, 2 + nm), slice(2 + nm, 2 + 2 * nm)
    nz = 2 + 2 * nm
    a = np.zeros((nz, nz), dtype=np.complex128)
    b = np.zeros((nz, 2), dtype=np.complex128)
    m0 = coef.a2
    a[0, 1] = 1.0
    k_x0 = coef.static_stiffness if by_parts else coef.a0
    a[1, 0] = -k_x0 / m0
    a[1, 1] = -coef.a1 / m0
    a[1, iy] = -coef.b / m0
    a[1, ic] = c_hat / m0
    b[1, 0] = -1.0 / m0
    b[1, 1] = p_all[0] / m0                         # +P_0 (type II forms)
    a[iy, iy] = np.diag(s)
    if by_parts:
        a[iy, 1] = 1.0 / s
    else:
        a[iy, 0] = 1.0
    a[ic, ic] = np.diag(s)
    b[ic, 1] = 1.0
    # [x; v] of all points from w and u
    cxv = np.zeros((2 * n, nz), dtype=np.complex128)
    dxv = np.zeros((2 * n, 2), dtype=np.complex128)
    cxv[0, 0], cxv[n, 1] = 1.0, 1.0
    for mm in range(1, n):
        e = coef.e[mm - 1]
        cxv[mm, iy] = e
        cxv[mm, 0] = coef.static_gain[mm - 1] if by_parts else 0.0
        cxv[mm, ic] = f_hat[mm - 1]
        cxv[n + mm, iy] = e * s
        if not by_parts:
            cxv[n + mm, 0] = e.sum()                # ẋ_m = Σ E_mi (s_i y_i + x_0) + ...
        cxv[n + mm, ic] = f_hat[mm - 1] * s
        dxv[n + mm, 1] = f_hat[mm - 1].sum()
    t = np.zeros((nz, nz), dtype=np.complex128)
    t[0, 0] = t[1, 1] = 1.0
    tm = _realify(s)
    t[iy, iy] = tm
    t[ic, ic] = tm
    tinv = np.linalg.inv(t)

    def real(x: NDArray[np.complex128]) -> Array:
        if np.abs(x.imag).max(initial=0.0) > 1e-9 * max(1.0, np.abs(x).max(initial=0.0)):
            raise ModelError("IDE: realification left an imaginary part")
        return np.ascontiguousarray(x.real)

    models = {}
    for drive in Drive:
        c_sel, d_sel = output_matrices(chain, drive)        # from [x; v] and u to outputs
        c_full = c_sel @ cxv
        d_full = c_sel @ dxv + d_sel
        ad, bd = a.copy(), b.copy()
        if drive is Drive.DISPLACEMENT:
            ad[1] = 0.0
            bd[1] = 0.0
            # P_kurcz from the IDE itself: A_1 ẋ_0 + K_s x_0 + Σ B_i ŷ_i - P_0 - Σ Ĉ_i c_i
            row = 3 * n
            c_full[row] = 0.0
            c_full[row, 0] = k_x0
            c_full[row, 1] = coef.a1
            c_full[row, iy] = coef.b
            c_full[row, ic] = -c_hat
            d_full[row] = [0.0, -p_all[0]]
        models[drive] = ContinuousModel(real(tinv @ ad @ t), real(tinv @ bd), real(c_full @ t),
                                        real(d_full), ix0=0, iv0=1)
    return models


def ide_eigenvalues(coef: IdeCoefficients) -> NDArray[np.complex128]:
    """The kernel exponents s_i (roots of det Z), most negative real part first."""
    ev = coef.s
    return ev[np.lexsort((ev.imag, ev.real))]


def ide_stepper(chain: Chain, rate_hz: float = 1000.0) -> Stepper:
    coef = ide_coefficients(chain)
    ev = ide_eigenvalues(coef)
    return Stepper(chain, Solver.IDE, rate_hz, ide_models(chain, coef), {
        "solver": "ide",
        "states": 2 + 2 * len(coef.s),
        "eigenvalues": [[float(e.real), float(e.imag)] for e in ev],
        "coefficients": coef.to_json(),
    })
