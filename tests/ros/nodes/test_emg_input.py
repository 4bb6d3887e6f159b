"""The EMG input's rules without DDS: sample times, lost blocks and bad samples restart the filters
(never bridged), refused and wrong-length blocks counted, the group layout."""

from __future__ import annotations

import math

import numpy as np

from muscle_ros.ros.engine.core import Channel, MuscleCore
from muscle_ros.ros.nodes.emg_input import EmgInput, EmgVerdict
from muscle_ros.ros.engine.params import parse_params
from muscle_ros.model import form
from muscle_ros.signals.emg import EmgFilter, excitation_of, offline_envelope

DESIGN = EmgFilter()


def _record(n: int, m: int = 1) -> np.ndarray:
    rng = np.random.default_rng(7)
    return rng.normal(0, 0.4, (m, n))


def test_blocks_give_the_offline_envelope_at_the_sample_times():
    x = _record(400)
    emg = EmgInput(DESIGN, [0.5], [True], 0.02)
    got, times = [], []
    for k in range(20):
        b = emg.offer(x[0, 20 * k:20 * k + 20].copy(), 1_000_000_000 + 20_000_000 * k, k + 1)
        assert b.verdict is EmgVerdict.ACCEPTED and b.accepted.tolist() == [True]
        got.append(b.excitation[0])
        times += list(b.times_ns)
    want = excitation_of(offline_envelope(DESIGN, x), 0.5)[0]
    assert np.max(np.abs(np.concatenate(got) - want)) <= 1e-12
    # sample j of the block ending at T is at T - (19 - j) ms, plus the 20 ms delay
    assert times[19] == 1_020_000_000 and times[0] == 1_001_000_000 and np.all(np.diff(times) == 1_000_000)
    assert emg.counters().samples == 400 and emg.counters().lost_blocks == 0


def test_a_lost_block_and_a_bad_sample_restart_the_filters_and_are_counted():
    x = _record(300)
    emg = EmgInput(DESIGN, [1.0], [True], 0.0)
    emg.offer(x[0, 0:100].copy(), 0, 1)
    after_gap = emg.offer(x[0, 200:300].copy(), 0, 3)             # block 2 never arrived
    assert after_gap.verdict is EmgVerdict.AFTER_GAP and emg.lost_blocks == 1
    np.testing.assert_allclose(after_gap.excitation[0], excitation_of(offline_envelope(DESIGN, x[:, 200:300]), 1.0)[0],
                               rtol=0, atol=1e-12)                # from rest: nothing bridged over the gap
    bad = x[0, 0:50].copy()
    bad[10] = math.nan
    b = emg.offer(bad, 0, 4)
    assert b.verdict is EmgVerdict.BAD_SAMPLES and not b.accepted.any()
    assert emg.bad_samples == 1 and emg.rejected_blocks == 1
    again = emg.offer(x[0, 50:150].copy(), 0, 5)
    np.testing.assert_allclose(again.excitation[0], excitation_of(offline_envelope(DESIGN, x[:, 50:150]), 1.0)[0],
                               rtol=0, atol=1e-12)


def test_group_layout_refusals_and_wrong_lengths():
    x = _record(60, 3)
    emg = EmgInput(DESIGN, [1.0, 2.0, 1.0], [True, False, True], 0.0)
    b = emg.offer(x.reshape(-1).copy(), 0, None)                  # muscle-major: data[i*B + j]
    assert b.accepted.tolist() == [True, False, True]
    want = excitation_of(offline_envelope(DESIGN, x), np.array([[1.0], [2.0], [1.0]]))
    assert np.max(np.abs(b.excitation - want)) <= 1e-12
    assert emg.offer(np.zeros(7), 0, None).verdict is EmgVerdict.WRONG_LENGTH and emg.wrong_length == 1
    none = EmgInput(DESIGN, [1.0], [False], 0.0)
    assert none.offer(np.zeros(5), 0, None).verdict is EmgVerdict.REFUSED and none.refused_blocks == 1


def test_the_core_takes_the_series_at_its_times_and_refuses_the_excitation_topic_with_emg():
    p = parse_params({"activation_dynamics": "first_order", "excitation_source": "emg", "input_delay": 0.002})
    core = MuscleCore(p, form("M1_I_A1"))
    assert core.offer(Channel.EXCITATION, 0.5, 0).value == "wrong_dynamics"
    assert core.offer(Channel.ACTIVATION, 0.5, 0).value == "wrong_dynamics"
    core.offer_series(Channel.EXCITATION, [1_000_000, 2_000_000, 3_000_000], [0.1, 0.2, 0.3], 0)
    got = []
    for k in range(1, 7):
        core.step(k * 1_000_000)
        got.append(core.applied[5])
    assert got == [0.0, 0.0, 0.1, 0.2, 0.3, 0.3]                  # each at its time + 2 ms input delay
