"""The speed probe bench-report records with every section: a real timing of the bench's group
step, recorded before and after the section's runs and shown in docs/benchmarks.md."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

import muscle_ros.bench.report as report
from muscle_ros.bench.speed import SpeedProbe
from muscle_ros.model import form, form_names, make_stepper
from repo_paths import REPO


def test_the_probe_steps_the_bench_mix_and_times_every_step():
    probe = SpeedProbe(muscles=12, steps=30, repeats=3)
    b = probe._batch
    assert b.m == 12
    assert [s.solver.value for s in b.steppers] == ["ide" if i % 4 == 3 else "des" for i in range(12)]
    assert probe._d.tolist() == [1 if i % 3 == 2 else 0 for i in range(12)]
    assert [s.n for s in b.steppers] == [make_stepper(form(form_names()[i]), "des").n for i in range(12)]
    us = probe.measure()
    assert math.isfinite(us) and us > 0.0
    assert b.steps.tolist() == [90] * 12           # reset, then 3 blocks of 30 steps
    assert np.all(np.isfinite(b.outputs)) and np.any(b.p_kurcz != 0.0)   # it stepped a loaded muscle
    probe.measure()
    assert b.steps.tolist() == [90] * 12           # each measurement starts from rest


def test_a_probe_needs_something_to_time():
    with pytest.raises(ValueError, match=">= 1"):
        SpeedProbe(muscles=0)


def test_a_section_records_the_probe_around_its_runs_and_the_page_shows_it():
    calls: list[str] = []

    def probe() -> float:
        calls.append("probe")
        return 90.04 if len(calls) == 1 else 123.46

    def measure() -> list[dict[str, float]]:
        calls.append("runs")
        return []

    sec = report._section(measure, probe)
    assert calls == ["probe", "runs", "probe"]
    assert (sec["probe_us_before"], sec["probe_us_after"]) == (90.0, 123.5)
    assert "probe_us_before" not in report._section(lambda: [])

    data = copy.deepcopy(report.load(REPO / "docs" / "benchmarks.json"))
    name = "node1"
    data["sections"][name].pop("probe_us_before", None)
    data["sections"][name].pop("probe_us_after", None)
    without = report.render(data)
    data["sections"][name].update(probe_us_before=90.0, probe_us_after=123.5)
    page = report.render(data)
    assert "speed probe before / after: 90.0 / 123.5 µs" in page
    assert page.count("speed probe before / after") == without.count("speed probe before / after") + 1
