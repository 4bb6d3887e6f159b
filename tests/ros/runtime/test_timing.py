"""The tick's phases in TickStats windows and in the loop's diagnostics keys (no DDS)."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from muscle_ros.ros.nodes.diagnostics import loop_figures
from muscle_ros.ros.runtime.timing import PHASES, Scheduler, TickStats

P = 1_000_000


def test_window_gives_each_phase_median_and_p99_of_the_ticks_that_marked_them():
    st = TickStats(P, capacity=256)
    for k in range(200):
        if k % 2 == 0:                                   # odd ticks mark nothing (e.g. a shell without phases)
            st.phase(10_000 + k * 100, 200_000, 3_000_000 if k == 100 else 50_000)
        st.record(k * P, k * P, k * P + 300_000)
    w = st.window()
    (in50, in99), (st50, st99), (out50, out99) = w.phase_us
    assert in50 == pytest.approx((10_000 + 100 * 100) / 1e3, rel=0.02)    # median of 10 000 + k·100, k even
    assert in99 == pytest.approx(29.8, rel=0.01)
    assert st50 == st99 == 200.0
    assert out50 == 50.0 and out99 > 50.0                # the one slow output phase shows in the p99
    assert st.window().phase_us == ()                    # nothing recorded since


def test_loop_figures_carry_the_phases_only_when_marked():
    st = TickStats(P, capacity=64)
    loop = SimpleNamespace(stats=st, scheduler=Scheduler(1000.0, 0, 3))
    for k in range(10):
        st.record(k * P, k * P, k * P + 1000)
    keys = loop_figures(1000.0, st.window(), loop)
    assert not any(k.startswith("tick_") for k in keys)
    for k in range(10, 20):
        st.phase(1_000, 2_000, 3_000)
        st.record(k * P, k * P, k * P + 6000)
    keys = loop_figures(1000.0, st.window(), loop)
    assert [keys[f"tick_{n}_us_p50"] for n in PHASES] == [1.0, 2.0, 3.0]
    assert [keys[f"tick_{n}_us_p99"] for n in PHASES] == [1.0, 2.0, 3.0]
