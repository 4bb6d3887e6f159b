"""DES/IDE static states against the closed-form series-chain solution.

Derived here from statics alone, independently of the solvers: in a static
state element j carries the spring force T_j = K_j (x_j - x_{j+1}); the point
balances give T_j - P_j = T_{j-1} - P_{j-1} = ... = P_kurcz for every element, so
    force drive:         P_kurcz = -P_zew,  T_j = P_kurcz + P_j
    displacement drive:  x_0 = Σ_k T_k / K_k  fixes  P_kurcz = (x_0 - Σ P_k/K_k) / Σ 1/K_k
and x_j = Σ_{k>=j} T_k / K_k  (x_n = 0 at the origin).
"""

import numpy as np
import pytest

from muscle_ros.model import Scenario, form, simulate

FORMS = ["M1_I_A1", "M1_II_C3", "M2_I_B2", "M2_II_A1", "M3_I_C1", "M3_II_B3"]


def closed_form(chain, p_kurcz: float, activation: float) -> np.ndarray:
    k = np.array(chain.stiffness)
    t = p_kurcz + activation * np.array(chain.internal_force_weights())
    return np.cumsum((t / k)[::-1])[::-1]


def hold(drive: str, **kw) -> Scenario:
    return Scenario.from_dict({"name": "hold", "phases": [{"name": "hold", "duration": 6.0, "drive": drive, **kw}]})


@pytest.mark.parametrize("solver", ["des", "ide"])
@pytest.mark.parametrize("name", FORMS)
def test_force_drive_static(name: str, solver: str) -> None:
    chain = form(name)
    r = simulate(chain, hold("force", external_force=7.5, activation=0.6), solver)
    x_exact = closed_form(chain, -7.5, 0.6)
    np.testing.assert_allclose(r.x[-1], x_exact, rtol=1e-10, atol=1e-10 * np.abs(x_exact).max())
    np.testing.assert_allclose(r.element_force[-1], -7.5, rtol=1e-10)
    assert r.f_origin[-1] == pytest.approx(-7.5, rel=1e-10)
    assert np.abs(r.v[-1]).max() < 1e-12


@pytest.mark.parametrize("solver", ["des", "ide"])
@pytest.mark.parametrize("name", FORMS)
def test_displacement_drive_static(name: str, solver: str) -> None:
    chain = form(name)
    x0 = -0.004
    r = simulate(chain, hold("displacement", displacement=x0, activation=0.8), solver)
    k = np.array(chain.stiffness)
    p = 0.8 * np.array(chain.internal_force_weights())
    pk = (x0 - np.sum(p / k)) / np.sum(1 / k)
    assert r.p_kurcz[-1] == pytest.approx(pk, rel=1e-10)
    assert r.f_origin[-1] == pytest.approx(pk, rel=1e-10)
    x_exact = closed_form(chain, pk, 0.8)
    assert x_exact[0] == pytest.approx(x0, rel=1e-12)
    np.testing.assert_allclose(r.x[-1], x_exact, rtol=1e-10, atol=1e-10 * abs(x0))


def test_isometric_value_of_spec_example() -> None:
    """M1_I_A1, x_0 = 0, a = 1: P_kurcz = -Σ(P_j/K_j)/Σ(1/K_j)."""
    chain = form("M1_I_A1")
    r = simulate(chain, hold("displacement", displacement=0.0, activation=1.0), "des")
    k = np.array(chain.stiffness)
    p = np.array(chain.internal_force_weights())
    assert r.p_kurcz[-1] == pytest.approx(-np.sum(p / k) / np.sum(1 / k), rel=1e-10)
    assert r.p_kurcz[-1] == pytest.approx(-9.7345800023988, rel=1e-9)
