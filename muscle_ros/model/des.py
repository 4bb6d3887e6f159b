"""The differential equation system (DES): all n points, 2n first-order states.

    M ẍ + L ẋ + K x = b_ext P_zew + b_act a

with K, L tridiagonal (element j joins point j and j+1; the last joins the
origin, x_n = 0), b_ext = -e_0 and (b_act)_j = p_j - p_{j-1}, p_j = P_j / a.
State z = [x; v].
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .chain import Chain
from .lti import ContinuousModel, Stepper
from .types import Drive, Solver

__all__ = ["chain_matrices", "output_matrices", "des_models", "des_stepper", "des_eigenvalues"]

Array = NDArray[np.float64]


def chain_matrices(chain: Chain) -> tuple[Array, Array, Array, Array]:
    """(M, L, K, B): mass, damping and stiffness matrices, input matrix for u = [P_zew, a]."""
    n = chain.n
    k = np.asarray(chain.stiffness)
    lam = np.asarray(chain.damping)

    def tridiag(e: Array) -> Array:
        # element j: +e_j on (j,j); -e_j on (j,j+1),(j+1,j); +e_j on (j+1,j+1) if j+1 < n
        diag = np.array(e, dtype=np.float64)
        diag[1:] += e[:-1]                    # e_j + e_{j-1}: the same sum in either order
        mat = np.diag(diag)
        j = np.arange(n - 1)
        mat[j, j + 1] = -e[:-1]
        mat[j + 1, j] = -e[:-1]
        return mat

    p = np.asarray(chain.internal_force_weights())
    b = np.zeros((n, 2))
    b[0, 0] = -1.0                      # P_zew acts -P_zew on point 0
    b[:, 1] = p - np.concatenate([[0.0], p[:-1]])   # +P_j on j, -P_j on j+1
    return np.diag(chain.masses), tridiag(lam), tridiag(k), b


def output_matrices(chain: Chain, drive: Drive) -> tuple[Array, Array]:
    """(C_xv, D) from [x; v] and u to out = [x, v, element forces, P_kurcz, F_origin]."""
    n = chain.n
    k, lam = np.asarray(chain.stiffness), np.asarray(chain.damping)
    p = np.asarray(chain.internal_force_weights())
    c = np.zeros((3 * n + 2, 2 * n))
    d = np.zeros((3 * n + 2, 2))
    c[: 2 * n, : 2 * n] = np.eye(2 * n)
    for j in range(n):
        row = 2 * n + j             # K_j(x_j - x_{j+1}) + L_j(v_j - v_{j+1}) - P_j
        c[row, j], c[row, n + j] = k[j], lam[j]
        if j + 1 < n:
            c[row, j + 1], c[row, n + j + 1] = -k[j], -lam[j]
        d[row, 1] = -p[j]
    c[3 * n + 1] = c[3 * n - 1]      # F_origin = K_{n-1} x_{n-1} + L_{n-1} v_{n-1}
    if drive is Drive.FORCE:
        d[3 * n, 0] = -1.0           # P_kurcz = -P_zew
    else:
        # P_kurcz = m_0 ẍ_0 + L_0(ẋ_0-ẋ_1) + K_0(x_0-x_1) - P_0; ẍ_0 = 0 inside a
        # ramp segment (the imposed motion is piecewise linear).
        c[3 * n], d[3 * n] = c[2 * n], d[2 * n]
    return c, d


def _state_matrices(chain: Chain) -> tuple[Array, Array]:
    m, lam, k, b = chain_matrices(chain)
    n = chain.n
    minv = np.diag(1.0 / np.diag(m))
    a = np.zeros((2 * n, 2 * n))
    a[:n, n:] = np.eye(n)
    a[n:, :n] = -minv @ k
    a[n:, n:] = -minv @ lam
    bb = np.zeros((2 * n, 2))
    bb[n:] = minv @ b
    return a, bb


def des_models(chain: Chain) -> dict[Drive, ContinuousModel]:
    n = chain.n
    a, b = _state_matrices(chain)
    models = {}
    for drive in Drive:
        ad, bd = a.copy(), b.copy()
        if drive is Drive.DISPLACEMENT:
            ad[n] = 0.0     # v̇_0 = 0: v_0 is set to the ramp rate before each step
            bd[n] = 0.0
        c, d = output_matrices(chain, drive)
        models[drive] = ContinuousModel(ad, bd, c, d, ix0=0, iv0=n)
    return models


def des_eigenvalues(chain: Chain) -> NDArray[np.complex128]:
    """Eigenvalues of the free chain (force drive), most negative real part first."""
    a, _ = _state_matrices(chain)
    ev = np.linalg.eigvals(a).astype(np.complex128, copy=False)    # real dtype when every root is real
    return ev[np.lexsort((ev.imag, ev.real))]


def des_stepper(chain: Chain, rate_hz: float = 1000.0) -> Stepper:
    ev = des_eigenvalues(chain)
    re = np.abs(ev.real)
    return Stepper(chain, Solver.DES, rate_hz, des_models(chain), {
        "solver": "des",
        "states": 2 * chain.n,
        "eigenvalues": [[float(e.real), float(e.imag)] for e in ev],
        "stiffness_ratio": float(re.max() / re.min()),
    })
