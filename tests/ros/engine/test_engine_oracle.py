"""One engine: the single node's core (a one-muscle GroupCore seen through ``MuscleCore``) gives the
exact bits of the scalar reference core (tests/support/scalar_reference.py, the single node's core before
the engines became one) on streams with jitter, pauses, steps, NaNs, out-of-range values and
unstamped samples, through drive changes, resets and new limits on the timeline, with activation
dynamics and in joint space.  Pure: no rclpy."""

from __future__ import annotations

import math

import numpy as np
import pytest

from muscle_ros.model import Drive, form
from muscle_ros.ros.engine.channels import Channel
from muscle_ros.ros.engine.core import MuscleCore
from muscle_ros.ros.engine.params import parse_params
from scalar_reference import ScalarCore

MS = 1_000_000
T0 = 1_700_000_000 * 10**9
JOINT = {"joint": "elbow", "drive": "displacement"}

CONFIGS = [
    {"form": "M1_I_A1"},                                                     # input_delay auto, FOH x_0
    {"form": "M1_I_A1", "input_delay": 0.0},                                 # immediate
    {"form": "M2_II_B1", "solver": "ide", "hold_external_force": "zoh"},
    {"form": "M3_II_B2", "activation_dynamics": "first_order", "activation_shape_factor": -1.5},
    {"form": "M1_I_A1", "input_delay": 0.0, "activation_dynamics": "first_order"},
    {"form": "M1_I_A1", **JOINT, "moment_arm": [0.03, 0.01]},
    {"form": "M2_I_C3", **JOINT, "moment_arm": 0.03, "input_delay": 0.0},
]


def _value(rng: np.random.Generator, c: Channel, k: int) -> float:
    r = rng.random()
    if r < 0.03:
        return math.nan
    if r < 0.06:
        return 1e9                                   # beyond every limit (activation: clamped)
    if c is Channel.INSERTION_DISPLACEMENT:          # a sine with a 5 mm step every 300 ms
        return 0.01 * math.sin(k / 100) + (0.005 if (k // 300) % 2 else 0.0)
    if c is Channel.EXTERNAL_FORCE:
        return 5.0 * math.sin(k / 50)
    return 0.5 + 0.6 * math.sin(k / 70)              # activation/excitation, partly outside [0, 1]


@pytest.mark.parametrize("raw", CONFIGS, ids=lambda r: "-".join(f"{k}={v}" for k, v in r.items()))
def test_the_one_muscle_engine_gives_the_scalar_reference_bits(raw):
    rng = np.random.default_rng(len(str(raw)))
    p = parse_params(raw)
    chain = form(raw["form"])
    ref, eng = ScalarCore(p, chain), MuscleCore(p, chain)
    joint = p.joint_muscle() is not None
    for k in range(1500):
        tick = T0 + k * MS
        if rng.random() < 0.9 and not 500 <= k % 1000 < 530:        # losses and a 30 ms pause per second
            for c in Channel:
                if rng.random() < 0.8:
                    v = _value(rng, c, k)
                    # jittered sample times up to 0.9 ms before the tick; 10 % without a time
                    ts = tick - int(rng.integers(0, 900_000)) if rng.random() < 0.9 else None
                    if joint and c is Channel.INSERTION_DISPLACEMENT:
                        got = eng.group.offer_joint_state(("elbow",), (10 * v,), k, ts)
                        want = ref.offer_angle(10 * v, k, ts)
                    else:
                        got, want = eng.offer(c, v, k, ts), ref.offer(c, v, k, ts)
                    assert got is want, (k, c, v)
        if k % 400 == 123 and not joint:
            d = Drive.DISPLACEMENT if (k // 400) % 2 == 0 else Drive.FORCE
            ref.request_drive(d, tick - 300_000)
            eng.request_drive(d, tick - 300_000)
        if k % 700 == 321:
            ref.request_reset(tick - 200_000)
            eng.request_reset(tick - 200_000)
        if k == 1100:
            ref.request_limits(0.01, 0.001, tick)
            eng.request_limits(0.01, 0.001, tick)
        want_out = ref.step(tick)
        eng.step(tick)
        assert np.array_equal(eng.out(), want_out), k
        assert np.array_equal(eng.applied, ref.applied), k
        if joint:
            assert (eng.q, eng.torque) == (ref.q, ref.torque), k
    for c in Channel:
        assert eng.counters(c) == ref.counters(c), c
        if p.input_delay_s():
            assert eng.timing(c) == ref.timing(c), c
    assert (eng.applied_limited, eng.total_rejected(), eng.total_late(), eng.resets, eng.model_faults) == \
        (ref.applied_limited, ref.total_rejected(), ref.total_late(), ref.resets, ref.model_faults)
    assert eng.resets == 2 and sum(eng.applied_limited) > 0          # the events and the bound check ran
