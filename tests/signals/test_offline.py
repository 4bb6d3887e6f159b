"""Offline excitation and EMG runs (model.simulate) against the node's own tick logic, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from muscle_ros.model import ConfigError, Scenario, form, simulate
from muscle_ros.ros.engine.core import Channel, MuscleCore
from muscle_ros.ros.nodes.emg_input import EmgInput
from muscle_ros.ros.engine.params import parse_params
from muscle_ros.signals import ActivationKind, ActivationParams
from muscle_ros.signals.emg import EmgFilter
from muscle_ros.signals.emg_synth import EmgBursts
from muscle_ros.signals.offline import EmgProfile

N = 1500
SCENARIO = Scenario.from_dict({"name": "hold", "phases": [
    {"name": "iso", "duration": N / 1000.0, "drive": "displacement", "displacement": 0.0, "activation": 0.0}]})
FIRST = ActivationParams(ActivationKind.FIRST_ORDER, 0.012, 0.045, -1.0)
RAW = {"drive": "displacement", "activation_dynamics": "first_order", "activation_time_constant": 0.012,
       "deactivation_time_constant": 0.045, "activation_shape_factor": -1.0}


def _core_run(core: MuscleCore, feed) -> tuple[np.ndarray, np.ndarray]:
    a, out = np.empty(N), np.empty((N, 3 * core.n + 2))
    for k in range(N):
        feed(k)
        core.step((k + 1) * 1_000_000)
        out[k] = core.out()
        a[k] = core.applied[1]
    return a, out


def test_simulate_with_an_excitation_is_the_node_core_bit_for_bit():
    u = np.clip(np.sin(np.linspace(0, 3 * np.pi, N)) ** 2 + 0.05 * np.cos(np.linspace(0, 40, N)), 0, 1)
    core = MuscleCore(parse_params({**RAW, "input_delay": 0.0}), form("M1_I_A1"))
    a, out = _core_run(core, lambda k: core.offer(Channel.EXCITATION, float(u[k]), 0))
    r = simulate(form("M1_I_A1"), SCENARIO, "des", 1000.0, activation_dynamics=FIRST, excitation=u)
    assert np.array_equal(r.activation[1:], a) and np.array_equal(r.excitation[1:], u)
    assert np.array_equal(r.p_kurcz[1:], out[:, -2]) and np.array_equal(r.x[1:], out[:, :5])
    assert r.p_kurcz.min() < -5.0                    # the excitation did pull


def test_simulate_with_emg_is_the_node_core_fed_the_same_blocks_bit_for_bit():
    emg = EmgBursts(duration_s=N / 1000.0, bursts=((0.2, 0.6, 1.0), (1.0, 0.3, 0.5))).samples()[1]
    p = parse_params({**RAW, "excitation_source": "emg", "emg_delay_s": 0.0, "emg_max": 0.8,
                      "input_delay": 0.005})
    core = MuscleCore(p, form("M2_II_B1"))
    chain_in = EmgInput(p.emg_filter(), [0.8], [True], 0.0)

    def feed(k: int) -> None:                        # block i (samples 10i..10i+9, at 10i..10i+9 ms) before tick 10i+1
        if k % 10 == 0:
            block = chain_in.offer(emg[k:k + 10].copy(), (k + 9) * 1_000_000, k // 10 + 1)
            core.offer_series(Channel.EXCITATION, block.times_ns, block.excitation[0], 0)

    a, out = _core_run(core, feed)
    assert core.timing(Channel.EXCITATION).late == 0
    prof = EmgProfile(emg, EmgFilter(), emg_max=0.8, delay_s=0.005)
    r = simulate(form("M2_II_B1"), SCENARIO, "des", 1000.0, activation_dynamics=FIRST, emg=prof)
    assert np.array_equal(r.activation[1:], a)
    assert np.array_equal(r.p_kurcz[1:], out[:, -2]) and np.array_equal(r.element_force[1:], out[:, 6:9])
    assert r.excitation.max() == 1.0 and r.activation.max() > 0.9


def test_simulate_refuses_an_excitation_without_first_order_dynamics_or_of_the_wrong_length():
    with pytest.raises(ConfigError, match="activation_dynamics"):
        simulate(form("M2_I_A1"), SCENARIO, excitation=np.zeros(N))
    with pytest.raises(ConfigError, match="one per step"):
        simulate(form("M2_I_A1"), SCENARIO, activation_dynamics=FIRST, excitation=np.zeros(N - 1))


def test_cli_simulate_takes_an_emg_file(tmp_path, capsys):
    from muscle_ros.cli import main

    emg = tmp_path / "emg.npy"
    np.save(emg, EmgBursts(duration_s=1.0, bursts=((0.1, 0.8, 1.0),)).samples()[1])
    out = tmp_path / "run.csv"
    assert main(["simulate", "M2_I_A1", "--scenario", "step", "--emg", str(emg), "--emg-max", "0.8",
                 "--out", str(out)]) == 0
    data = np.genfromtxt(out, delimiter=",", names=True)
    assert data["excitation"].max() == 1.0 and 0.9 < data["activation"].max() <= 1.0
    assert data["p_kurcz"].min() < -1.0
    assert main(["simulate", "M2_I_A1", "--emg", str(tmp_path / "missing.npy")]) == 2
