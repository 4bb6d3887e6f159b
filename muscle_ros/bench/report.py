"""docs/benchmarks.md: the performance figures README quotes, measured by one command.

``muscle-ros bench-report --runs 3`` runs, in this order and alone on the machine as far as it
can tell (the load average is recorded before and after every section):

- ``node1`` / ``node4``: ``bench-node`` with one node / four nodes, 10 s at 1 kHz each run;
- ``group<m>``: ``bench-node --group m`` for m in ``GROUP_SIZES``, 8 s per run (1,400: over two
  pinned group processes, ``--shards 2``);
- ``controller700`` / ``controller700_delay0`` / ``controller100_delay0``: the issue-16 targets'
  conditions, a controller sending all three arrays at 1 kHz (``--all-inputs --input-rate 1000``;
  the last two with input_delay 0), with the part of the latency up to the tick beside it;
- ``ramp_float64`` / ``ramp_stamped``: ``bench-ramp`` (the isokinetic ramp streamed at 1 kHz,
  Float64 de-jittered / PointStamped), its deviation from the offline ideal ramp.

Every figure keeps all its runs; docs/benchmarks.json holds them with the machine facts and
docs/benchmarks.md is rendered from that file (``render``).  README quotes a figure between
``<!--bench:KEY-->`` and ``<!--/bench-->``: the text there is ``quote(KEY)`` (the spread
min–max over the runs), which ``--readme README.md`` rewrites and a test checks.
"""

from __future__ import annotations

import json
import os
import platform
import re
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from .speed import PROBE_MUSCLES

__all__ = ["CONTROLLER_RUNS", "ControllerRun", "FIGURES", "Figure", "GROUP_SHARDS", "GROUP_SIZES", "MARKER",
           "add_arguments", "collect", "load", "main", "quote", "render", "run", "run_args", "update_readme"]

GROUP_SIZES = (1, 10, 100, 200, 400, 700, 1400)
GROUP_SHARDS = {1400: 2}                       # sizes measured over several pinned group processes


@dataclass(frozen=True)
class ControllerRun:
    """A group driven as a full controller drives it: all three array inputs at 1 kHz."""

    muscles: int
    params: tuple[str, ...] = ()               # more group parameters (bench-node --param)
    title: str = ""


#: the issue-16 targets' conditions (``bench-node --group M --all-inputs --input-rate 1000 [--param ...]``)
CONTROLLER_RUNS = {
    "controller700": ControllerRun(700, (), "700 muscles, a controller sending all three arrays at 1 kHz "
                                   "(`bench-node --group 700 --all-inputs --input-rate 1000`)"),
    "controller700_delay0": ControllerRun(700, ("input_delay:=0.0",), "700 muscles, all three arrays at 1 kHz, "
                                          "input_delay 0 (`... --group 700 --all-inputs --input-rate 1000 "
                                          "--param input_delay:=0.0`)"),
    "controller100_delay0": ControllerRun(100, ("input_delay:=0.0",), "100 muscles, all three arrays at 1 kHz, "
                                          "input_delay 0 (`... --group 100 --all-inputs --input-rate 1000 "
                                          "--param input_delay:=0.0`)"),
}
MARKER = re.compile(r"<!--bench:([\w.]+)-->(.*?)<!--/bench-->", re.S)


@dataclass(frozen=True)
class Figure:
    """One quoted figure: its JSON path below a section, unit, decimals and what it is."""

    field: str
    unit: str
    fmt: str             # format spec of one value (".2f", ".1e")
    what: str


_RUN = (Figure("published_percent", "%", ".2f", "ticks published"),
        Figure("node_period_error_p99_ms_run", "ms", ".2f", "node-side p99 period error (whole run)"),
        Figure("node_period_error_p99_ms_worst_second", "ms", ".2f", "node-side p99 period error (worst second)"),
        Figure("latency_p50_periods", "periods", ".2f", "input-to-output latency p50"),
        Figure("latency_p99_periods", "periods", ".2f", "input-to-output latency p99"))
_NODE = (*_RUN, Figure("node_step_time_p99_us_worst_second", "µs", ".0f", "step time p99 (worst second)"),
         Figure("client_period_error_p99_ms", "ms", ".2f", "client-side p99 period error"))
_GROUP = (*_RUN, Figure("cpu_fraction", "% of a core", ".0f", "CPU of the group process"),
          Figure("state_percent", "%", ".2f", "ticks of muscles/state and origin_force received"))
#: a controller's latency in its two parts: up to the stamp of the first output that used the command
#: (delivery, input_delay, the wait for the tick), and the rest (the output's delivery)
_CONTROLLER = (*_GROUP, Figure("applied_after_p99_periods", "periods", ".2f",
                               "of the latency p99, the part up to the tick"))
_RAMP = (Figure("max_abs_error_ramp_n", "N", ".1e", "largest deviation of P_kurcz from the ideal ramp"),
         Figure("missing_steps", "ticks", ".0f", "ticks missing from the recording"))
FIGURES: dict[str, tuple[Figure, ...]] = {
    "node1": _NODE, "node4": _NODE, **{f"group{m}": _GROUP for m in GROUP_SIZES},
    **{name: _CONTROLLER for name in CONTROLLER_RUNS},
    "ramp_float64": _RAMP, "ramp_stamped": _RAMP}
TITLES = {"node1": "one node (`muscle-ros bench-node --duration 10`)",
          "node4": "four nodes (`muscle-ros bench-node --nodes 4 --duration 10`; every node's figures)",
          **{f"group{m}": f"group of {m} (`muscle-ros bench-node --group {m} --duration 8`)" for m in GROUP_SIZES
             if m not in GROUP_SHARDS},
          **{f"group{m}": f"{m} muscles over {k} group processes pinned one per core (`muscle-ros bench-node "
                          f"--group {m} --shards {k} --duration 8`; every process's figures)"
             for m, k in GROUP_SHARDS.items()},
          **{name: run.title for name, run in CONTROLLER_RUNS.items()},
          "ramp_float64": "ramp, Float64 de-jittered (`muscle-ros bench-ramp`)",
          "ramp_stamped": "ramp, PointStamped (`muscle-ros bench-ramp --stamped`)"}


def _scaled(f: Figure, v: float) -> float:
    return 100.0 * v if f.field == "cpu_fraction" else v


def _values(data: dict[str, Any], key: str) -> tuple[Figure, list[float]]:
    section, _, field = key.rpartition(".")
    if section not in FIGURES:
        raise KeyError(f"{key}: no section {section!r} (allowed: {', '.join(FIGURES)})")
    found = [f for f in FIGURES[section] if f.field == field]
    if not found:
        raise KeyError(f"{key}: no figure {field!r} (allowed: {', '.join(f.field for f in FIGURES[section])})")
    fig = found[0]
    rows = data["sections"][section]["rows"]
    return fig, [_scaled(fig, float(r[field])) for r in rows]


def _fmt(v: float, fmt: str) -> str:
    return format(v, fmt)


def quote(data: dict[str, Any], key: str) -> str:
    """The text README shows for ``key``: ``lo–hi unit`` over the runs (one value if they agree)."""
    fig, vals = _values(data, key)
    lo, hi = _fmt(min(vals), fig.fmt), _fmt(max(vals), fig.fmt)
    return f"{lo} {fig.unit}" if lo == hi else f"{lo}–{hi} {fig.unit}"


def render(data: dict[str, Any]) -> str:
    """docs/benchmarks.md from docs/benchmarks.json (deterministic: a test re-renders it)."""
    m = data["machine"]
    lines = ["# Benchmarks", "",
             "Generated by `muscle-ros bench-report` (muscle_ros/bench/report.py) from",
             "[benchmarks.json](benchmarks.json); do not edit by hand. README quotes these figures as the",
             "spread min–max over the runs (a test checks that it does).", "",
             f"- measured: {data['started']} to {data['finished']} (UTC), {data['runs']} runs per section",
             f"- machine: {m['cpu']}, {m['cores']} cores, {m['memory_gib']} GiB, {m['kernel']}",
             f"- software: Python {m['python']}, {m['rmw']}, commit {data['commit']}",
             "- node and client as the commands start them: SCHED_FIFO 20 / 10 where permitted, GC frozen,",
             "  loop thread; one client process on the same 2 cores as the nodes (its load is part of the figures)",
             "- speed probe (sections measured since 2026-12-25): CPU µs of one `BatchStepper.step` of the bench's",
             f"  {PROBE_MUSCLES}-muscle group, best of 5 x 200 steps, just before and after the section",
             "  (muscle_ros/bench/speed.py): on this VM the same code measured up to twice as slow within an",
             "  hour, the load average at most 1.08 where read (0 % steal where vmstat watched): load does not show it",
             ""]
    for section, figs in FIGURES.items():
        sec = data["sections"].get(section)
        if sec is None:
            continue
        when = f"measured {sec['at']} UTC at commit {sec['commit']}; " if "at" in sec else ""
        speed = (f"; speed probe before / after: {sec['probe_us_before']:.1f} / {sec['probe_us_after']:.1f} µs"
                 if "probe_us_before" in sec else "")
        lines += [f"## {TITLES[section]}", "",
                  f"{when}Load average before / after: {sec['load_before']} / {sec['load_after']}{speed}; "
                  f"{len(sec['rows'])} measurements.", "",
                  "| figure | min | median | max | unit |", "|---|---|---|---|---|"]
        for f in figs:
            if not all(f.field in r for r in sec["rows"]):     # measured before the figure existed
                continue
            _, vals = _values(data, f"{section}.{f.field}")
            lines.append(f"| {f.what} | {_fmt(min(vals), f.fmt)} | {_fmt(statistics.median(vals), f.fmt)} | "
                         f"{_fmt(max(vals), f.fmt)} | {f.unit} |")
        lines.append("")
    return "\n".join(lines)


def update_readme(text: str, data: dict[str, Any]) -> str:
    """Every ``<!--bench:KEY-->...<!--/bench-->`` of ``text`` with ``quote(KEY)`` inside."""
    return MARKER.sub(lambda mt: f"<!--bench:{mt.group(1)}-->{quote(data, mt.group(1))}<!--/bench-->", text)


def load(path: Path) -> dict[str, Any]:
    data: dict[str, Any] = json.loads(Path(path).read_text())
    return data


# -- measuring -------------------------------------------------------------------------------------
def _load_avg() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def _machine() -> dict[str, Any]:
    cpu = platform.processor() or "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    mem = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30
    return {"cpu": cpu, "cores": os.cpu_count(), "memory_gib": round(mem), "kernel": platform.release(),
            "python": platform.python_version(),
            "rmw": os.environ.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp (default)")}


def _commit() -> str:
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                             cwd=Path(__file__).resolve().parents[2], timeout=10)
        return out.stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


SETTLE_LOAD = 1.0          # a section starts once the 1-minute load average is below this ...
SETTLE_MAX_S = 90.0        # ... or after this long (the wait is recorded with the section)


def _settle(log: Any) -> float:
    """Wait for the previous section's processes to leave the load average; seconds waited."""
    t0 = time.monotonic()
    while os.getloadavg()[0] >= SETTLE_LOAD and time.monotonic() - t0 < SETTLE_MAX_S:
        time.sleep(2.0)
    waited = time.monotonic() - t0
    if waited > 1.0:
        print(f"bench-report: waited {waited:.0f} s for the load to settle ({_load_avg()})", file=log, flush=True)
    return waited


def _section(measure: Callable[[], list[dict[str, Any]]], probe: Callable[[], float] | None = None) -> dict[str, Any]:
    """One section's runs with the load average and, with ``probe`` (``SpeedProbe.measure``), the
    machine's speed before and after them."""
    speed_before = probe() if probe is not None else 0.0
    before = _load_avg()
    at = time.strftime("%Y-%m-%d %H:%M", time.gmtime())
    rows = measure()
    sec: dict[str, Any] = {"load_before": before, "load_after": _load_avg(), "at": at, "commit": _commit(),
                           "rows": rows}
    if probe is not None:
        sec["probe_us_before"], sec["probe_us_after"] = round(speed_before, 1), round(probe(), 1)
    return sec


def collect(runs: int = 3, domain_id: int = 0, sections: tuple[str, ...] = tuple(FIGURES),
            log: Any = sys.stderr) -> dict[str, Any]:
    """Run every section ``runs`` times; the JSON document ``render`` and ``quote`` read."""
    from dataclasses import asdict

    from ..ros.engine.params import GcMode
    from .nodes import BenchConfig, run_bench
    from .group import run_group_bench
    from .ramp import RampConfig, result_dict, run_ramp
    from .speed import SpeedProbe

    started = time.strftime("%Y-%m-%d %H:%M", time.gmtime())
    out: dict[str, Any] = {"started": started, "runs": runs, "machine": _machine(), "commit": _commit(),
                           "sections": {}}

    def nodes(n: int) -> list[dict[str, Any]]:
        rows = []
        for _ in range(runs):
            cfg = BenchConfig(nodes=n, duration_s=10.0, gc_mode=GcMode.FREEZE, domain_id=domain_id)
            rows += [asdict(f) for f in run_bench(cfg, log)]
        return rows

    def group(m: int) -> list[dict[str, Any]]:
        cfg = BenchConfig(duration_s=8.0, domain_id=domain_id)
        return [asdict(f) for f in run_group_bench(cfg, (m,), log, runs=runs, shards=GROUP_SHARDS.get(m, 1))]

    def controller(run: ControllerRun) -> list[dict[str, Any]]:
        cfg = BenchConfig(duration_s=8.0, domain_id=domain_id, input_rate_hz=1000.0, extra_params=run.params)
        return [asdict(f) for f in run_group_bench(cfg, (run.muscles,), log, runs=runs, all_inputs=True)]

    def ramp(stamped: bool) -> list[dict[str, Any]]:
        return [result_dict(run_ramp(RampConfig(stamped=stamped, domain_id=domain_id), None, log))
                for _ in range(runs)]

    jobs: dict[str, Callable[[], list[dict[str, Any]]]] = {
        "node1": lambda: nodes(1), "node4": lambda: nodes(4),
        **{f"group{m}": (lambda m=m: group(m)) for m in GROUP_SIZES},
        **{name: (lambda run=run: controller(run)) for name, run in CONTROLLER_RUNS.items()},
        "ramp_float64": lambda: ramp(False), "ramp_stamped": lambda: ramp(True)}
    probe = SpeedProbe()
    for name in sections:
        _settle(log)
        print(f"bench-report: {name} ({runs} runs), load {_load_avg()}", file=log, flush=True)
        out["sections"][name] = _section(jobs[name], probe.measure)
    out["finished"] = time.strftime("%Y-%m-%d %H:%M", time.gmtime())
    return out


def run(runs: int = 3, out: Path = Path("docs"), readme: Path | None = None, render_only: bool = False,
        domain_id: int = 0, sections: tuple[str, ...] = ()) -> int:
    """Measure (or, ``render_only``, read ``out``/benchmarks.json), write benchmarks.md, rewrite
    ``readme``'s quoted figures; the exit code (2: ``render_only`` without a benchmarks.json, or
    an unknown section).  ``sections``: measure only these and keep the others of the JSON."""
    unknown = [name for name in sections if name not in FIGURES]
    if unknown:
        print(f"muscle-ros bench-report: unknown section {unknown[0]!r} (allowed: {', '.join(FIGURES)})",
              file=sys.stderr)
        return 2
    if sections and not render_only:
        path = out / "benchmarks.json"
        data = load(path) if path.is_file() else {"sections": {}}
        fresh = collect(runs, domain_id, sections)
        if "started" not in data:                 # no earlier report: this one's header
            data.update({k: v for k, v in fresh.items() if k != "sections"})
        data["sections"].update(fresh["sections"])
        data["finished"] = fresh["finished"]
        out.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(data, indent=1) + "\n")
    elif render_only:
        if not (out / "benchmarks.json").is_file():
            print(f"muscle-ros bench-report: --render-only needs {out / 'benchmarks.json'} (measure first: "
                  "muscle-ros bench-report --runs 3)", file=sys.stderr)
            return 2
        data = load(out / "benchmarks.json")
    else:
        data = collect(runs, domain_id)
        out.mkdir(parents=True, exist_ok=True)
        (out / "benchmarks.json").write_text(json.dumps(data, indent=1) + "\n")
    (out / "benchmarks.md").write_text(render(data) + "\n")
    if readme is not None:
        readme.write_text(update_readme(readme.read_text(), data))
    print(f"wrote {out / 'benchmarks.md'}" + (f" and the figures of {readme}" if readme else ""))
    return 0


def add_arguments(ap: Any) -> None:
    ap.add_argument("--runs", type=int, default=3, help="measurements per section (>= 3 for a spread)")
    ap.add_argument("--out", type=Path, default=Path("docs"), help="folder of benchmarks.json and benchmarks.md")
    ap.add_argument("--readme", type=Path, default=None, help="also rewrite the quoted figures of this README")
    ap.add_argument("--render-only", action="store_true", help="re-render benchmarks.md (and README) from the JSON")
    ap.add_argument("--domain", type=int, default=None, help="ROS_DOMAIN_ID (default: env or from the pid)")
    ap.add_argument("--sections", type=lambda v: tuple(x for x in v.split(",") if x), default=(),
                    help="measure only these sections (comma-separated, e.g. controller700,group1400) and keep "
                         "the others of benchmarks.json")


def run_args(ns: Any) -> int:
    """``run`` with the parsed arguments of ``add_arguments``."""
    domain = ns.domain if ns.domain is not None else int(os.environ.get("ROS_DOMAIN_ID", os.getpid() % 200 + 20))
    return run(ns.runs, Path(ns.out), ns.readme, ns.render_only, domain, ns.sections)


def main(argv: list[str] | None = None) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog="muscle-ros bench-report", description=(__doc__ or "").split("\n\n")[0])
    add_arguments(ap)
    return run_args(ap.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
