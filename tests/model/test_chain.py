"""Forms from config/forms.yaml, custom chains, validation messages."""

from fractions import Fraction

import pytest
import yaml

from muscle_ros.model import ConfigError, chain_from_dict, form, form_names, load_chain


def test_54_forms_named_as_in_spec() -> None:
    names = form_names()
    assert len(names) == 54 == len(set(names))
    assert names[0] == "M1_I_A1" and "M3_II_C3" in names and "M2_II_B1" in names


def test_m1_i_a1_matches_spec_example() -> None:
    c = form("M1_I_A1")
    assert c.stiffness == (30000.0, 5000.0, 1500.0, 5000.0, 30000.0)
    assert c.masses == (0.000816, 0.017712, 0.108275, 0.017712, 0.000816)
    assert c.damping == pytest.approx((3000.0, 500.0, 150.0, 500.0, 3000.0))
    assert c.contractile == (1, 2, 3)          # type I: insertion tendon passive
    p = c.internal_force_weights()
    assert sum(p) == pytest.approx(20.0) and p[0] == 0.0 and p[4] == 0.0
    assert p[2] == pytest.approx(20.0 * 0.108275 / (0.017712 + 0.108275 + 0.017712))


@pytest.mark.parametrize("name,k0,kn", [("M1_II_B1", 4286, 15000), ("M2_I_C2", 15000, 5000),
                                        ("M3_II_A3", 2500, 30000), ("M2_II_B2", 3750, 15000)])
def test_modification_letters_and_digits(name: str, k0: float, kn: float) -> None:
    c = form(name)
    assert c.stiffness[0] == k0 and c.stiffness[-1] == kn
    if "_II_" in name:
        assert c.contractile == tuple(range(0, c.n - 1))


def test_masses_exact_rationals() -> None:
    assert form("M3_I_A1").masses_exact[3] == Fraction("0.0819927")


def test_unknown_form_names_field_and_allowed() -> None:
    with pytest.raises(ConfigError) as err:
        form("M4_I_A1")
    assert err.value.field == "form" and "M{1,2,3}" in str(err.value)


@pytest.mark.parametrize("d,field", [
    ({"masses": [0.1, 0.1], "stiffness": [100.0]}, "stiffness"),
    ({"masses": [0.1, -0.1], "stiffness": [100.0, 100.0]}, "masses[1]"),
    ({"masses": [0.1, 0.1], "stiffness": [100.0, 0.0]}, "stiffness[1]"),
    ({"masses": [0.1], "stiffness": [100.0]}, "masses"),
    ({"masses": [0.1, 0.1, 0.1], "stiffness": [1, 1, 1], "contractile": [2]}, "contractile"),
    ({"masses": [0.1, 0.1, 0.1], "stiffness": [1, 1, 1], "contractile": "all"}, "contractile"),
    ({"masses": [0.1, 0.1], "stiffness": [1, 1], "colour": "red"}, "colour"),
    ({"masses": [0.1, "x"], "stiffness": [1, 1]}, "masses[1]"),
    ({"masses": [0.1, 0.1], "stiffness": [1, 1], "damping_factor": 0}, "damping"),
])
def test_custom_chain_validation(d: dict, field: str) -> None:
    with pytest.raises(ConfigError) as err:
        chain_from_dict(d)
    assert err.value.field == field, str(err.value)


def test_custom_chain_from_yaml(tmp_path) -> None:
    path = tmp_path / "arm.yaml"
    path.write_text(yaml.safe_dump({"name": "biceps4", "masses": [0.001, 0.05, 0.05, 0.001],
                                    "stiffness": [20000, 2000, 2000, 20000], "damping_factor": 0.05,
                                    "contractile": [1, 2], "weights": [1, 3], "max_internal_force": 40}))
    c = load_chain(path)
    assert c.name == "biceps4" and c.n == 4
    assert c.internal_force_weights() == pytest.approx((0.0, 10.0, 30.0, 0.0))
    assert c.damping == pytest.approx((1000.0, 100.0, 100.0, 1000.0))
    assert chain_from_dict(c.to_dict()) == c
