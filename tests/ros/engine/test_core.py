"""Pure parts of the node: deadline scheduler, tick statistics, input validation, health levels."""

from __future__ import annotations

import math

import numpy as np
import pytest

from muscle_ros.model import Drive, form, make_stepper
from muscle_ros.ros.engine.core import Channel, MuscleCore, Verdict
from muscle_ros.ros.engine.params import parse_params
from muscle_ros.ros.runtime.timing import Scheduler, TickStats

P = 1_000_000  # 1 kHz in ns


def test_scheduler_one_tick_per_deadline():
    s = Scheduler(1000.0, t0_ns=0, max_catch_up=10)
    assert s.due(-1).run == 0
    d = s.due(0)
    assert (d.run, d.skipped, d.first_index) == (1, 0, 0)
    assert s.due(P - 1).run == 0
    assert s.due(P + 300_000).run == 1 and s.next_deadline() == 2 * P


def test_scheduler_catches_up_then_skips():
    s = Scheduler(1000.0, t0_ns=0, max_catch_up=3)
    s.due(0)
    d = s.due(3 * P + 10)              # ticks 1, 2, 3 due: caught up back-to-back
    assert (d.run, d.skipped, d.first_index) == (3, 0, 1)
    d = s.due(20 * P)                  # ticks 4..20 due, only 1 + 3 run, 13 skipped
    assert (d.run, d.skipped) == (4, 13) and d.first_index == 17 and s.skipped == 13
    assert s.next_index == 21


def test_scheduler_exact_grid_at_non_integer_periods():
    s = Scheduler(3000.0, t0_ns=0, max_catch_up=0)
    assert s.deadline(3000) == 1_000_000_000            # no drift: 3000 ticks = 1 s exactly
    assert s.deadline(1) == 333_333


def test_scheduler_rebases_when_the_clock_jumps_back():
    s = Scheduler(100.0, t0_ns=10**12, max_catch_up=5)
    for k in range(5):
        s.due(10**12 + k * 10_000_000)
    d = s.due(0)                                        # simulation restarted
    assert s.rebases == 1 and d.run == 1


def test_tick_stats_window_and_overruns():
    st = TickStats(P, capacity=64)
    for k in range(50):
        start = k * P + (400_000 if k == 20 else 0)
        st.record(k * P, start, start + (1_500_000 if k == 30 else 50_000))
    w = st.window()
    assert w.ticks == 50 and st.overruns == 1
    assert w.period_error_max_ms == pytest.approx(0.4)
    assert st.total_period_error_ms(50) == pytest.approx(0.01)
    assert st.total_period_error_ms(100) == pytest.approx(0.41)
    assert st.window().ticks == 0                       # the next window starts empty


def test_scheduler_resume_after_a_pause_neither_catches_up_nor_skips():
    s = Scheduler(1000.0, t0_ns=0, max_catch_up=3)
    for k in range(5):
        s.due(k * P)                                    # ticks 0..4
    s.resume_at(10**9)                                  # paused; resumed: next tick (5) due at 1 s
    assert s.next_deadline() == 10**9 and s.due(10**9 - 1).run == 0
    d = s.due(10**9)
    assert (d.run, d.skipped, d.first_index) == (1, 0, 5) and s.skipped == 0
    assert s.due(10**9 + P).first_index == 6            # the grid goes on one period apart


def test_tick_stats_pause_is_no_period_sample_and_ends_the_window():
    st = TickStats(P, capacity=64)
    for k in range(10):
        st.record(k * P, k * P, k * P + 10_000)
    st.pause()
    assert st.window().ticks == 0                       # what came before the pause is not reported after it
    for k in range(10, 20):
        t = 5 * 10**9 + k * P                           # 5 s later
        st.record(t, t, t + 10_000)
    assert st.window().ticks == 10
    assert st.total_period_error_ms(100) == pytest.approx(0.01)   # the 5 s gap is no period error


def _core(**kw):
    p = parse_params({"force_limit": 100.0, "displacement_limit": 0.1, **kw})
    return MuscleCore(p, form("M1_I_A1"))


def test_input_verdicts():
    c = _core()
    assert c.offer(Channel.EXTERNAL_FORCE, 10.0, 1) is Verdict.ACCEPTED
    assert c.offer(Channel.EXTERNAL_FORCE, math.nan, 2) is Verdict.REJECTED_NONFINITE
    assert c.offer(Channel.EXTERNAL_FORCE, -math.inf, 3) is Verdict.REJECTED_NONFINITE
    assert c.offer(Channel.EXTERNAL_FORCE, 1e300, 4) is Verdict.REJECTED_RANGE
    assert c.held[0] == 10.0                            # the last valid value is held
    assert c.offer(Channel.ACTIVATION, 7.0, 5) is Verdict.CLAMPED and c.held[1] == 1.0
    assert c.offer(Channel.ACTIVATION, -1.0, 6) is Verdict.CLAMPED and c.held[1] == 0.0
    assert c.offer(Channel.INSERTION_DISPLACEMENT, 0.5, 7) is Verdict.REJECTED_RANGE
    assert c.malformed(Channel.ACTIVATION) is Verdict.REJECTED_MALFORMED
    cnt = c.counters(Channel.EXTERNAL_FORCE)
    assert (cnt.received, cnt.rejected_nonfinite, cnt.rejected_range, cnt.rejected) == (4, 2, 1, 3)
    assert c.total_rejected() == 5 and c.total_clamped() == 2


def test_step_equals_the_model_stepper_and_drive_reset_are_applied_at_ticks():
    c = _core()
    ref = make_stepper(form("M1_I_A1"), "des", 1000.0)
    c.offer(Channel.EXTERNAL_FORCE, 10.0, 1)
    c.offer(Channel.INSERTION_DISPLACEMENT, -0.01, 1)
    for _ in range(5):
        c.step()
        out = c.out()
        ref.step(10.0, 0.0, 0.0, Drive.FORCE)
        assert np.array_equal(out, ref.out)
    c.request_drive(Drive.DISPLACEMENT)
    c.step()
    out = c.out()
    ref.step(0.0, 0.0, -0.01, Drive.DISPLACEMENT)
    assert np.array_equal(out, ref.out)
    assert list(c.applied) == [0.0, 0.0, -0.01, 1.0, 6.0, 0.0]
    c.request_reset()
    c.step()
    assert c.applied[4] == 1.0 and c.resets == 1


def test_stale_channels_only_for_the_current_drive():
    c = _core()
    c.offer(Channel.ACTIVATION, 0.5, 1_000)
    c.offer(Channel.INSERTION_DISPLACEMENT, 0.0, 1_000)
    assert c.stale_channels(1_000 + int(0.2e9), 0.1) == (Channel.ACTIVATION,)   # force drive
    assert c.stale_channels(1_000 + int(0.2e9), 0.0) == ()                      # 0 = never stale
    c.request_drive(Drive.DISPLACEMENT)
    c.step()
    assert set(c.stale_channels(1_000 + int(0.2e9), 0.1)) == {Channel.ACTIVATION, Channel.INSERTION_DISPLACEMENT}


def test_health_levels():
    pytest.importorskip("diagnostic_msgs")
    from diagnostic_msgs.msg import DiagnosticStatus

    from muscle_ros.ros.nodes.diagnostics import HealthInputs, assess
    from muscle_ros.ros.runtime.timing import WindowStats

    good = WindowStats(1000, 0.999, 1000.0, 0.1, 0.3, 40.0, 90.0, 0.05)
    ok = HealthInputs(1000.0, good, 0, 0, 0, (), 0, "", 0)
    assert assess(ok).level == DiagnosticStatus.OK
    slow = WindowStats(950, 0.999, 950.0, 0.1, 0.3, 40.0, 90.0, 0.05)
    assert assess(HealthInputs(1000.0, slow, 0, 0, 0, (), 0, "", 0)).level == DiagnosticStatus.WARN
    dead = WindowStats(500, 0.999, 500.0, 0.1, 0.3, 40.0, 90.0, 0.05)
    assert assess(HealthInputs(1000.0, dead, 0, 0, 0, (), 0, "", 0)).level == DiagnosticStatus.ERROR
    h = assess(HealthInputs(1000.0, good, 0, 0, 3, ("activation",), 0, "", 0))
    assert h.level == DiagnosticStatus.WARN and "3 inputs rejected" in h.message and "activation" in h.message
    h = assess(HealthInputs(1000.0, good, 0, 0, 0, (), 0, "disk full", 0))
    assert h.level == DiagnosticStatus.ERROR and "disk full" in h.message
