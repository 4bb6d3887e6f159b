"""The model API rejects what it cannot honour, and leaves process-wide state alone."""

from __future__ import annotations

import mpmath as mp
import numpy as np
import pytest

import muscle_ros.model as model
from muscle_ros.model import ConfigError, Drive, Solver, form, make_stepper


@pytest.fixture(scope="module")
def chain():
    return form("M1_I_A1")


def _run(chain, drive, steps=50):
    st = make_stepper(chain, "des", 1000.0)
    for k in range(steps):
        st.step(5.0, 0.4, 1e-4 * k, drive=drive)
    return st.out.copy()


@pytest.mark.parametrize("drive", [Drive.FORCE, Drive.DISPLACEMENT])
def test_step_accepts_the_drive_or_its_string_value(chain, drive):
    ref = _run(chain, drive)
    np.testing.assert_array_equal(_run(chain, drive.value), ref)
    np.testing.assert_array_equal(_run(chain, drive.value.upper()), ref)


def test_force_and_displacement_drive_differ(chain):
    # guards the test above: "force" given as a string must not run displacement drive
    assert not np.allclose(_run(chain, "force"), _run(chain, Drive.DISPLACEMENT))


@pytest.mark.parametrize("bad", ["forse", "", 1, None, Solver.DES])
def test_step_rejects_anything_else_naming_drive_and_allowed_values(chain, bad):
    st = make_stepper(chain, "des", 1000.0)
    with pytest.raises(ConfigError) as exc:
        st.step(1.0, 0.5, drive=bad)
    assert exc.value.field == "drive"
    assert "force" in str(exc.value) and "displacement" in str(exc.value)
    assert st.steps == 0


def test_make_stepper_dispatches_through_a_registry_covering_every_solver(chain):
    assert set(model._BUILDERS) == set(Solver)
    assert make_stepper(chain, "ide").solver is Solver.IDE
    assert make_stepper(chain, Solver.DES).solver is Solver.DES


def test_make_stepper_raises_for_a_solver_without_builder(chain, monkeypatch):
    monkeypatch.setattr(model, "_BUILDERS", {Solver.DES: model._BUILDERS[Solver.DES]})
    with pytest.raises(ConfigError) as exc:
        make_stepper(chain, "ide")
    assert exc.value.field == "solver" and "'ide'" in str(exc.value)


@pytest.mark.parametrize("bad", ["rk4", "", "DES2"])
def test_make_stepper_rejects_unknown_solver_names(chain, bad):
    with pytest.raises(ConfigError) as exc:
        make_stepper(chain, bad)
    assert exc.value.field == "solver" and "des, ide" in str(exc.value)


def test_deriving_ide_coefficients_leaves_mpmath_precision_unchanged():
    from muscle_ros.model.ide_coefficients import derive_ide_coefficients

    before = mp.mp.dps
    derive_ide_coefficients(form("M1_I_A1"))
    assert mp.mp.dps == before
