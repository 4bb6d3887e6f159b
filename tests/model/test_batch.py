"""BatchStepper: every muscle of a batch equals its own single-muscle Stepper."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from muscle_ros.model import (BatchStepper, ConfigError, Drive, Scenario, chain_from_dict, form, form_names,
                              make_stepper, simulate, simulate_many)
from muscle_ros.model.compare import compare_form, compare_forms, max_relative_difference
from model_support import short_scenario

DRIVES = (Drive.FORCE, Drive.DISPLACEMENT)


@st.composite
def custom_chains(draw):
    n = draw(st.integers(2, 4))
    masses = draw(st.lists(st.floats(5e-4, 0.15), min_size=n, max_size=n))
    stiffness = draw(st.lists(st.floats(300.0, 30000.0), min_size=n, max_size=n))
    contractile = draw(st.lists(st.integers(0, n - 2), unique=True, max_size=n - 1))
    return chain_from_dict({"name": "random", "masses": [round(m, 6) for m in masses],
                            "stiffness": [round(k, 1) for k in stiffness],
                            "damping_factor": draw(st.sampled_from([0.1, 0.02])), "contractile": sorted(contractile)})


muscles = st.tuples(st.one_of(st.sampled_from(form_names()).map(form), custom_chains()),
                    st.sampled_from(["des", "ide"]))


def assert_close(batch_value: np.ndarray, single_value: np.ndarray, scale: np.ndarray, what: str) -> None:
    """|batch - single| <= 1e-14 · the signal's magnitude over the run."""
    err = np.abs(batch_value - single_value)
    assert np.all(err <= 1e-14 * scale), (what, float(np.max(err / np.where(scale > 0, scale, 1.0))))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(group=st.lists(muscles, min_size=1, max_size=8), rate=st.sampled_from([500.0, 1000.0, 4000.0]),
       seed=st.integers(0, 2**32 - 1))
def test_batch_equals_single_steppers(group, rate, seed) -> None:
    rng = np.random.default_rng(seed)
    singles = [make_stepper(chain, solver, rate) for chain, solver in group]
    batch = BatchStepper([make_stepper(chain, solver, rate) for chain, solver in group])
    m, steps = len(group), 150
    assert batch.m == m and list(batch.n) == [s.n for s in singles]
    assert list(np.diff(batch.offsets)) == [s.n for s in singles]
    drive = rng.integers(0, 2, m).astype(np.int8)
    x_cmd = np.zeros(m)
    outs_b = np.zeros((steps, m), dtype=object)
    outs_s = np.zeros((steps, m), dtype=object)
    for k in range(steps):
        switch = rng.random(m) < 0.04                        # a muscle's drive changes, state carries over
        drive = np.where(switch, 1 - drive, drive).astype(np.int8)
        if rng.random() < 0.03:                              # resets of some muscles (or all)
            mask = rng.random(m) < 0.5 if rng.random() < 0.7 else None
            batch.reset(mask)
            for i, s in enumerate(singles):
                if mask is None or mask[i]:
                    s.reset()
        f = rng.normal(0.0, 5.0, m)
        a = rng.random(m)
        x_cmd = x_cmd + rng.normal(0.0, 1e-5, m)
        batch.step(f, a, x_cmd, drive)
        for i, s in enumerate(singles):
            out = s.step(float(f[i]), float(a[i]), float(x_cmd[i]), DRIVES[drive[i]])
            outs_s[k, i] = out.copy()
            lo, hi = batch.offsets[i], batch.offsets[i + 1]
            got = np.concatenate([batch.surface_x[lo:hi], batch.surface_v[lo:hi], batch.surface_f[lo:hi],
                                  [batch.p_kurcz[i], batch.f_origin[i]]])
            outs_b[k, i] = got
            assert batch.steps[i] == s.steps and batch.time[i] == s.time
        if k % 10 == 0:                                      # the views agree with out(i) and x0/v0
            for i, s in enumerate(singles):
                assert np.array_equal(outs_b[k, i], batch.out(i))
                assert batch.x0[i] == outs_b[k, i][0] and batch.v0[i] == outs_b[k, i][s.n]
        if k % 40 == 0:
            for i, s in enumerate(singles):
                assert_close(batch.state(i), s.state, np.abs(s.state).max(initial=0.0), "state")
    for i in range(m):
        single = np.stack(outs_s[:, i])
        got = np.stack(outs_b[:, i])
        assert_close(got, single, np.abs(single).max(axis=0), f"muscle {i} {group[i][0].name} {group[i][1]}")
        # stronger than required: one BLAS gemv per muscle map, the call Stepper.step makes,
        # so the outputs are bitwise equal (group recordings re-simulate exactly either way)
        assert np.array_equal(got, single), f"muscle {i} not bitwise"


def test_state_access_and_errors() -> None:
    a, b = make_stepper(form("M2_I_A1"), "des"), make_stepper(form("M3_II_C2"), "ide")
    batch = BatchStepper([a, b])
    z = np.arange(b.nz, dtype=float) * 1e-6
    batch.set_state(1, z)
    assert np.array_equal(batch.state(1), z) and np.all(batch.state(0) == 0.0)
    b.state = z
    batch.step(np.array([1.0, 2.0]), np.array([0.0, 0.5]), np.zeros(2), np.array([0, 0], dtype=np.int8))
    assert np.array_equal(batch.out(1), b.step(2.0, 0.5))
    with pytest.raises(ConfigError, match="drive"):
        batch.step(np.zeros(2), np.zeros(2), np.zeros(2), np.array([0, 2], dtype=np.int8))
    with pytest.raises(ConfigError, match="shape"):
        batch.step(np.zeros(3), np.zeros(2), np.zeros(2), np.zeros(2, dtype=np.int8))
    with pytest.raises(ConfigError, match="muscle"):
        batch.state(2)
    with pytest.raises(ConfigError, match="rate_hz"):
        BatchStepper([a, make_stepper(form("M2_I_A1"), "des", 500.0)])
    with pytest.raises(ConfigError, match="steppers"):
        BatchStepper([])


SHORT = short_scenario(0.05, 0.05)


def test_simulate_many_equals_simulate() -> None:
    chains = [form("M1_I_A1"), form("M2_II_B3"), form("M3_I_C1"), form("M1_I_A1")]
    solvers = ["des", "ide", "ide", "ide"]
    many = simulate_many(chains, SHORT, solvers)
    for chain, solver, r in zip(chains, solvers, many, strict=True):
        one = simulate(chain, SHORT, solver)
        for key in ("t", "x", "v", "element_force", "p_kurcz", "f_origin", "external_force", "activation",
                    "insertion_displacement", "phase"):
            assert np.array_equal(getattr(r, key), getattr(one, key)), key
        assert r.drive == one.drive and r.phase_values() == one.phase_values()


def test_batched_compare_equals_per_form_compare() -> None:
    names = ["M1_II_B2", "M2_I_C3", "M3_II_C2"]
    complex_ = Scenario.load("complex")
    batched = compare_forms(names, complex_)
    assert [c.form for c in batched] == names
    for c in batched:
        single = compare_form(form(c.form), complex_)
        assert list(c.phases) == list(single.phases)
        for phase, v in c.phases.items():
            w = single.phases[phase]
            assert v["quantity"] == w["quantity"]
            for key in ("des", "ide"):
                assert abs(v[key] - w[key]) <= 1e-12 * abs(w[key]), (c.form, phase, key)
            # values equal to 1e-12 relative move (DES-IDE)/DES·100 by at most ~2e-10 %
            assert abs(v["error_percent"] - w["error_percent"]) <= 2e-10
        assert abs(c.max_rel_dynamic_error - single.max_rel_dynamic_error) <= 2e-12
        # the batched all-forms difference is the per-pair function's number exactly
        assert c.max_rel_dynamic_error == max_relative_difference(c.des, c.ide)


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(group=st.lists(muscles, min_size=1, max_size=6), seed=st.integers(0, 2**32 - 1))
def test_run_history_equals_step_and_copy(group, seed) -> None:
    """``run`` writes every step's outputs into its history row: bitwise ``step`` + a copy of ``outputs``."""
    rng = np.random.default_rng(seed)
    a_ = BatchStepper([make_stepper(chain, solver, 1000.0) for chain, solver in group])
    b_ = BatchStepper([make_stepper(chain, solver, 1000.0) for chain, solver in group])
    m, steps = a_.m, 120
    drive = (rng.random((steps, m)) < 0.4).astype(np.int8)
    drive[:40] = drive[0]                                   # long stretches of one pattern, then changes
    f, act = rng.normal(0.0, 5.0, (steps, m)), rng.random((steps, m))
    xc = np.cumsum(rng.normal(0.0, 1e-5, (steps, m)), axis=0)
    reset = rng.random(steps) < 0.03
    expected = np.empty((steps, a_.outputs.size))
    for k in range(steps):
        if reset[k]:
            a_.reset()
        a_.step(f[k], act[k], xc[k], drive[k])
        expected[k] = a_.outputs
    got = b_.run(f, act, xc, drive, reset)
    assert got.shape == expected.shape and np.array_equal(got, expected)
    assert np.array_equal(b_.outputs, a_.outputs) and np.array_equal(b_.steps, a_.steps)
    for i in range(m):                                      # the state carries on as after the steps
        assert np.array_equal(b_.state(i), a_.state(i))
    a_.step(f[0], act[0], xc[0], drive[0])
    b_.step(f[0], act[0], xc[0], drive[0])
    assert np.array_equal(b_.outputs, a_.outputs)


def test_run_broadcasts_rows_and_rejects_bad_input() -> None:
    chains = [form("M1_I_A1"), form("M2_II_B3")]
    one = BatchStepper.build(chains, ["des", "ide"], 1000.0)
    two = BatchStepper.build(chains, ["des", "ide"], 1000.0)
    col = np.linspace(0.0, 10.0, 30)[:, None]
    out = np.full((30, one.outputs.size), np.nan)
    assert one.run(col, np.full((30, 1), 0.5), np.zeros((30, 1)), np.zeros((30, 1), np.int8), out=out) is out
    full = two.run(np.repeat(col, 2, axis=1), np.full((30, 2), 0.5), np.zeros((30, 2)), np.zeros((30, 2), np.int8))
    assert np.array_equal(out, full) and np.all(np.abs(full[:, one.m * 3:one.m * 4]) < 100.0)   # f_origin, N
    with pytest.raises(ConfigError, match="inputs"):
        one.run(np.zeros(30), np.zeros(30), np.zeros(30), np.zeros(30, np.int8))
    with pytest.raises(ConfigError, match="drive"):
        one.run(col, col, col, np.full((30, 2), 2, np.int8))
    with pytest.raises(ConfigError, match="out"):
        one.run(col, col, col, np.zeros((30, 2), np.int8), out=np.zeros((30, 3)))
    with pytest.raises(ConfigError, match="reset"):
        one.run(col, col, col, np.zeros((30, 2), np.int8), reset=np.zeros(29, bool))
