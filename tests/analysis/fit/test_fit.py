"""Calibration (muscle_ros.analysis.fit): the simulator and its Jacobian, recovery, coverage, design."""

from __future__ import annotations

import numpy as np
import pytest

from muscle_ros.analysis.fit import (FitError, Jacobian, Signal, apply_values, central_differences, design, fit,
                                     from_steps, parse_free, predict, sensitivity, start_values)
from muscle_ros.analysis.fit.data import _expand
from muscle_ros.model import Drive, Scenario, form, simulate
from muscle_ros.resim import resimulate


def scenario_data(chain, scenario: str, rate_hz: float = 1000.0, noise: dict | None = None, seed: int = 0,
                  signals=tuple(Signal)):
    """FitData of ``chain`` run through ``scenario``, with Gaussian noise of σ per signal."""
    scn = Scenario.load(scenario)
    smp = scn.sample(rate_hz)
    r = simulate(chain, scn, rate_hz=rate_hz)
    rng = np.random.default_rng(seed)
    clean = {Signal.P_KURCZ: r.p_kurcz[1:], Signal.X0: r.x[1:, 0], Signal.F_ORIGIN: r.f_origin[1:]}
    meas = {s: clean[s] + (noise or {}).get(s, 0.0) * rng.standard_normal(smp.steps) for s in signals}
    drive = np.array([d is Drive.DISPLACEMENT for d in smp.drive], np.int8)
    return from_steps(scenario, "csv", rate_hz, drive, smp.external_force, smp.activation,
                      smp.insertion_displacement, smp.reset, np.arange(smp.steps), meas)


def test_predict_is_the_simulator_and_the_sensitivity_jacobian_its_derivative():
    base = form("M1_II_A2")
    data = scenario_data(base, "complex", 500.0)
    r = simulate(base, Scenario.load("complex"), rate_hz=500.0)
    pred = predict(base, data)
    np.testing.assert_array_equal(pred[Signal.P_KURCZ], r.p_kurcz[1:])
    np.testing.assert_array_equal(pred[Signal.X0], r.x[1:, 0])
    params = parse_free("max_internal_force,stiffness[0],stiffness[2],damping_factor", base)
    v0 = start_values(params, base)
    sen = sensitivity(base, params, v0, data)
    for s in Signal:
        np.testing.assert_allclose(sen.values[s], pred[s], rtol=0, atol=1e-10 * np.abs(pred[s]).max())
    fd = central_differences(base, params, v0, data)
    for s in Signal:
        for i in range(len(v0)):
            scale = np.abs(fd[s][:, i]).max()
            assert scale > 0
            np.testing.assert_allclose(sen.jacobian[s][:, i], fd[s][:, i], rtol=0, atol=1e-6 * scale)


def test_bag_rows_expand_as_resim_replays_them():
    """Resets (step index not increasing) and unrecorded steps (a jump) as resim.resimulate treats them."""
    chain = form("M2_II_B1")
    rows = []
    steps = list(range(1, 301)) + list(range(305, 401)) + list(range(1, 201))   # a 4-step gap, then a reset
    for k, s in enumerate(steps):
        disp = 150 <= k < 380
        rows.append((0.0 if disp else 5.0, min(1.0, k / 100.0), -0.01 * (k - 150) / 1000 if disp else 0.0,
                     1.0 if disp else 0.0, float(s)))
    applied = np.array(rows)
    ends, reset, src = _expand(applied)
    assert reset.sum() == 1 and len(src) == len(steps) + 4
    drive = np.where(applied[src, 3] < 0.5, 0, 1).astype(np.int8)
    data = from_steps("rows", "bag", 1000.0, drive, applied[src, 0], applied[src, 1], applied[src, 2], reset, ends,
                      {Signal.P_KURCZ: np.zeros(len(steps))})
    ref = resimulate(chain, 1000.0, applied).sim["des"]
    pred = predict(chain, data)
    np.testing.assert_array_equal(pred[Signal.P_KURCZ], ref["p_kurcz"])
    np.testing.assert_array_equal(pred[Signal.F_ORIGIN], ref["f_origin"])


def test_noise_free_recovery_of_three_parameters():
    base = form("M1_I_A1")
    params = parse_free("max_internal_force,stiffness,damping_factor", base)
    truth = apply_values(base, params, [25.0, 1.3, 0.12])
    f = fit(base, params, scenario_data(truth, "complex"))
    for e, t in zip(f.estimates, [25.0, 1.3, 0.12], strict=True):
        assert e.value == pytest.approx(t, rel=1e-9)
        assert e.se < 1e-9 * t           # noise-free: the interval is at rounding level
    assert all(s.rounding_level for s in f.signals) and not f.warnings
    assert f.chain.max_internal_force == pytest.approx(25.0, rel=1e-9)
    assert f.chain.stiffness[2] == pytest.approx(1.3 * base.stiffness[2], rel=1e-9)


def test_fd_and_sensitivity_jacobians_reach_the_same_estimates():
    base = form("M2_I_B2")
    params = parse_free("max_internal_force,stiffness", base)
    data = scenario_data(apply_values(base, params, [22.0, 0.8]), "isokinetic_isometric", 500.0,
                         {Signal.P_KURCZ: 0.05}, signals=(Signal.P_KURCZ,))
    a = fit(base, params, data)
    b = fit(base, params, data, jacobian=Jacobian.FD)
    for ea, eb in zip(a.estimates, b.estimates, strict=True):
        assert ea.value == pytest.approx(eb.value, rel=1e-6)
        assert ea.se == pytest.approx(eb.se, rel=1e-3)


def test_white_noise_gives_white_residuals_and_a_model_error_does_not():
    base = form("M2_I_B2")
    params = parse_free("max_internal_force", base)
    noisy = scenario_data(base, "isokinetic_isometric", 1000.0, {Signal.P_KURCZ: 0.05}, signals=(Signal.P_KURCZ,))
    f = fit(base, params, noisy)
    (sf,) = f.signals
    assert sf.white and not sf.rounding_level and sf.residual_rms == pytest.approx(0.05, rel=0.1)
    # data from a stiffer muscle fitted with F_max alone: the residuals carry the unexplained stiffness
    stiffer = apply_values(base, parse_free("stiffness", base), [1.2])
    wrong = fit(base, params, scenario_data(stiffer, "isokinetic_isometric", 1000.0, {Signal.P_KURCZ: 0.05},
                                            signals=(Signal.P_KURCZ,)))
    assert not wrong.signals[0].white and any("not white" in w for w in wrong.warnings)


def test_series_stiffnesses_are_flagged_not_separately_identifiable():
    """K_0 and K_4 in series: a force-drive exertion sees their series compliance only."""
    base = form("M1_I_A1")
    params = parse_free("stiffness[0],stiffness[4]", base)
    truth = apply_values(base, params, [33000.0, 27000.0])
    data = scenario_data(truth, "eccentric_concentric", 1000.0, {Signal.X0: 1e-6}, signals=(Signal.X0,))
    f = fit(base, params, data)
    assert abs(f.correlation[0, 1]) > 0.99
    assert any("stiffness[0] and stiffness[4] are not separately identifiable" in w for w in f.warnings)


def test_design_names_the_exertion_that_excites_a_parameter():
    """Isometric force data fix F_max by the statics, the stiffness scale only through the transient; the
    design finds the ramp that pins it, and knows that force-drive exertions say nothing through p_kurcz."""
    base = form("M2_I_B2")
    params = parse_free("max_internal_force,stiffness", base)
    truth = apply_values(base, params, [25.0, 1.3])
    data = scenario_data(truth, "step", 1000.0, {Signal.P_KURCZ: 0.02}, signals=(Signal.P_KURCZ,))
    f = fit(base, params, data)
    d = design(base, params, [e.value for e in f.estimates], data, f.weights)
    rows = {r.scenario: r for r in d.rows}
    assert not all(rows["eccentric_concentric"].alone.excited)      # p_kurcz = -P_zew in force drive
    assert rows["isokinetic_isometric"].alone.identifiable
    assert d.recommended in ("isokinetic_isometric", "complex")
    # the ramp pins the stiffness scale far better than the step's transient alone
    assert rows[d.recommended].combined.relative_se[1] < 0.1 * d.data.relative_se[1]
    assert d.data.relative_se[1] == pytest.approx(f.estimates[1].relative_se, rel=1e-2)   # sigma: RSS/N vs /(N-p)


def test_a_parameter_the_data_do_not_excite_is_an_error():
    base = form("M2_I_B2")
    data = scenario_data(base, "eccentric_concentric", 1000.0, signals=(Signal.X0,))
    passive = from_steps("passive", "csv", 1000.0, data.drive[:1000], data.external_force[:1000],
                         data.activation[:1000], data.insertion_displacement[:1000], data.reset[:1000],
                         np.arange(1000), {Signal.X0: data.measured[Signal.X0][:1000]})
    assert np.all(passive.activation == 0.0)
    with pytest.raises(FitError, match="max_internal_force not excited"):
        fit(base, parse_free("max_internal_force,stiffness", base), passive)
    fit(base, parse_free("stiffness", base), passive)               # the stiffness is


def test_bad_free_parameter_names():
    base = form("M2_I_B2")
    for spec, match in [("tendon_length", "unknown free parameter"), ("stiffness[3]", "elements 0..2"),
                        ("stiffness,stiffness[1]", "either the one scale"), ("", "no free parameter"),
                        ("damping_factor,damping_factor", "named twice")]:
        with pytest.raises(FitError, match=match):
            parse_free(spec, base)


@pytest.mark.slow
def test_95_percent_intervals_cover_the_truth_in_95_percent_of_seeded_fits():
    """120 fits of three parameters to noisy synthetic data: coverage and the spread of the standardised errors."""
    base = form("M2_I_B2")
    params = parse_free("max_internal_force,stiffness,damping_factor", base)
    truth = np.array([25.0, 1.3, 0.12])
    chain = apply_values(base, params, truth)
    trials = 120
    covered = np.zeros(3)
    z = []
    for seed in range(trials):
        data = scenario_data(chain, "isokinetic_isometric", 500.0, {Signal.P_KURCZ: 0.05}, seed=seed,
                             signals=(Signal.P_KURCZ,))
        f = fit(base, params, data)
        lo = np.array([e.ci_low for e in f.estimates])
        hi = np.array([e.ci_high for e in f.estimates])
        covered += (lo <= truth) & (truth <= hi)
        z.append((np.array([e.value for e in f.estimates]) - truth) / np.array([e.se for e in f.estimates]))
    coverage = covered / trials
    spread = np.std(np.array(z), axis=0)
    print(f"coverage {coverage}, std of (estimate - truth)/SE {spread}")
    assert np.all((coverage >= 0.88) & (coverage <= 0.99)), coverage       # binomial 95 % band for 120 trials
    assert np.all((spread > 0.85) & (spread < 1.15)), spread              # SEs neither too small nor too large
