"""Nothing invented: what a node applies lies within what the commands asked for.

Random command streams (hypothesis) with pauses, steps, ramps, lost samples, duplicates and
arrival jitter, stamped or unstamped (placed by ``Dejitter``), go through ``TimedChannel`` alone,
through the single node's ``MuscleCore`` and through the group's ``GroupCore``; every applied
value must lie within the hull of the samples received so far (a steady ramp may be continued
for a bounded time), and the force the node computes is bounded by the offline simulation of
the received commands.  Pure: a fake clock, no DDS.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from muscle_ros.model import Drive, form, make_stepper
from muscle_ros.ros.engine.core import Channel, MuscleCore
from muscle_ros.ros.engine.group_core import GroupCore
from muscle_ros.ros.engine.group_params import parse_group
from muscle_ros.ros.engine.params import parse_params
from muscle_ros.ros.engine.timed import EXTRAPOLATION_SEGMENTS, STEADY_SLOPE, Dejitter, Hold, TimedChannel

MS = 1_000_000
T0 = 1_700_000_000 * 10**9
DELAY = 2 * MS
LEVELS = (-0.010, 0.0, 0.005)      # no three of them are evenly spaced: a level stream has no ramp


@dataclass(frozen=True)
class Sample:
    arrival: int      # ns on the tick clock
    sent: int         # the sender's time (the stamp of a stamped stream)
    seq: int          # publication sequence number
    value: float


@st.composite
def streams(draw: st.DrawFn, ramps: bool) -> list[Sample]:
    """Parts of 1-120 samples each, after a pause of 0-60 ms; 1 kHz or 500 Hz; some samples
    lost, some duplicated, arrivals jittered by up to 0.3 ms (and a rare 3 ms stall)."""
    t = T0 + draw(st.integers(0, 999_999))
    seq = 0
    out: list[Sample] = []
    value = 0.0
    for _ in range(draw(st.integers(1, 6))):
        t += draw(st.sampled_from((0, 1, 7, 20, 30, 60))) * MS
        period = draw(st.sampled_from((MS, 2 * MS)))
        n = draw(st.integers(1, 120))
        slope = draw(st.sampled_from((-0.01, 0.0, 0.02))) if ramps else 0.0    # m/s
        level = draw(st.sampled_from(LEVELS))
        if ramps:
            level = value + draw(st.sampled_from((0.0, 0.004, -0.003)))     # a ramp part may start with a step
        for k in range(n):
            v = level + slope * k * period / 1e9
            seq += 1
            if draw(st.integers(0, 19)) == 0:
                t += period
                continue                                   # lost (its sequence number is skipped)
            jitter = draw(st.integers(20_000, 300_000))
            if draw(st.integers(0, 49)) == 0:
                jitter += 3 * MS
            s = Sample(t + jitter, t, seq, v)
            out.append(s)
            if draw(st.integers(0, 29)) == 0:
                out.append(Sample(s.arrival + 5_000, t, seq, v))      # delivered twice
            value = v
            t += period
    if not out:                                            # every sample lost: one arrives
        out.append(Sample(t + 50_000, t, seq + 1, value))
    return sorted(out, key=lambda s: s.arrival)


def _ticks(samples: list[Sample], tail_ms: int = 40) -> np.ndarray:
    start = samples[0].arrival - 3 * MS
    n = (samples[-1].arrival - start) // MS + tail_ms
    return start + 370_123 + np.arange(n, dtype=np.int64) * MS


def _times(samples: list[Sample], stamped: bool) -> list[int]:
    if stamped:
        return [s.sent for s in samples]
    dj = Dejitter()
    return [dj.place(s.arrival, s.seq) for s in samples]


def _drive(samples: list[Sample], stamped: bool, ticks: np.ndarray, push, at) -> tuple[np.ndarray, np.ndarray]:
    """Push each sample before the first tick at or after its arrival; per tick the applied value
    and the hull (lo, hi) of everything received by then (0 = the initial value)."""
    times = _times(samples, stamped)
    applied = np.empty(ticks.size)
    hull = np.empty((ticks.size, 2))
    lo = hi = 0.0
    i = 0
    for j, tick in enumerate(ticks):
        while i < len(samples) and samples[i].arrival <= tick:
            push(times[i], samples[i].value)
            lo, hi = min(lo, samples[i].value), max(hi, samples[i].value)
            i += 1
        applied[j] = at(int(tick))
        hull[j] = lo, hi
    return applied, hull


def _ramp_allowance(samples: list[Sample]) -> float:
    """How far a steady ramp may be continued past its newest sample: at most
    EXTRAPOLATION_SEGMENTS of its last increment (an increment between two received samples)."""
    by_time = sorted(samples, key=lambda s: s.sent)
    step = max((abs(b.value - a.value) for a, b in zip(by_time, by_time[1:], strict=False)), default=0.0)
    return (1.0 + STEADY_SLOPE) * EXTRAPOLATION_SEGMENTS * step + 1e-15


_SETTINGS = settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@_SETTINGS
@given(samples=streams(ramps=False), stamped=st.booleans(), hold=st.sampled_from(Hold))
def test_a_channel_applies_nothing_outside_the_received_levels(samples, stamped, hold):
    ch = TimedChannel(hold, DELAY, 0.0)
    applied, hull = _drive(samples, stamped, _ticks(samples), ch.push, ch.at)
    assert np.all(applied >= hull[:, 0]) and np.all(applied <= hull[:, 1]), (
        f"applied {applied.min()}..{applied.max()} outside the commands")


@_SETTINGS
@given(samples=streams(ramps=True), stamped=st.booleans())
def test_a_ramp_is_continued_only_a_bounded_way(samples, stamped):
    ch = TimedChannel(Hold.FOH, DELAY, 0.0)
    applied, hull = _drive(samples, stamped, _ticks(samples), ch.push, ch.at)
    tol = _ramp_allowance(samples)
    assert np.all(applied >= hull[:, 0] - tol) and np.all(applied <= hull[:, 1] + tol)


def test_the_step_after_a_pause_is_held_not_extrapolated():
    """x_0 = -10 mm at 1 kHz, a 30 ms pause, then x_0 = 0 (the demo's part change): the landed
    code applied +90 mm, extrapolating the 10 mm step over 9 ms."""
    samples = [Sample(T0 + k * MS + 80_000, T0 + k * MS, k + 1, -0.010) for k in range(300)]
    t2 = T0 + 330 * MS
    samples += [Sample(t2 + k * MS + 80_000, t2 + k * MS, 301 + k, 0.0) for k in range(300)]
    for stamped in (False, True):
        ch = TimedChannel(Hold.FOH, DELAY, 0.0)
        applied, _ = _drive(samples, stamped, _ticks(samples), ch.push, ch.at)
        assert applied.min() == -0.010 and applied.max() == 0.0


def test_an_early_sample_of_a_sparse_stream_is_not_placed_after_its_arrival():
    """Activation sent at 0 s, 1.000 s and 1.113 s: the third arrives long before the estimated
    grid's next point (2.000 s); placing it there lost a whole demo phase."""
    dj = Dejitter()
    arrivals = [T0, T0 + 1_000 * MS, T0 + 1_113 * MS]
    placed = [dj.place(a, k + 1) for k, a in enumerate(arrivals)]
    assert placed[2] <= arrivals[2]
    ch = TimedChannel(Hold.ZOH, DELAY, 0.0)
    for p, v in zip(placed, (0.0, 0.0, 1.0), strict=True):
        ch.push(p, v)
    assert ch.at(arrivals[2] + DELAY) == 1.0


def test_a_knot_in_force_after_the_tick_is_not_extrapolated_backwards():
    """A full buffer makes its oldest pending sample the knot in force before its time."""
    ch = TimedChannel(Hold.FOH, MS, 0.0, capacity=2)
    ch.at(T0)
    for k, v in enumerate((1.0, 2.0, 3.0)):
        ch.push(T0 + (k + 5) * MS, v)
    assert ch.overflows == 1
    assert 0.0 <= ch.at(T0 + MS) <= 3.0


def _offline_max_force(samples: list[Sample], ticks: np.ndarray) -> float:
    """The received commands applied as they arrive (each from the first tick after it)."""
    st_ = make_stepper(form("M1_I_A1"), "des", 1000.0)
    x = 0.0
    i = 0
    peak = 0.0
    for tick in ticks:
        while i < len(samples) and samples[i].arrival <= tick:
            x = samples[i].value
            i += 1
        out = st_.step(0.0, 1.0, x, Drive.DISPLACEMENT)
        peak = max(peak, abs(float(out[3 * st_.n])))
    return peak


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(samples=streams(ramps=False), stamped=st.booleans())
def test_node_and_group_force_is_bounded_by_the_offline_simulation(samples, stamped):
    """The single node's core and the group's core, fed the same displacement stream: applied
    x_0 within the received levels, |P_kurcz| within 2x the offline force of the same commands."""
    ticks = _ticks(samples)
    core = MuscleCore(parse_params({"drive": "displacement"}), form("M1_I_A1"))
    core.offer(Channel.ACTIVATION, 1.0, 1)
    group = GroupCore(parse_group({"muscles": ["a", "b"], "drive": "displacement"}),
                      [form("M1_I_A1")] * 2)
    group.offer(Channel.ACTIVATION, [1.0, 1.0], 1)
    times = _times(samples, stamped)
    live = np.empty((ticks.size, 3))
    x_applied = np.empty((ticks.size, 3))
    i = 0
    for j, tick in enumerate(ticks):
        while i < len(samples) and samples[i].arrival <= tick:
            v = samples[i].value
            core.offer(Channel.INSERTION_DISPLACEMENT, v, int(tick), times[i])
            group.offer(Channel.INSERTION_DISPLACEMENT, [v, 0.5 * v], int(tick), times[i])
            i += 1
        core.step(int(tick))
        group.step(int(tick))
        live[j] = core.p_kurcz[0], group.batch.p_kurcz[0], group.batch.p_kurcz[1]
        x_applied[j] = core.applied[2], group.applied[0, 2], group.applied[1, 2]
    lo, hi = min(0.0, *LEVELS), max(0.0, *LEVELS)
    assert np.all(x_applied >= lo) and np.all(x_applied <= hi)
    peak = _offline_max_force(samples, ticks)
    assert np.max(np.abs(live[:, :2])) <= 2.0 * peak + 1e-9
    assert np.max(np.abs(live[:, 2])) <= 2.0 * 0.5 * peak + 1e-9


def test_applied_values_beyond_the_limits_are_bounded_and_counted():
    """A steady ramp continued past its newest sample stops at the displacement limit (counted)."""
    core = MuscleCore(parse_params({"drive": "displacement", "displacement_limit": 0.0105}), form("M1_I_A1"))
    group = GroupCore(parse_group({"muscles": ["a"], "drive": "displacement", "displacement_limit": 0.0105}),
                      [form("M1_I_A1")])
    for k in range(11):                         # 0 .. 10 mm at 1 mm/ms, then the sender stops
        t = T0 + k * MS
        core.offer(Channel.INSERTION_DISPLACEMENT, k * 1e-3, t, t)
        group.offer(Channel.INSERTION_DISPLACEMENT, [k * 1e-3], t, t)
    xs, xg = [], []
    for k in range(20):
        core.step(T0 + k * MS)
        group.step(T0 + k * MS)
        xs.append(core.applied[2])
        xg.append(group.applied[0, 2])
    assert max(xs) == 0.0105 and max(xg) == 0.0105
    assert xs == pytest.approx(xg, abs=0)
    assert xs[12] == pytest.approx(0.010)       # the newest sample (10 mm at 12 ms) was applied
    assert core.applied_limited[2] >= 1 and int(group.applied_limited[2, 0]) == core.applied_limited[2]
