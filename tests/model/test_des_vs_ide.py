"""DES and IDE agree for every form, and for random valid chains (property test)."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from muscle_ros.model import Scenario, chain_from_dict, form, form_names, make_stepper
from muscle_ros.model.compare import compare_form, max_relative_difference
from muscle_ros.model.simulate import simulate
from model_support import short_scenario

COMPLEX = Scenario.load("complex")


@pytest.mark.usefixtures("ide_cache_all_forms")
@pytest.mark.parametrize("name", form_names())
def test_form_agrees_on_complex_exertion(name: str) -> None:
    c = compare_form(form(name), COMPLEX)
    assert list(c.phases) == ["eccentric", "concentric", "isokinetic", "isometric", "step"]
    for phase, v in c.phases.items():
        assert np.isfinite(v["des"]) and abs(v["error_percent"]) <= 1e-7, (phase, v)
    assert c.max_rel_dynamic_error <= 1e-6
    # the drive decides the reported quantity
    assert c.phases["eccentric"]["quantity"] == "x0" and c.phases["step"]["quantity"] == "p_kurcz"


SHORT = short_scenario(0.15, 0.1)


@st.composite
def chains(draw):
    n = draw(st.integers(2, 6))
    masses = draw(st.lists(st.floats(5e-4, 0.15), min_size=n, max_size=n))
    stiffness = draw(st.lists(st.floats(300.0, 30000.0), min_size=n, max_size=n))
    damping = draw(st.sampled_from([0.1, 0.05, 0.02, 0.005]))
    contractile = draw(st.lists(st.integers(0, n - 2), unique=True, min_size=0, max_size=n - 1))
    return chain_from_dict({"name": "random", "masses": [round(m, 6) for m in masses],
                            "stiffness": [round(k, 1) for k in stiffness], "damping_factor": damping,
                            "contractile": sorted(contractile)})


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(chains())
def test_random_chains_des_ide_agree_and_dissipate(chain) -> None:
    des = simulate(chain, SHORT, "des")
    ide = simulate(chain, SHORT, "ide")
    assert np.all(np.isfinite(ide.x))
    assert max_relative_difference(des, ide) <= 1e-6
    # unforced from a perturbed state: the mechanical energy never grows and decays
    stp = make_stepper(chain, "des")
    rng = np.random.default_rng(0)
    stp.state = np.concatenate([rng.normal(0, 1e-3, chain.n), np.zeros(chain.n)])
    m = np.diag(chain.masses)
    kk = np.array(chain.stiffness)

    def energy() -> float:
        x = np.append(stp.x, 0.0)
        return float(0.5 * stp.v @ m @ stp.v + 0.5 * np.sum(kk * (x[:-1] - x[1:]) ** 2))

    stp.step(0.0, 0.0)
    e = [energy()]
    for _ in range(400):
        stp.step(0.0, 0.0)
        e.append(energy())
    assert np.all(np.diff(e) <= 1e-12 * e[0]) and e[-1] < e[0]
