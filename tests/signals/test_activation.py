"""First-order activation dynamics: exact per tick, the two time constants, the shape, resets."""

from __future__ import annotations

import math

import numpy as np
import pytest

from muscle_ros.signals import ActivationDynamics, ActivationKind, ActivationParams, shape

FIRST = ActivationParams(ActivationKind.FIRST_ORDER)


def test_step_up_follows_the_activation_time_constant_and_down_the_deactivation_one():
    dyn = ActivationDynamics([FIRST], 1000.0)
    a = [0.0]
    for _ in range(200):
        a.append(float(dyn.step(np.array([1.0]))[0]))
    up = math.exp(-0.001 / 0.010)
    for k in range(200):
        assert abs((1.0 - a[k + 1]) - (1.0 - a[k]) * up) <= 1e-12
    assert a[10] == pytest.approx(1 - math.exp(-1.0), rel=1e-12)     # one time constant: 63 %
    top = a[-1]
    down = math.exp(-0.001 / 0.040)
    b = [top]
    for _ in range(200):
        b.append(float(dyn.step(np.array([0.0]))[0]))
    for k in range(200):
        assert abs(b[k + 1] - b[k] * down) <= 1e-12
    assert b[40] == pytest.approx(top * math.exp(-1.0), rel=1e-12)


def test_the_time_constant_follows_the_sign_of_u_minus_a_per_muscle():
    dyn = ActivationDynamics([FIRST, ActivationParams(ActivationKind.FIRST_ORDER, 0.02, 0.08)], 500.0)
    dyn.state[:] = [0.5, 0.5]
    out = dyn.step(np.array([0.7, 0.2]))
    assert out[0] == 0.7 + (0.5 - 0.7) * math.exp(-0.002 / 0.010)
    assert out[1] == 0.2 + (0.5 - 0.2) * math.exp(-0.002 / 0.08)


def test_shape_factor_and_passthrough_without_dynamics():
    a = np.linspace(0, 1, 11)
    np.testing.assert_array_equal(shape(a, np.zeros(11)), a)
    s = shape(a, np.full(11, -2.0))
    np.testing.assert_allclose(s, (np.exp(-2 * a) - 1) / (np.exp(-2) - 1), rtol=1e-14)
    assert s[0] == 0.0 and s[-1] == pytest.approx(1.0, rel=1e-15) and np.all(s[1:-1] > a[1:-1])
    dyn = ActivationDynamics([ActivationParams(), ActivationParams(ActivationKind.FIRST_ORDER, shape_factor=-2.0)],
                             1000.0)
    out = dyn.step(np.array([1.0, 1.0]), passthrough=np.array([0.3, 0.9]))
    lin = 1.0 - math.exp(-0.1)
    assert out[0] == 0.3 and out[1] == pytest.approx(math.expm1(-2 * lin) / math.expm1(-2), rel=1e-15)
    dyn.reset(np.array([False, True]))
    assert dyn.state[1] == 0.0 and dyn.state[0] != 0.0


def test_run_equals_stepping_and_bad_parameters_are_refused():
    u = np.random.default_rng(1).uniform(0, 1, (300, 3))
    params = [FIRST, ActivationParams(ActivationKind.FIRST_ORDER, 0.015, 0.05, -1.5), FIRST]
    one, two = ActivationDynamics(params, 1000.0), ActivationDynamics(params, 1000.0)
    stepped = np.array([one.step(row).copy() for row in u])
    assert np.array_equal(two.run(u), stepped)
    with pytest.raises(ValueError, match="activation_time_constant"):
        ActivationParams(ActivationKind.FIRST_ORDER, 0.0)
    with pytest.raises(ValueError, match="shape_factor"):
        ActivationParams(ActivationKind.FIRST_ORDER, shape_factor=math.nan)


def test_one_linear_muscle_scalar_path_gives_the_vector_paths_bits():
    params = [FIRST, ActivationParams(ActivationKind.FIRST_ORDER, 0.02, 0.05), FIRST]
    many = ActivationDynamics(params, 1000.0)
    ones = [ActivationDynamics([p], 1000.0) for p in params]
    assert all(o._scalar for o in ones) and not many._scalar
    u = np.random.default_rng(5).uniform(0, 1, (500, 3))
    for row in u:
        got = many.step(row).copy()
        for i, o in enumerate(ones):
            assert o.step(row[i:i + 1])[0] == got[i]
