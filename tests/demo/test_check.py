"""What the demo tells the user about the node's timing: skipped ticks (the rate was not held)
and late ticks alone (every tick ran, some late) are different statements."""

from __future__ import annotations

from muscle_ros.demo.check import DemoCheck


def _check(bad: int, skipped: int) -> DemoCheck:
    return DemoCheck(rate_hz=1000.0, parts=(), max_abs_p_kurcz_n=19.4, inputs_in_range=True,
                     diagnostics_reports=5, diagnostics_not_ok=bad, diagnostics_message="22 overruns",
                     skipped_ticks=skipped)


def test_no_warning_when_every_report_was_ok():
    assert _check(0, 0).warnings == []


def test_late_ticks_without_skips_do_not_claim_the_rate_was_lost():
    (w,) = _check(2, 0).warnings
    assert "2 of 5 reports (22 overruns)" in w and "none was skipped" in w and "could not hold" not in w


def test_skipped_ticks_say_the_rate_was_not_held():
    (w,) = _check(3, 17).warnings
    assert "could not hold the node's rate" in w and "17 ticks skipped" in w
