"""The streaming EMG envelope: block by block with carried state it is scipy's whole-record filtering."""

from __future__ import annotations

import numpy as np
import pytest

from muscle_ros.signals.emg import EmgEnvelope, EmgFilter, excitation_of, offline_envelope


def _emg(n: int, channels: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 1000.0
    burst = 0.5 + 0.5 * np.sin(2 * np.pi * 1.0 * t) ** 2            # a 1 Hz modulated carrier
    return rng.normal(0, 1, (channels, n)) * burst + 0.2 * np.sin(2 * np.pi * 2 * t)   # + motion artefact


@pytest.mark.parametrize("sizes", [[20], [1], [7, 50, 1, 200, 13]])
def test_streamed_envelope_equals_sosfilt_over_the_whole_record(sizes):
    design = EmgFilter()
    x = _emg(3000, 3)
    env = EmgEnvelope(design, 3)
    out, k, i = [], 0, 0
    while k < x.shape[1]:
        b = sizes[i % len(sizes)]
        out.append(env.process(x[:, k:k + b]))
        k += b
        i += 1
    streamed = np.concatenate(out, axis=1)
    ref = offline_envelope(design, x)
    assert np.max(np.abs(streamed - ref)) <= 1e-12
    assert np.array_equal(streamed, ref)            # in fact bit for bit: sosfilt's state is all there is
    # the envelope of a rectified zero-mean signal: positive on average, the low-frequency artefact gone
    assert ref[:, 500:].mean() > 0.3 and abs(np.mean(np.abs(ref[:, 500:]) - ref[:, 500:])) < 1e-3


def test_restart_returns_to_rest_and_excitation_is_normalised_and_clipped():
    design = EmgFilter(2000.0, 20.0, 5.0)
    x = _emg(4000, 1, seed=2)
    env = EmgEnvelope(design, 1)
    env.process(x[:, :1000])
    env.restart()
    again = env.process(x[:, 1000:])
    assert np.max(np.abs(again - offline_envelope(design, x[:, 1000:]))) <= 1e-12
    u = excitation_of(np.array([[-0.1, 0.2, 0.5, 3.0]]), np.array([[0.5]]))
    assert u.tolist() == [[0.0, 0.4, 1.0, 1.0]]


def test_bad_designs_are_refused():
    with pytest.raises(ValueError, match="below half emg_rate_hz"):
        EmgFilter(100.0, 60.0, 6.0)
    with pytest.raises(ValueError, match="emg_lowpass_hz"):
        EmgFilter(1000.0, 30.0, 0.0)
    with pytest.raises(ValueError, match="channels x samples"):
        EmgEnvelope(EmgFilter(), 2).process(np.zeros((3, 10)))


def test_synthetic_bursts_are_seeded_and_their_envelope_follows_the_drive():
    from muscle_ros.signals.emg_synth import EmgBursts

    gen = EmgBursts()
    t, emg, d = gen.samples()
    t2, emg2, _ = EmgBursts().samples()
    assert np.array_equal(emg, emg2) and not np.array_equal(emg, EmgBursts(seed=2).samples()[1])
    env = offline_envelope(EmgFilter(), emg)
    rest, full = (t > 0.2) & (t < 0.45), (t > 1.0) & (t < 1.45)   # before the first burst; inside it
    assert np.abs(env[rest]).max() < 0.05                          # the 1.5 Hz artefact is filtered out
    assert np.mean(env[full]) == pytest.approx(np.sqrt(2 / np.pi), rel=0.1)   # E|N(0,1)| at level 1
    assert np.concatenate(gen.blocks(20)).tolist() == emg.tolist()
