"""Scenario files, sampling and validation."""

import numpy as np
import pytest

from muscle_ros.model import ConfigError, Drive, Scenario, form, scenario_names, simulate


def test_complex_exertion_from_config() -> None:
    sc = Scenario.load("complex")
    assert [p.name for p in sc.phases] == ["eccentric", "concentric", "isokinetic", "isometric", "step"]
    assert [p.reset for p in sc.phases] == [False, False, True, False, True]
    assert sc.duration == pytest.approx(5.0)
    assert {"complex", "eccentric_concentric", "isokinetic_isometric", "step"} <= set(scenario_names())


def test_sampling_holds_and_ramps() -> None:
    s = Scenario.load("isokinetic_isometric").sample(1000.0)
    assert s.steps == 2000 and all(d is Drive.DISPLACEMENT for d in s.drive)
    assert s.insertion_displacement[0] == pytest.approx(-1e-5)          # command at the step's end
    assert s.insertion_displacement[999] == pytest.approx(-0.01)
    assert np.all(s.insertion_displacement[1000:] == pytest.approx(-0.01))   # held where the ramp ended
    assert np.all(s.activation == 1.0)


def test_profiles_interpolate() -> None:
    sc = Scenario.from_dict({"name": "p", "phases": [{"name": "a", "duration": 0.01, "drive": "force",
                                                     "profile": {"activation": [[0, 0], [0.01, 1]],
                                                                 "external_force": [[0, 2], [1, 2]]}}]})
    s = sc.sample(1000.0)
    np.testing.assert_allclose(s.activation, np.arange(10) / 10)
    np.testing.assert_allclose(s.external_force, 2.0)


@pytest.mark.parametrize("phase,field", [
    ({"name": "a", "duration": -1, "drive": "force"}, "phases[0].duration"),
    ({"name": "a", "duration": 1, "drive": "torque"}, "phases[0].drive"),
    ({"name": "a", "duration": 1, "activation": 1.5}, "phases[0].activation"),
    ({"name": "a", "duration": 1, "speed": 1.5}, "phases[0].speed"),
    ({"name": "a", "duration": 1, "external_force": float("nan")}, "phases[0].external_force"),
    ({"name": "a", "duration": 1, "profile": {"activation": [[0, 2]]}}, "phases[0].profile.activation"),
])
def test_bad_phase_names_the_field(phase: dict, field: str) -> None:
    with pytest.raises(ConfigError) as err:
        Scenario.from_dict({"name": "bad", "phases": [phase]})
    assert err.value.field == field
    assert "allowed" in str(err.value)


def test_displacement_after_force_needs_a_start() -> None:
    with pytest.raises(ConfigError) as err:
        Scenario.from_dict({"phases": [{"name": "f", "duration": 1, "drive": "force"},
                                       {"name": "d", "duration": 1, "drive": "displacement"}]})
    assert err.value.field == "phases[1].displacement"


def test_unknown_scenario_lists_the_known_ones() -> None:
    with pytest.raises(ConfigError) as err:
        Scenario.load("marathon")
    assert "complex" in str(err.value)


def test_result_files_round_trip(tmp_path) -> None:
    r = simulate(form("M2_I_A1"), Scenario.load("step"), "ide")
    csv = np.genfromtxt(r.save(tmp_path / "r.csv"), delimiter=",", names=True)
    np.testing.assert_array_equal(csv["p_kurcz"], r.p_kurcz)
    npz = np.load(r.save(tmp_path / "r.npz"))
    np.testing.assert_array_equal(npz["x1"], r.x[:, 1])
    assert str(npz["solver"]) == "ide"
    with pytest.raises(ConfigError):
        r.save(tmp_path / "r.xlsx")
