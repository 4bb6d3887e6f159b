"""Numerics of the muscle models: chains, DES and IDE solvers, scenarios.

Pure numpy/scipy/sympy/mpmath; never imports rclpy.
"""

from __future__ import annotations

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


def make_stepper(chain: Chain, solver: "Solver | str" = Solver.DES, rate_hz: float = 1000.0) -> Stepper:
    """A fixed-step exact stepper of ``chain`` with the given solver at ``rate_hz``."""
    solver = Solver.parse(solver)
    if solver is Solver.DES:
        from .des import des_stepper

        return des_stepper(chain, rate_hz)
    from .ide import ide_stepper

    return ide_stepper(chain, rate_hz)
