"""Geometry/strain of a state, the isometric insertion force, `info` keys, and the IDE precision option."""

from __future__ import annotations

import json

import numpy as np
import pytest

from muscle_ros.cli import main
from muscle_ros.model import ConfigError, Scenario, chain_from_dict, form, simulate
from muscle_ros.model.geometry import (deformation, element_rest_lengths, geometry_of, isometric_force,
                                       isometric_state, tendon_elements)
from muscle_ros.model.ide import ide_stepper
from muscle_ros.model.ide_coefficients import Precision, _key, cache_dir, ide_coefficients


def test_isometric_force_is_not_f_max() -> None:
    chain = form("M1_I_A1")
    k = np.array(chain.stiffness)
    m = np.array(chain.masses)
    p = np.zeros(5)
    p[1:4] = 20.0 * m[1:4] / m[1:4].sum()                      # type I: belly elements, mass-proportional
    expected = -np.sum(p / k) / np.sum(1.0 / k)
    assert isometric_force(chain) == pytest.approx(expected, rel=1e-12)
    assert expected == pytest.approx(-9.7346, abs=1e-4)
    # and the DES settles there under the step exertion (x_0 = 0, a = 1)
    r = simulate(chain, Scenario.from_dict({"name": "hold", "phases": [
        {"name": "hold", "duration": 3.0, "drive": "displacement", "displacement": 0.0, "activation": 1.0}]}), "des")
    assert r.p_kurcz[-1] == pytest.approx(expected, rel=1e-9)


def test_deformation_of_a_state() -> None:
    chain = form("M1_II_B2")
    geo = geometry_of(chain)
    assert geo is not None and geo.tendon_length == pytest.approx(0.328 - 0.211986)
    rest = element_rest_lengths(chain, geo)
    assert sum(rest) == pytest.approx(0.328) and sum(rest[1:-1]) == pytest.approx(0.211986)
    assert tendon_elements(chain) == (4,) and tendon_elements(form("M1_I_B2")) == (0, 4)
    x, f = isometric_state(chain, 1.0, -0.002)
    d = deformation(chain, geo, x, f)
    assert x[0] == pytest.approx(-0.002)
    assert d.muscle_length == pytest.approx(0.328 + 0.002) and sum(d.element_length) == pytest.approx(0.330)
    assert d.muscle_strain == pytest.approx(0.002 / 0.328)
    assert d.tendon_stress[4] == pytest.approx(-f[4] / (np.pi * 0.002 ** 2)) and d.tendon_stress[4] > 0
    # a static state: every element carries P_kurcz, and the chain's own static solution agrees
    r = simulate(chain, Scenario.from_dict({"name": "hold", "phases": [
        {"name": "hold", "duration": 3.0, "drive": "displacement", "displacement": -0.002, "activation": 1.0}]}), "des")
    np.testing.assert_allclose(r.x[-1], x, rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(r.element_force[-1], f, rtol=1e-8)


def test_deformation_rejects_a_wrong_state() -> None:
    chain = form("M2_I_A1")
    with pytest.raises(ConfigError, match="state"):
        deformation(chain, geometry_of(chain), np.zeros(4), np.zeros(3))


def test_custom_chain_has_no_geometry(capsys) -> None:
    chain = chain_from_dict({"masses": [0.001, 0.1, 0.001], "stiffness": [3e4, 1e3, 3e4]})
    assert geometry_of(chain) is None


def test_info_json_reports_both_ratios_and_geometry(capsys) -> None:
    assert main(["info", "M1_I_B1", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    des = np.abs([e[0] for e in info["des_eigenvalues"]])
    ide = np.abs([e[0] for e in info["ide_eigenvalues"]])
    assert info["stiffness_ratio"] == pytest.approx(des.max() / des.min())
    assert info["ide_stiffness_ratio"] == pytest.approx(ide.max() / ide.min())
    assert 195200 <= info["ide_stiffness_ratio"] <= 251000 < info["stiffness_ratio"]    # Table 3, B
    assert "not the force at the insertion" in info["max_internal_force_meaning"]
    assert info["isometric_force"] == pytest.approx(isometric_force(form("M1_I_B1")))
    geo = info["geometry"]
    assert geo["belly_length"] == 0.211986 and geo["musculotendon_length"] == 0.328 and geo["tendon_diameter"] == 0.004
    assert len(geo["element_rest_lengths"]) == 5 and geo["tendon_elements"] == [0, 4]
    assert set(geo["isometric_state"]) >= {"element_strain", "muscle_strain", "tendon_stress", "belly_strain"}
    assert main(["info", "M1_I_A1"]) == 0
    text = capsys.readouterr().out
    assert "sum of the internal forces" in text and "-9.735 N" in text


def test_double_precision_never_reaches_the_cache_of_the_real_coefficients() -> None:
    chain = form("M2_I_B3")
    assert _key(chain, Precision.DOUBLE) != _key(chain, Precision.HIGH)
    dbl = ide_coefficients(chain, "double")
    high = ide_coefficients(chain)
    assert dbl.precision is Precision.DOUBLE and high.precision is Precision.HIGH
    assert (cache_dir() / f"{_key(chain, Precision.DOUBLE)}.json").is_file()
    assert json.loads((cache_dir() / f"{_key(chain)}.json").read_text())["precision"] == "high"
    # the real static stiffness is the exact rational (the series stiffness of the chain)
    assert high.static_stiffness == pytest.approx(1.0 / (1 / 15000 + 1 / 937.5 + 1 / 5000), rel=1e-15)
    # a cache hit returns what was asked for, and the stepper uses the 50-digit coefficients
    assert ide_coefficients(chain, Precision.DOUBLE).precision is Precision.DOUBLE
    st = ide_stepper(chain)
    assert st.description["coefficients"]["precision"] == "high"


def test_unknown_precision_is_a_clear_error() -> None:
    with pytest.raises(ConfigError, match="precision.*allowed: high, double"):
        ide_coefficients(form("M2_I_A1"), "quad")
