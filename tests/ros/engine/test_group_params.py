"""Group node parameters (pure): nested names, group defaults, errors naming <muscle>.<key>."""

from __future__ import annotations

import pytest

from muscle_ros.model import Drive, Solver
from muscle_ros.ros.errors import ParameterError
from muscle_ros.ros.engine.group_params import (
    GROUP_KEYS,
    PER_MUSCLE_KEYS,
    build_chains,
    parse_group,
)
from muscle_ros.ros.engine.params import DEFAULTS, parse_params

ARM_EXAMPLE = {"rate_hz": 1000.0, "muscles": ["biceps", "triceps", "brachialis"], "solver": "des", "drive": "force",
         "biceps.form": "M1_I_A1", "triceps.form": "M3_II_B2", "triceps.solver": "ide",
         "brachialis.form": "M2_I_A1", "brachialis.drive": "displacement"}


def test_the_arm_example():
    g = parse_group(ARM_EXAMPLE)
    assert g.names == ("biceps", "triceps", "brachialis") and g.m == 3 and not g.per_muscle_topics
    by = {s.name: s.params for s in g.muscles}
    assert by["biceps"].solver is Solver.DES and by["triceps"].solver is Solver.IDE
    assert by["brachialis"].drive is Drive.DISPLACEMENT and by["biceps"].drive is Drive.FORCE
    assert by["triceps"].form == "M3_II_B2"
    assert g.node.rate_hz == 1000.0 and all(p.rate_hz == 1000.0 for p in by.values())
    assert [c.name for c in build_chains(g)] == ["M1_I_A1", "M3_II_B2", "M2_I_A1"]


def test_group_defaults_then_muscle_overrides():
    g = parse_group({"muscles": ["a", "b"], "max_internal_force": 30.0, "force_limit": 50.0,
                     "b.max_internal_force": 5.0, "b.stale_timeout_s": 0.0, "per_muscle_topics": True})
    a, b = (s.params for s in g.muscles)
    assert a.max_internal_force == 30.0 and b.max_internal_force == 5.0
    assert a.force_limit == b.force_limit == 50.0 and b.stale_timeout_s == 0.0
    assert a.form == DEFAULTS.form and g.per_muscle_topics


def test_round_trip_through_flat_ros_parameters():
    g = parse_group(ARM_EXAMPLE)
    assert parse_group(g.as_ros()) == g
    assert set(PER_MUSCLE_KEYS) <= set(DEFAULTS.as_ros()) and set(GROUP_KEYS) >= set(DEFAULTS.as_ros())


@pytest.mark.parametrize("extra,name,allowed", [
    ({"triceps.solver": "rk4"}, "triceps.solver", "des, ide"),
    ({"biceps.drive": "sideways"}, "biceps.drive", "force, displacement"),
    ({"biceps.max_internal_force": -1.0}, "biceps.max_internal_force", ">= 0"),
    ({"biceps.force_limit": 0.0}, "biceps.force_limit", "> 0"),
    ({"biceps.colour": "red"}, "biceps.colour", "per-muscle keys form, solver, drive"),
    ({"biceps.rate_hz": 500.0}, "biceps.rate_hz", "per-muscle keys"),
    ({"deltoid.form": "M1_I_A1"}, "deltoid.form", "a muscle of 'muscles' (biceps, triceps, brachialis)"),
    ({"colour": "red"}, "colour", "a group parameter"),
    ({"solver": "rk4"}, "solver", "des, ide"),
    ({"rate_hz": 0.0}, "rate_hz", "> 0"),
    ({"per_muscle_topics": "yes"}, "per_muscle_topics", "true or false"),
])
def test_bad_entries_name_the_key_and_the_allowed_values(extra, name, allowed):
    with pytest.raises(ParameterError) as exc:
        parse_group({**ARM_EXAMPLE, **extra})
    assert exc.value.name == name and allowed in str(exc.value), str(exc.value)
    assert f"parameter '{name}'" in str(exc.value)


def test_per_muscle_errors_reuse_the_single_node_validation():
    with pytest.raises(ParameterError) as single:
        parse_params({"solver": "rk4"})
    with pytest.raises(ParameterError) as group:
        parse_group({**ARM_EXAMPLE, "triceps.solver": "rk4"})
    assert group.value.allowed == single.value.allowed


@pytest.mark.parametrize("muscles", [[], "biceps", ["a", "a"], ["a b"], ["rate_hz"], [1, 2], None])
def test_bad_muscle_lists(muscles):
    raw = {"muscles": muscles} if muscles is not None else {}
    with pytest.raises(ParameterError) as exc:
        parse_group(raw)
    assert exc.value.name == "muscles"


def test_bad_form_names_the_muscle():
    g = parse_group({"muscles": ["a", "b"], "b.form": "M9_X_Z9"})
    with pytest.raises(ParameterError) as exc:
        build_chains(g)
    assert exc.value.name == "b.form" and "M1_I_A1" in exc.value.allowed


def test_ros_standard_parameters_are_ignored():
    g = parse_group({"muscles": ["a"], "use_sim_time": False, "start_type_description_service": True,
                     "qos_overrides./x.publisher.depth": 5})
    assert g.names == ("a",)


@pytest.mark.parametrize("value, every", [(0.0, 1), (0, 1), (1000.0, 1), (100.0, 10), (250, 4), (1.0, 1000)])
def test_surface_points_rate_is_the_rate_over_whole_ticks(value, every):
    g = parse_group({"muscles": ["a"], "surface_points_rate_hz": value})
    assert g.surface_points_every == every
    assert parse_group(g.as_ros()) == g                            # the bag's parameters parse back


@pytest.mark.parametrize("value", [300.0, 2000.0, -1.0, float("nan"), "100", True])
def test_a_surface_points_rate_that_is_no_whole_number_of_ticks_is_refused_by_name(value):
    with pytest.raises(ParameterError, match="surface_points_rate_hz") as exc:
        parse_group({"muscles": ["a"], "surface_points_rate_hz": value})
    assert "rate_hz / N" in str(exc.value)
