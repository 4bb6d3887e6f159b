"""Exactness of the stepper: a 40-digit reference, rate invariance, eigenvalues."""

import mpmath as mp
import numpy as np
import pytest
import scipy.linalg

from muscle_ros.model import Drive, Scenario, form, make_stepper, simulate
from muscle_ros.model.des import des_eigenvalues, des_models
from muscle_ros.model.ide_coefficients import ide_coefficients


def independent_matrices(chain):
    """M, L, K built from the element list directly (not the solver's code)."""
    n = chain.n
    m = np.diag(chain.masses)
    k = np.zeros((n, n))
    lam = np.zeros((n, n))
    for j, (kj, lj) in enumerate(zip(chain.stiffness, chain.damping, strict=True)):
        ends = [j, j + 1] if j + 1 < n else [j]
        for a in ends:
            for b in ends:
                sign = 1.0 if a == b else -1.0
                k[a, b] += sign * kj
                lam[a, b] += sign * lj
    return m, lam, k


@pytest.mark.parametrize("name", ["M1_I_A1", "M2_II_C3", "M3_I_B2", "M3_II_A1"])
def test_des_eigenvalues_are_the_chains(name: str) -> None:
    chain = form(name)
    m, lam, k = independent_matrices(chain)
    n = chain.n
    # generalized eigenproblem of the linearised quadratic pencil  λ² M + λ L + K
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-k, -lam]])
    b = np.block([[np.eye(n), np.zeros((n, n))], [np.zeros((n, n)), m]])
    ref = scipy.linalg.eigvals(a, b)
    ref = np.sort_complex(ref)
    got = np.sort_complex(des_eigenvalues(chain))
    np.testing.assert_allclose(got, ref, rtol=1e-9)
    assert got.real.min() / got.real.max() > 1e4 and -11 < got.real.max() < -9     # stiff: 4+ decades


@pytest.mark.parametrize("name", ["M1_I_A1", "M3_I_A1"])
def test_ide_kernel_exponents_and_coefficients(name: str) -> None:
    chain = form(name)
    c = ide_coefficients(chain)
    m, lam, k = independent_matrices(chain)
    # inner points with x_0 clamped: det(s² M_y + s L_y + K_y) = 0 at every s_i
    my, ly, ky = m[1:, 1:], lam[1:, 1:], k[1:, 1:]
    inner = np.block([[np.zeros_like(my), np.eye(len(my))],
                      [-np.linalg.solve(my, ky), -np.linalg.solve(my, ly)]])
    np.testing.assert_allclose(np.sort_complex(c.s), np.sort_complex(np.linalg.eigvals(inner)), rtol=1e-8)
    # A_2 = m_0, A_1 = L_0, and q = lim z_0² G_11 = L_0² / m_1 (high-frequency limit)
    assert c.a2 == chain.masses[0] and c.a1 == pytest.approx(chain.damping[0])
    assert c.q == pytest.approx(chain.damping[0] ** 2 / chain.masses[1], rel=1e-12)
    assert c.a0 == pytest.approx(chain.stiffness[0] - c.q, rel=1e-12)
    # net static stiffness is that of the series chain
    assert c.static_stiffness == pytest.approx(1 / np.sum(1 / np.array(chain.stiffness)), rel=1e-12)
    # the reduced equation's characteristic roots are the DES eigenvalues:
    # D(λ) = A_2 λ² + A_1 λ + A_0 + Σ B_i/(λ - s_i) vanishes there (checked relative to its terms)
    for lam_ in des_eigenvalues(chain)[-3:]:
        terms = np.concatenate([[c.a2 * lam_ ** 2, c.a1 * lam_, c.a0], c.b / (lam_ - c.s)])
        assert abs(terms.sum()) < 1e-7 * np.abs(terms).max()


@pytest.mark.parametrize("solver", ["des", "ide"])
def test_zoh_step_matches_40_digit_matrix_exponential(solver: str) -> None:
    """Step response at the samples equals z(t) = ∫_0^t e^{Aτ} dτ B u from mpmath at 40 digits."""
    chain = form("M1_I_A1")
    a, b = (des_models(chain)[Drive.FORCE].a, des_models(chain)[Drive.FORCE].b)
    st = make_stepper(chain, solver, 1000.0)
    u = np.array([10.0, 0.7])
    with mp.workdps(40):
        nz = a.shape[0]
        for k in range(1, 41):
            st.step(u[0], u[1])
            if k in (1, 2, 5, 40):
                t = k * 1e-3
                gen = np.zeros((nz + 2, nz + 2))
                gen[:nz, :nz], gen[:nz, nz:] = a * t, b * t
                e = mp.expm(mp.matrix(gen.tolist()))
                z = np.array([float(e[i, nz]) * u[0] + float(e[i, nz + 1]) * u[1] for i in range(nz)])
                np.testing.assert_allclose(st.x, z[:chain.n], rtol=1e-11, atol=1e-13 * np.abs(z[:chain.n]).max())


@pytest.mark.parametrize("solver", ["des", "ide"])
def test_exact_at_any_rate(solver: str) -> None:
    """Piecewise-constant force and piecewise-linear displacement are exact at 1 kHz and 5 kHz alike."""
    chain = form("M3_II_B1")
    sc = Scenario.load("complex")
    slow = simulate(chain, sc, solver, 1000.0)
    fast = simulate(chain, sc, solver, 5000.0)
    np.testing.assert_allclose(fast.t[::5], slow.t)
    for field in ("x", "v", "p_kurcz", "f_origin"):
        a, b = getattr(fast, field)[::5], getattr(slow, field)
        assert np.abs(a - b).max() <= 1e-9 * np.abs(b).max(), field


def test_unforced_chain_dissipates() -> None:
    chain = form("M2_I_A1")
    m, lam, k = independent_matrices(chain)
    st = make_stepper(chain, "des")
    rng = np.random.default_rng(1)
    st.state = np.concatenate([rng.normal(0, 1e-3, chain.n), rng.normal(0, 1e-2, chain.n)])
    energy = []
    for _ in range(1500):
        st.step(0.0, 0.0)
        x, v = st.x, st.v
        energy.append(0.5 * v @ m @ v + 0.5 * x @ k @ x)
    e = np.array(energy)
    assert np.all(np.diff(e) <= 1e-15 * e[0]) and e[-1] < 1e-9 * e[0]
