"""Numerics of the muscle models: chains, DES and IDE solvers, scenarios.

Pure numpy/scipy/sympy/mpmath; never imports rclpy.
"""

from __future__ import annotations

from typing import Callable

from .batch import DRIVE_CODES, BatchStepper
from .chain import Chain, chain_from_dict, form, form_names, load_chain
from .errors import ConfigError, ModelError
from .lti import Stepper
from .scenario import Phase, Scenario, ScenarioSamples, scenario_names
from .simulate import PhaseValue, SimulationResult, run_batch_samples, run_samples, simulate, simulate_many
from .types import Drive, Solver

__all__ = [
    "Chain", "chain_from_dict", "form", "form_names", "load_chain",
    "ConfigError", "ModelError", "Stepper", "BatchStepper", "DRIVE_CODES", "Drive", "Solver", "make_stepper",
    "Phase", "Scenario", "ScenarioSamples", "scenario_names",
    "PhaseValue", "SimulationResult", "run_samples", "run_batch_samples", "simulate", "simulate_many",
]


def _des(chain: Chain, rate_hz: float) -> Stepper:
    from .des import des_stepper

    return des_stepper(chain, rate_hz)


def _ide(chain: Chain, rate_hz: float) -> Stepper:
    from .ide import ide_stepper

    return ide_stepper(chain, rate_hz)


_BUILDERS: dict[Solver, Callable[[Chain, float], Stepper]] = {Solver.DES: _des, Solver.IDE: _ide}


def make_stepper(chain: Chain, solver: "Solver | str" = Solver.DES, rate_hz: float = 1000.0) -> Stepper:
    """A fixed-step exact stepper of ``chain`` with the given solver at ``rate_hz``."""
    solver = Solver.parse(solver, "solver")
    builder = _BUILDERS.get(solver)
    if builder is None:
        raise ConfigError("solver", f"no stepper for solver {solver.value!r}",
                          ", ".join(s.value for s in _BUILDERS))
    return builder(chain, rate_hz)
