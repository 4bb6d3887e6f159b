"""The overload lines' decision logic, fed with loop counters and a fake clock (no DDS)."""

from __future__ import annotations

import pytest

from muscle_ros.ros.runtime.overload import LoopWindow, OverloadReporter, startup_rate_check


def feed(rep: OverloadReporter, windows: list[tuple[float, int, int, int]]) -> list[tuple[float, str, bool]]:
    out = []
    for now, ticks, skipped, overruns in windows:
        line = rep.update(LoopWindow(now, ticks, skipped, overruns))
        if line is not None:
            out.append((now, line.message, line.cleared))
    return out


def test_healthy_loop_prints_nothing():
    rep = OverloadReporter(1000.0)
    assert feed(rep, [(float(t), 1000 if t else 0, 0, 1) for t in range(30)]) == []


def test_overload_is_reported_at_start_then_every_5_s_then_once_when_it_clears():
    rep = OverloadReporter(100_000.0, report_every_s=5.0)
    wins = [(0.0, 0, 0, 0)]
    wins += [(float(t), 25_000, 75_000, 24_000) for t in range(1, 13)]      # 12 s overloaded
    wins += [(float(t), 100_000, 0, 0) for t in range(13, 20)]              # held again
    lines = feed(rep, wins)
    assert [t for t, _m, _c in lines] == [1.0, 6.0, 11.0, 13.0]
    first, second, third, cleared = (m for _t, m, _c in lines)
    assert [c for _t, _m, c in lines] == [False, False, False, True]
    assert first.startswith("loop overloaded: 25000.0 Hz achieved of 100000 Hz configured; "
                            "75000 ticks skipped, 24000 overruns in the last 1.0 s")
    # figures since the previous line, not since start
    assert "375000 ticks skipped, 120000 overruns in the last 5.0 s" in second
    assert third.startswith("loop still overloaded: 25000.0 Hz")
    assert cleared.startswith("loop overload cleared after 12.0 s (100000 Hz held again)")
    assert "25000.0 Hz achieved, 900000 ticks skipped, 288000 overruns" in cleared


def test_skipped_ticks_alone_count_as_overload_and_a_new_episode_reports_again():
    rep = OverloadReporter(1000.0)
    wins = [(0.0, 0, 0, 0), (1.0, 1000, 300, 0), (2.0, 1000, 0, 0), (3.0, 1000, 0, 0), (4.0, 1000, 500, 3)]
    lines = feed(rep, wins)
    assert [(t, c) for t, _m, c in lines] == [(1.0, False), (2.0, True), (4.0, False)]
    assert lines[2][1].startswith("loop overloaded:")


def test_a_stalled_loop_is_overloaded():
    rep = OverloadReporter(1000.0)
    lines = feed(rep, [(0.0, 0, 0, 0), (1.0, 0, 0, 0)])
    assert lines and "0.0 Hz achieved of 1000 Hz" in lines[0][1]


def test_startup_check_warns_only_when_the_period_is_below_the_tick_cost():
    assert startup_rate_check(1000.0, 80_000.0) is None            # 1 ms period, 80 us tick
    assert startup_rate_check(12_500.0, 80_000.0) is None          # exactly one tick per period
    msg = startup_rate_check(100_000.0, 80_000.0)
    assert msg is not None
    assert msg.startswith("rate_hz 100000: the period (10.0 us) is below the measured cost of one tick (~80.0 us")
    assert "at most ~12500 Hz" in msg


def test_bad_reporter_settings_are_rejected():
    with pytest.raises(ValueError):
        OverloadReporter(0.0)
    with pytest.raises(ValueError):
        OverloadReporter(1000.0, report_every_s=0.0)


def test_overload_lines_log_at_both_severities_through_a_real_rclpy_logger(capfd):
    """rclpy refuses one call site logging at two severities (it raises); an overload that starts
    and then clears logs WARN and INFO through the same reporter, and nothing for no line."""
    pytest.importorskip("rclpy")
    from rclpy.logging import get_logger

    from muscle_ros.ros.runtime.overload import OverloadLine, log_overload_line

    logger = get_logger("overload_severity_test")
    for _ in range(2):
        log_overload_line(logger, OverloadLine("loop overloaded: test", cleared=False))
        log_overload_line(logger, OverloadLine("loop overload cleared: test", cleared=True))
        log_overload_line(logger, None)
    lines = [ln for ln in capfd.readouterr().err.splitlines() if "overload_severity_test" in ln]
    assert [ln.split()[0] for ln in lines] == ["[WARN]", "[INFO]"] * 2, lines
    assert [ln.split(": ", 1)[1] for ln in lines] == ["loop overloaded: test", "loop overload cleared: test"] * 2


def test_saturation_guard_drops_and_retakes_realtime_priority():
    from muscle_ros.ros.runtime.loop import SaturationGuard

    g = SaturationGuard(saturated_s=0.5, recovered_s=2.0, retry_s=60.0)
    ms = 1_000_000
    assert [g.update(t * ms, behind=True) for t in range(0, 500, 10)] == [0] * 50   # behind < 0.5 s
    assert g.update(400 * ms, behind=False) == 0                                    # kept up once: restart
    assert all(g.update(t * ms, behind=True) == 0 for t in range(410, 900, 10))
    assert g.update(910 * ms, behind=True) == -1 and g.demoted                       # 0.5 s behind: drop
    assert g.update(920 * ms, behind=True) == 0                                      # stays dropped
    assert all(g.update(t * ms, behind=False) == 0 for t in range(930, 2930, 10))    # < 2 s keeping up
    assert g.update(2930 * ms, behind=False) == 1 and not g.demoted                  # 2 s: retake


def test_a_dropped_loop_tries_realtime_again_and_backs_off_while_the_rate_cannot_be_held():
    """Dropped below every real-time thread a loop may never keep up for recovered_s, even once
    the overload has passed: it retakes SCHED_FIFO after retry_s regardless, and waits twice as
    long after each try that ends behind again (up to retry_max_s); a try that holds starts afresh."""
    from muscle_ros.ros.runtime.loop import PriorityChange, SaturationGuard

    ms = 1_000_000
    g = SaturationGuard(saturated_s=0.5, recovered_s=2.0, retry_s=2.0, retry_max_s=5.0)

    def behind_until_dropped(t0: int) -> int:
        """ms of the drop, behind every 10 ms from t0."""
        for t in range(t0, t0 + 10_000, 10):
            change = g.update(t * ms, behind=True)
            if change is PriorityChange.DROP:
                return t
            assert change is PriorityChange.KEEP
        raise AssertionError("never dropped")

    drops, tries = [], []
    t = 0
    for _ in range(5):                                   # a rate that cannot be held: behind throughout
        drops.append(behind_until_dropped(t))
        t = drops[-1] + 10
        while (change := g.update(t * ms, behind=True)) is PriorityChange.KEEP:
            t += 10
        assert change is PriorityChange.RETRY and not g.demoted
        tries.append(t)
        t += 10
    # dropped after 0.5 s behind, tried after 2, 4, 5 (the cap), 5, 5 s without SCHED_FIFO
    assert [b - a for a, b in zip(drops, tries, strict=True)] == [2000, 4000, 5000, 5000, 5000]
    # each try: behind from its next wake-up (10 ms later) for 0.5 s, dropped again
    assert [b - a for a, b in zip(tries, drops[1:], strict=False)] == [510, 510, 510, 510]
    assert g.retry_ns == 5000 * ms
    # the overload has passed: the last try keeps up, and after saturated + recovered the wait is 2 s again
    assert all(g.update(u * ms, behind=False) is PriorityChange.KEEP for u in range(t, t + 3000, 10))
    assert g.retry_ns == 2000 * ms and not g.demoted
    t += 3000
    drop = behind_until_dropped(t)
    t = drop + 10
    while g.update(t * ms, behind=True) is PriorityChange.KEEP:
        t += 10
    assert t - drop == 2000
    # dropped and keeping up for recovered_s (below retry_s): retaken as kept up, not as a try
    g2 = SaturationGuard(saturated_s=0.5, recovered_s=2.0, retry_s=60.0)
    behind = [g2.update(u * ms, behind=True) for u in range(10, 520, 10)]
    assert behind[-1] is PriorityChange.DROP
    kept = [g2.update(u * ms, behind=False) for u in range(520, 2530, 10)]
    assert kept[-1] is PriorityChange.RETAKE and set(kept[:-1]) == {PriorityChange.KEEP}
