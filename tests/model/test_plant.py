"""The elbow plant of the closed-loop demo (pure): statics, energy, damping, bad parameters."""

from __future__ import annotations

import math

import pytest

from muscle_ros.model import ConfigError
from muscle_ros.model.plant import ElbowPlant, PlantState


def test_gravity_compensation_holds_any_angle():
    p = ElbowPlant()
    for q0 in (-0.4, 0.0, 0.7):
        s = PlantState(q0, 0.0)
        for _ in range(1000):
            s = p.step(s, -p.gravity_torque(q0), 1e-3)
        assert s.q == pytest.approx(q0, abs=1e-12) and abs(s.q_dot) < 1e-10


def test_undamped_swing_conserves_energy():
    p = ElbowPlant(damping=0.0)
    def energy(s: PlantState) -> float:
        return 0.5 * p.inertia * s.q_dot ** 2 + p.mass * p.gravity * p.com_length * math.sin(s.q)

    s = PlantState(0.3, 0.0)
    e0 = energy(s)
    for _ in range(2000):
        s = p.step(s, 0.0, 1e-3)
    assert energy(s) == pytest.approx(e0, rel=1e-9)
    assert s.q < 0.3                                  # it swung


def test_damping_settles_at_the_torque_balance():
    p = ElbowPlant()
    s = PlantState(0.0, 0.0)
    for _ in range(20000):
        s = p.step(s, 0.1, 1e-3)
    # tau = m g l cos(q): the lower of the two balances (forearm below horizontal)
    assert math.cos(s.q) == pytest.approx(0.1 / (p.mass * p.gravity * p.com_length), rel=1e-6)
    assert s.q < 0


@pytest.mark.parametrize("bad", [{"inertia": 0.0}, {"mass": -1.0}, {"damping": float("nan")}, {"wings": 2.0}])
def test_bad_plant_parameters(bad):
    with pytest.raises(ConfigError, match="plant"):
        ElbowPlant.from_dict(bad)
