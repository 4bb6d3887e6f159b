"""Every figure README quotes from docs/benchmarks.md is the one measured there: the quoted text
between ``<!--bench:KEY-->`` markers equals ``quote(KEY)`` of docs/benchmarks.json, and
docs/benchmarks.md is exactly what ``render`` makes of that file (generated, not edited)."""

from __future__ import annotations

import copy

import pytest

from muscle_ros.bench.report import FIGURES, MARKER, load, quote, render, update_readme
from repo_paths import REPO

ROOT = REPO
DATA = ROOT / "docs" / "benchmarks.json"


@pytest.fixture(scope="module")
def data():
    return load(DATA)


@pytest.mark.parametrize("doc, least", [("README.md", 10), ("docs/controller_guide.md", 8)])
def test_docs_quote_the_measured_figures(data, doc, least):
    marks = MARKER.findall((ROOT / doc).read_text(encoding="utf-8"))
    assert len(marks) >= least, f"{doc} quotes its performance figures from docs/benchmarks.md"
    wrong = [(key, text, quote(data, key)) for key, text in marks if text != quote(data, key)]
    assert wrong == [], f"run `muscle-ros bench-report --render-only --readme {doc}` after a new measurement"


def test_benchmarks_md_is_rendered_from_the_json(data):
    assert (ROOT / "docs" / "benchmarks.md").read_text(encoding="utf-8") == render(data) + "\n"


def test_every_section_has_at_least_three_runs_and_its_machine(data):
    assert data["runs"] >= 3 and data["machine"]["cores"] >= 1 and data["commit"]
    for name, sec in data["sections"].items():
        assert name in FIGURES
        assert len(sec["rows"]) >= 3, name
        assert sec["load_before"] and sec["load_after"]


def test_quote_is_the_spread_and_update_rewrites_only_the_markers(data):
    d = copy.deepcopy(data)
    rows = d["sections"]["node1"]["rows"]
    for r, v in zip(rows, (1.234, 0.5, 2.0), strict=False):
        r["latency_p99_periods"] = v
    assert quote(d, "node1.latency_p99_periods") == "0.50–2.00 periods"
    for r in rows:
        r["latency_p99_periods"] = 1.0
    assert quote(d, "node1.latency_p99_periods") == "1.00 periods"
    text = "p99 <!--bench:node1.latency_p99_periods-->9 periods<!--/bench--> (and 9 periods here)"
    want = "p99 <!--bench:node1.latency_p99_periods-->1.00 periods<!--/bench--> (and 9 periods here)"
    assert update_readme(text, d) == want
    with pytest.raises(KeyError, match="allowed"):
        quote(d, "node1.no_such_figure")


def test_measuring_some_sections_keeps_the_others_and_dates_the_new_ones(data, tmp_path, monkeypatch):
    import json

    import muscle_ros.bench.report as report

    (tmp_path / "benchmarks.json").write_text(json.dumps(data))
    fresh_rows = copy.deepcopy(data["sections"]["group1"]["rows"])
    for r in fresh_rows:
        r["published_percent"] = 12.5
    asked: list[tuple[str, ...]] = []

    def fake_collect(runs, domain_id, sections=tuple(FIGURES), log=None):
        asked.append(tuple(sections))
        return {"started": "x", "finished": "2026-12-24 09:00", "runs": runs, "machine": {}, "commit": "c",
                "sections": {s: {"load_before": "0", "load_after": "0", "at": "2026-12-24 09:00",
                                 "commit": "abc", "rows": fresh_rows} for s in sections}}

    monkeypatch.setattr(report, "collect", fake_collect)
    assert report.run(3, tmp_path, None, False, 0, ("group1",)) == 0
    merged = load(tmp_path / "benchmarks.json")
    assert asked == [("group1",)]
    assert quote(merged, "group1.published_percent") == "12.50 %"
    assert merged["sections"]["node1"] == data["sections"]["node1"]          # kept as measured
    assert merged["machine"] == data["machine"] and merged["finished"] == "2026-12-24 09:00"
    assert "measured 2026-12-24 09:00 UTC at commit abc" in (tmp_path / "benchmarks.md").read_text()
    assert report.run(3, tmp_path, None, False, 0, ("group9",)) == 2        # unknown: nothing measured
    assert asked == [("group1",)]
