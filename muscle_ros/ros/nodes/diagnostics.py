"""One DiagnosticStatus per muscle node from the loop's and inputs' statistics."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

from .diag_cdr import RawStatus
from ..runtime.timing import PHASES, WindowStats

__all__ = ["Health", "HealthInputs", "assess", "build_status", "format_value", "loop_figures", "raw_status"]


@dataclass(frozen=True)
class HealthInputs:
    rate_hz: float                 # configured
    window: WindowStats
    overruns_window: int
    skipped_window: int
    rejected_window: int
    stale: tuple[str, ...]
    wrong_type_publishers: int
    recording_error: str
    model_faults_window: int
    clock_problem: str = ""        # sim time: waiting for /clock, or paused ('' = none)
    strangers: tuple[str, ...] = ()        # command_publishers: "<node>@<topic>" not allowed, present


@dataclass(frozen=True)
class Health:
    level: bytes
    message: str


def assess(h: HealthInputs) -> Health:
    """WARN when the rate or inputs degrade, ERROR when the loop falls well behind or data is lost."""
    errors: list[str] = []
    warns: list[str] = []
    w = h.window
    if h.clock_problem:            # no ticks because the sim clock does not move: say that, not "no ticks"
        warns.append(h.clock_problem)
    elif w.ticks >= 2 and w.seconds > 0:
        ratio = w.rate_hz / h.rate_hz
        if ratio < 0.90:
            errors.append(f"rate {w.rate_hz:.1f} Hz < 90% of {h.rate_hz:g} Hz")
        elif ratio < 0.99:
            warns.append(f"rate {w.rate_hz:.1f} Hz < 99% of {h.rate_hz:g} Hz")
        period_ms = 1e3 / h.rate_hz
        if math.isfinite(w.period_error_p99_ms) and w.period_error_p99_ms > 0.5 * period_ms:
            warns.append(f"period jitter p99 {w.period_error_p99_ms:.3f} ms > half a period")
    elif w.ticks < 2:
        errors.append("no ticks in the last window")
    if h.skipped_window > 0:
        (errors if h.skipped_window > 0.1 * max(w.ticks, 1) else warns).append(
            f"{h.skipped_window} ticks skipped")
    if h.overruns_window > 0.01 * max(w.ticks, 1):
        warns.append(f"{h.overruns_window} overruns")
    if h.rejected_window:
        warns.append(f"{h.rejected_window} inputs rejected")
    if h.stale:
        warns.append("stale inputs: " + ", ".join(h.stale))
    if h.wrong_type_publishers:
        warns.append(f"{h.wrong_type_publishers} publisher(s) of a wrong type on input topics")
    if h.model_faults_window:
        errors.append(f"{h.model_faults_window} non-finite model outputs (model reset)")
    if h.strangers:
        errors.append("commands refused while a publisher not in command_publishers is on the topic: "
                      + ", ".join(h.strangers))
    if h.recording_error:
        errors.append(f"recording failed: {h.recording_error}")
    if errors:
        return Health(DiagnosticStatus.ERROR, "; ".join(errors + warns))
    if warns:
        return Health(DiagnosticStatus.WARN, "; ".join(warns))
    return Health(DiagnosticStatus.OK, "running")


def loop_figures(rate_hz: float, w: WindowStats, loop: Any) -> dict[str, object]:
    """The loop's diagnostics keys (rate, period error, step time, ticks), for every node kind."""
    return {
        "rate_hz_configured": rate_hz,
        "rate_hz_achieved": w.rate_hz,
        "period_jitter_p99_ms": w.period_error_p99_ms,
        "period_jitter_max_ms": w.period_error_max_ms,
        "period_jitter_p99_ms_run": loop.stats.total_period_error_ms(99.0),
        "lateness_p99_ms": w.lateness_p99_ms,
        "step_time_p99_us": w.step_time_p99_us,
        "step_time_max_us": w.step_time_max_us,
        "ticks": loop.stats.count,
        "ticks_window": w.ticks,
        "overruns": loop.stats.overruns,
        "skipped_ticks": loop.scheduler.skipped,
        "clock_rebases": loop.scheduler.rebases,       # the tick clock went back (e.g. /clock restarted)
        **{f"tick_{name}_us_{q}": v for name, pq in zip(PHASES, w.phase_us, strict=False)
           for q, v in zip(("p50", "p99"), pq, strict=True)},
    }


def raw_status(name: str, hardware_id: str, health: Health, values: dict[str, object]) -> RawStatus:
    """The status as plain values (the group's path: diag_cdr writes its bytes directly)."""
    return RawStatus(health.level, name, health.message, hardware_id, [(k, format_value(v)) for k, v in values.items()])


def build_status(name: str, hardware_id: str, health: Health, values: dict[str, object]) -> DiagnosticStatus:
    raw = raw_status(name, hardware_id, health, values)
    st = DiagnosticStatus()
    st.level = raw.level
    st.name = raw.name
    st.message = raw.message
    st.hardware_id = raw.hardware_id
    st.values = [KeyValue(key=k, value=v) for k, v in raw.values]
    return st


def format_value(v: object) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)
