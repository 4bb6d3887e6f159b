"""Section 3: the contractile force at the start of the isometric exertion.

The isokinetic phase lengthens the active muscle at 0.01 m/s; at t = 1 s the
insertion stops.  We step the run at the default rate up to the stop, then continue
the same state at 1 MHz for 20 ms (exact discretisation at either rate) and read
P_kurcz just before the stop, right after it (0+, the damper term L_0 Δẋ_0 jumps
with the velocity), after 0.1 ms, 1 ms and 10 ms, and at the end of the hold.
P_kurcz < 0 is tension; "enhancement" = |P_kurcz| grows, "drop" = it falls.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.chain import Chain, form
from ..model.des import des_models
from ..model.lti import Stepper
from ..model.scenario import Scenario
from ..model.simulate import simulate
from ..model.types import Drive, Solver
from .precision import Variant, ide_variant_stepper

__all__ = ["TransitionTimes", "Transition", "isometric_start", "TIMES"]

TIMES = (1e-4, 1e-3, 1e-2)          # [s] after the stop
_FINE_HZ = 1.0e6


@dataclass(frozen=True)
class TransitionTimes:
    before: float            # P_kurcz at the end of the isokinetic phase [N]
    at_0plus: float | None   # right after the stop (DES only: from the state, velocity switched)
    after: tuple[float, ...]  # at TIMES
    end: float               # end of the isometric hold


@dataclass(frozen=True)
class Transition:
    form: str
    solver: str              # "des" or an IDE variant
    values: TransitionTimes
    trace_t: np.ndarray      # [s] since the stop (fine trace, 0..20 ms)
    trace_p: np.ndarray      # P_kurcz [N]

    def change(self, value: float) -> str:
        return "enhancement" if abs(value) > abs(self.values.before) else "drop"


def isometric_start(name: str, solver: str = "des", rate_hz: float = 1000.0) -> Transition:
    """``solver``: "des", or an IDE variant value ("ours", "naive", "double")."""
    chain = form(name)
    scenario = Scenario.load("isokinetic_isometric")
    ramp = Scenario.from_dict({"name": "ramp", "phases": [
        {**_phase_dict(scenario, 0)}]})
    if solver == "des":
        from ..model import make_stepper

        coarse, fine = make_stepper(chain, Solver.DES, rate_hz), make_stepper(chain, Solver.DES, _FINE_HZ)
    else:
        variant = Variant(solver)
        coarse, fine = ide_variant_stepper(chain, variant, rate_hz), ide_variant_stepper(chain, variant, _FINE_HZ)
    r = simulate(chain, ramp, coarse.solver, rate_hz, stepper=coarse)
    x_stop = float(r.x[-1, 0])
    before = float(r.p_kurcz[-1])
    at_0plus = None
    if solver == "des":
        model = des_models(chain)[Drive.DISPLACEMENT]
        z = coarse.state
        z[model.iv0] = 0.0
        u = np.array([0.0, 1.0])
        at_0plus = float((model.c @ z + model.d @ u)[3 * chain.n])
    fine.reset()
    fine.state = coarse.state
    steps = int(round(0.02 * _FINE_HZ))
    p = np.empty(steps)
    for k in range(steps):
        fine.step(0.0, 1.0, x_stop, Drive.DISPLACEMENT)
        p[k] = fine.p_kurcz
    t = np.arange(1, steps + 1) / _FINE_HZ
    after = tuple(float(p[int(round(tt * _FINE_HZ)) - 1]) for tt in TIMES)
    full = simulate(chain, scenario, coarse.solver, rate_hz, stepper=_fresh(chain, solver, rate_hz))
    return Transition(name, solver, TransitionTimes(before, at_0plus, after, float(full.p_kurcz[-1])),
                      np.concatenate([[0.0], t]), np.concatenate([[at_0plus if at_0plus is not None else before], p]))


def _fresh(chain: Chain, solver: str, rate_hz: float) -> Stepper:
    if solver == "des":
        from ..model import make_stepper

        return make_stepper(chain, Solver.DES, rate_hz)
    return ide_variant_stepper(chain, Variant(solver), rate_hz)


def _phase_dict(scenario: Scenario, i: int) -> dict[str, object]:
    ph = scenario.phases[i]
    return {"name": ph.name, "duration": ph.duration, "drive": ph.drive.value, "activation": ph.activation,
            "velocity": ph.velocity, "displacement": ph.displacement if ph.displacement is not None else 0.0}
