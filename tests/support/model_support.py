"""Shared pieces of the model tests (no tests here)."""

from __future__ import annotations

from muscle_ros.model import Scenario


def short_scenario(phase_s: float, hold_s: float) -> Scenario:
    """Force drive (a = 0, then a = 1, against 5 N), a reset into a displacement ramp at a = 0.5,
    then a hold at a = 1: every kind of phase, ``phase_s`` each (the hold ``hold_s``)."""
    return Scenario.from_dict({"name": "short", "phases": [
        {"name": "push", "drive": "force", "duration": phase_s, "external_force": 5.0, "activation": 0.0},
        {"name": "pull", "drive": "force", "duration": phase_s, "external_force": 5.0, "activation": 1.0},
        {"name": "ramp", "drive": "displacement", "duration": phase_s, "reset": True, "displacement": 0.0,
         "velocity": -0.02, "activation": 0.5},
        {"name": "hold", "drive": "displacement", "duration": hold_s, "activation": 1.0},
    ]})


def derive_into_cache(name: str) -> str:
    """Derive (or read) the IDE coefficients of form ``name`` into the cache (a worker of the
    conftest's ``ide_cache_all_forms``)."""
    from muscle_ros.model import form
    from muscle_ros.model.ide_coefficients import ide_coefficients

    ide_coefficients(form(name))
    return name
