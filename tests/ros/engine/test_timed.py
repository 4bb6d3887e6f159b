"""Timed inputs (pure): jitter buffer with FOH/ZOH, late samples, immediate mode, de-jittering.

Synthetic streams on a fake clock (integer ns); no DDS, no sleeping.
"""

from __future__ import annotations

import numpy as np
import pytest

from muscle_ros.model import Drive, form, make_stepper
from muscle_ros.ros.engine.core import Channel, MuscleCore
from muscle_ros.ros.engine.params import parse_params
from muscle_ros.ros.engine.timed import Dejitter, Hold, TimedChannel

MS = 1_000_000
V = -0.01          # m/s, the isokinetic ramp
T_BASE = 1_700_000_000 * 10**9   # a ROS-time-like epoch, so float rounding is realistic


def _run(channel: TimedChannel, samples: list[tuple[int, int, float]], ticks: np.ndarray) -> np.ndarray:
    """Feed (arrival, time, value) samples to the tick that takes them (first tick at or after
    the arrival), evaluate each tick; returns the values."""
    order = sorted(samples)
    out = np.empty(len(ticks))
    i = 0
    for j, t in enumerate(ticks):
        while i < len(order) and order[i][0] <= t:
            channel.push(order[i][1], order[i][2])
            i += 1
        out[j] = channel.at(int(t))
    return out


def _ticks(seconds: float, rate_hz: float = 1000.0, phase_ns: int = 370_123) -> np.ndarray:
    n = int(seconds * rate_hz)
    return T_BASE + phase_ns + (np.arange(n) * (10**9 / rate_hz)).astype(np.int64)


@pytest.mark.parametrize("sender_hz", [100.0, 500.0, 1000.0, 2000.0, 1300.0])
def test_stamped_ramp_is_reconstructed_exactly(sender_hz):
    rng = np.random.default_rng(1)
    delay = int(1.5 * 10**9 / sender_hz) + MS          # one sender period + 1 ms of latency
    ch = TimedChannel(Hold.FOH, delay, 0.0)
    p = 10**9 / sender_hz
    stamps = T_BASE + (np.arange(int(1.2 * sender_hz)) * p).astype(np.int64)
    lat = rng.uniform(0.05, 0.95, stamps.size) * MS                   # below the delay's budget
    samples = [(int(s + d), int(s), V * (s - T_BASE) / 1e9) for s, d in zip(stamps, lat, strict=True)]
    ticks = _ticks(1.1)
    x = _run(ch, samples, ticks)
    ok = ticks - delay >= stamps[0] + p          # after the first sample has been in force
    ok &= ticks - delay <= stamps[-1]
    ideal = V * (ticks - delay - T_BASE) / 1e9
    assert ok.sum() > 900
    assert np.max(np.abs(x[ok] - ideal[ok])) < 1e-15
    assert ch.late == 0 and ch.underruns == 0


def test_zoh_applies_each_sample_at_its_time_plus_delay():
    ch = TimedChannel(Hold.ZOH, 2 * MS, 0.0)
    ticks = T_BASE + np.arange(10) * MS
    # sample for T_BASE + 3.5 ms arrives early; applied from the first tick >= 5.5 ms
    samples = [(T_BASE, T_BASE + 3 * MS + MS // 2, 1.0), (T_BASE + MS, T_BASE + 6 * MS, 2.0)]
    x = _run(ch, samples, ticks)
    assert list(x) == [0.0] * 6 + [1.0] * 2 + [2.0] * 2
    assert ch.late == 0 and ch.pending() == 0


def test_late_samples_are_applied_at_once_and_counted():
    ch = TimedChannel(Hold.ZOH, 2 * MS, 0.0)
    ch.push(T_BASE, 1.0)
    assert ch.at(T_BASE + 2 * MS) == 1.0
    assert ch.at(T_BASE + 3 * MS) == 1.0
    # a sample whose apply time (T+2.5 ms) lies before the last tick (T+3 ms): late
    assert ch.push(T_BASE + MS // 2, 5.0) is False
    assert ch.late == 1
    assert ch.at(T_BASE + 4 * MS) == 5.0
    # older than the sample in force: obsolete (counted late, not applied)
    assert ch.push(T_BASE + MS // 4, 9.0) is False
    assert ch.late == 2 and ch.at(T_BASE + 5 * MS) == 5.0


def test_foh_runs_through_late_samples_and_extrapolates_when_dry():
    """A ramp whose samples come late or not at all (within the delay) stays exact."""
    ch = TimedChannel(Hold.FOH, 2 * MS, 0.0)
    def ramp(t: float) -> float:
        return V * (t - T_BASE) / 1e9

    for k in range(3):
        ch.push(T_BASE + k * MS, ramp(T_BASE + k * MS))
    for k in range(3, 7):                      # ticks at 3..6 ms: 4..6 past the newest knot (2+2 ms)
        assert ch.at(T_BASE + k * MS) == pytest.approx(ramp(T_BASE + (k - 2) * MS), rel=1e-12)
    assert ch.underruns == 0
    # the sample for 3 ms (apply time 5 ms) arrives after the 6 ms tick: late, on the line
    assert ch.push(T_BASE + 3 * MS, ramp(T_BASE + 3 * MS)) is False
    assert ch.late == 1 and ch.underruns == 3          # ticks 5, 6 ms (and 4 ms) ran dry
    assert ch.at(T_BASE + 7 * MS) == pytest.approx(ramp(T_BASE + 5 * MS), rel=1e-12)
    # extrapolation stops one segment plus 4 delays past the newest knot (5 + 1 + 8 ms)
    assert ch.at(T_BASE + 16 * MS) == pytest.approx(ramp(T_BASE + 12 * MS), rel=1e-12)
    assert ch.at(T_BASE + 17 * MS) == pytest.approx(ramp(T_BASE + 12 * MS), rel=1e-12)
    assert ch.at(T_BASE + 30 * MS) == ch.at(T_BASE + 31 * MS)
    # a sparse step command: FOH from a knot far in the past is a step delayed by <= delay
    ch2 = TimedChannel(Hold.FOH, 2 * MS, 0.0)
    ch2.push(T_BASE, 0.0)
    ch2.at(T_BASE + 3 * MS)
    ch2.push(T_BASE + 5_000 * MS, 0.01)
    assert ch2.at(T_BASE + 5_001 * MS) == pytest.approx(0.01 * 4_999 / 5_000)
    assert ch2.at(T_BASE + 5_002 * MS) == 0.01
    assert ch2.at(T_BASE + 5_100 * MS) == 0.01                   # sparse: held, not extrapolated


def test_out_of_order_and_repeated_stamps():
    ch = TimedChannel(Hold.FOH, MS, 0.0)
    ch.push(T_BASE + 4 * MS, 4.0)
    ch.push(T_BASE + 2 * MS, 2.0)
    ch.push(T_BASE + 4 * MS, 40.0)                  # same time: the newer value wins
    assert ch.pending() == 2
    assert ch.at(T_BASE + 3 * MS) == 2.0
    assert ch.at(T_BASE + 4 * MS) == pytest.approx(2.0 + 38.0 / 2)
    assert ch.at(T_BASE + 5 * MS) == 40.0


def test_buffer_overflow_drops_the_oldest():
    ch = TimedChannel(Hold.ZOH, MS, 0.0, capacity=4)
    for k in range(6):
        ch.push(T_BASE + k * MS, float(k))
    assert ch.overflows == 2 and ch.pending() == 4
    assert ch.at(T_BASE) == 1.0                     # the newest dropped one is in force


def test_delay_zero_is_the_immediate_hold_of_today():
    """input_delay 0: MuscleCore's step with tick times equals the step without (latest value)."""
    rng = np.random.default_rng(3)
    raw = {"drive": "displacement", "input_delay": 0.0}
    core_t, core_0 = (MuscleCore(parse_params(raw), form("M1_I_A1")) for _ in range(2))
    ref = make_stepper(form("M1_I_A1"), "des", 1000.0)
    for k in range(300):
        tick = T_BASE + k * MS
        for _ in range(rng.integers(0, 3)):       # 0, 1 or 2 samples between ticks
            x = float(rng.normal(0, 1e-3))
            a = float(rng.uniform(0, 1))
            t_sample = tick - int(rng.integers(0, 5 * MS))   # any time: ignored
            for c, tt in ((core_t, t_sample), (core_0, None)):
                c.offer(Channel.INSERTION_DISPLACEMENT, x, k, tt)
                c.offer(Channel.ACTIVATION, a, k, tt)
        core_t.step(tick)
        core_0.step()
        ref.step(0.0, core_0.held[1], core_0.held[2], Drive.DISPLACEMENT)
        assert np.array_equal(core_t.applied, core_0.applied)
        assert np.array_equal(core_t.out(), ref.out)
    assert core_t.total_late() == 0


def test_core_applies_the_foh_path_at_tick_times():
    core = MuscleCore(parse_params({"drive": "displacement", "input_delay": 0.003}), form("M1_I_A1"))
    for k in range(20):                              # stamped ramp, 2 kHz
        t = T_BASE + k * MS // 2
        core.offer(Channel.INSERTION_DISPLACEMENT, V * (t - T_BASE) / 1e9, 0, t)
    core.offer(Channel.ACTIVATION, 1.0, 0, T_BASE)
    tick = T_BASE + 7 * MS + 250_000
    core.step(tick)
    assert core.applied[2] == pytest.approx(V * (tick - 3 * MS - T_BASE) / 1e9, rel=1e-12)
    assert core.applied[1] == 1.0


def _jittered_arrivals(rng, n: int, period_ns: float, sigma_ns: float, stalls: int = 0) -> np.ndarray:
    grid = T_BASE + 400_000 + np.arange(n) * period_ns
    arr = grid + np.abs(rng.normal(0, sigma_ns, n)) + 80_000        # one-sided delivery delays
    for s in rng.integers(50, n - 20, stalls):                        # DDS stalls: bursts
        stall_end = arr[s] + 4 * MS
        burst = arr[s:s + 20] < stall_end
        arr[s:s + 20][burst] = stall_end
    return np.maximum.accumulate(arr).astype(np.int64), grid


@pytest.mark.parametrize("period_ms,sigma_us", [(1.0, 40.0), (0.5, 40.0), (10.0, 60.0)])
def test_dejitter_places_a_jittered_stream_on_its_grid(period_ms, sigma_us):
    """The placed times are the grid plus a slowly wandering offset (the mean delivery delay):
    sample to sample they move by well under a microsecond, the arrivals by tens."""
    rng = np.random.default_rng(7)
    n = 3000
    arrivals, grid = _jittered_arrivals(rng, n, period_ms * MS, sigma_us * 1e3, stalls=4)
    dj = Dejitter()
    placed = np.array([dj.place(int(a), k + 1) for k, a in enumerate(arrivals)], dtype=np.int64)
    settled = slice(300, None)
    resid = (placed - grid)[settled].astype(float)
    raw = (arrivals - grid)[settled].astype(float)
    step_placed = np.max(np.abs(np.diff(resid)))
    assert step_placed < 1_500, step_placed                      # < 1.5 us sample to sample
    assert np.max(np.abs(np.diff(raw))) > 30 * step_placed
    assert np.max(np.abs(resid - np.median(resid))) < 25_000     # wander < 25 us
    assert abs(dj.state().period_ns / (period_ms * MS) - 1) < 2e-4   # period to 0.02 %
    assert dj.relocks == 0


def test_dejittered_unstamped_ramp_error_is_bounded():
    """1 kHz unstamped ramp, 40 us arrival jitter: FOH of the de-jittered samples follows a
    straight line (one constant delay) to within |v| * 25 us everywhere after lock-in."""
    rng = np.random.default_rng(11)
    arrivals, grid = _jittered_arrivals(rng, 1500, 1.0 * MS, 40e3, stalls=2)   # 4 ms stalls
    values = V * (grid - T_BASE) / 1e9
    delay = 5 * MS                      # covers the stalls

    def applied(dejitter: bool) -> tuple[np.ndarray, np.ndarray, TimedChannel]:
        dj = Dejitter()
        ch = TimedChannel(Hold.FOH, delay, 0.0)
        samples = [(int(a), dj.place(int(a), k + 1) if dejitter else int(a), float(v))
                   for k, (a, v) in enumerate(zip(arrivals, values, strict=True))]
        ticks = _ticks(1.4)
        return ticks, _run(ch, samples, ticks), ch

    ticks, x, ch = applied(True)
    ok = (ticks > T_BASE + 300 * MS) & (ticks < T_BASE + 1400 * MS)
    coef = np.polyfit((ticks[ok] - T_BASE) / 1e9, x[ok], 1)
    err = x[ok] - np.polyval(coef, (ticks[ok] - T_BASE) / 1e9)
    assert coef[0] == pytest.approx(V, rel=1e-4)
    assert np.max(np.abs(err)) < abs(V) * 25e-6
    # without de-jittering the same stream is much rougher (stalls make samples late)
    ticks, x_raw, ch_raw = applied(False)
    err_raw = x_raw[ok] - np.polyval(np.polyfit((ticks[ok] - T_BASE) / 1e9, x_raw[ok], 1),
                                     (ticks[ok] - T_BASE) / 1e9)
    assert np.max(np.abs(err_raw)) > 5 * np.max(np.abs(err))


def test_dejitter_relocks_after_a_pause_and_skips_lost_samples():
    dj = Dejitter()
    t = T_BASE
    for k in range(200):
        dj.place(t + k * MS, k + 1)
    # samples 201..204 lost (best effort): sequence numbers advance the grid
    assert dj.place(t + 204 * MS, 205) == t + 204 * MS
    # the sender pauses 37.3 ms and resumes on a new phase: after `confirm` samples it is the grid
    t2 = t + 204 * MS + 37_300_000
    placed = [dj.place(t2 + k * MS, 206 + k) for k in range(10)]
    assert dj.relocks == 1
    assert all(abs(p - (t2 + k * MS)) < 1_000 for k, p in enumerate(placed) if k >= dj.confirm - 1)
    # a new writer (sequence restarts): starts again from its first arrival
    assert dj.place(t2 + 50 * MS, 1) == t2 + 50 * MS
    # ... but never before the previous sample (a restart on an arrival behind the grid)
    assert dj.place(t2 + 10 * MS, 1) == t2 + 50 * MS + 1
    # a first period taken from a burst (two samples 10 us apart, faster than any sender): it
    # starts again from the second sample
    dj = Dejitter()
    dj.place(t, 1)
    dj.place(t + 10_000, 2)
    placed = [dj.place(t + 2 * MS * k, 2 + k) for k in range(1, 40)]
    assert dj.relocks == 0 and dj.outliers == 0
    assert all(abs(p - (t + 2 * MS * k)) < 1_000 for k, p in zip(range(1, 40), placed, strict=True) if k > 20)
    # a burst that passes the floor (60 us): nothing fits, it starts again
    dj = Dejitter()
    dj.place(t, 1)
    dj.place(t + 60_000, 2)
    placed = [dj.place(t + 2 * MS * k, 2 + k) for k in range(1, 40)]
    assert dj.relocks == 1
    assert all(abs(p - (t + 2 * MS * k)) < 1_000 for k, p in zip(range(1, 40), placed, strict=True) if k > 20)


def test_bad_arguments():
    with pytest.raises(ValueError):
        TimedChannel(Hold.FOH, -1, 0.0)
    with pytest.raises(ValueError):
        Dejitter(window=1)
    from muscle_ros.ros.errors import ParameterError

    with pytest.raises(ParameterError, match="input_delay"):
        parse_params({"input_delay": -0.1})
    with pytest.raises(ParameterError, match="zoh, foh"):
        parse_params({"hold_activation": "spline"})
    with pytest.raises(ParameterError, match="true or false"):
        parse_params({"dejitter": 3})
    assert parse_params({}).input_delay_s() == 0.002
    assert parse_params({"rate_hz": 500.0}).input_delay_s() == 0.004
