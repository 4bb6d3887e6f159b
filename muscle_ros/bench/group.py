"""``muscle-ros bench-node --group N[,N...]``: one group node of N muscles over real DDS.

For each N it starts ``muscle_ros.group`` with N muscles (forms cycling
over the 54, every 4th on IDE, every 3rd in displacement drive), streams array
activations whose first entry is unique per message, listens to
``muscles/applied_input`` and, as a controller reads the state and the forces, to
``muscles/state`` and ``muscles/origin_force`` (``CONTROLLER_READS``; the node sends
surface_points and lengths to no one when no one subscribes) and reports:

- published: distinct tick stamps received / grid ticks between the first and the last;
  ``state_percent`` the same of the state and the forces (the fewer of the two);
- node-side period error p99: the group's own whole-run figure and its worst second (/diagnostics);
- CPU: the group process's utime + stime over the window (/proc/<pid>/stat, all threads)
  as a fraction of one core;
- inputs: an activation array per send (``input_rate_hz``), with ``all_inputs`` also
  external_force and insertion_displacement arrays;
- latency: from sending an input to receiving the first applied_input that used it, in periods;
  of it "the tick" (the stamp of that applied_input - the send time): the input's delivery and
  input_delay (the node applies an input at the first tick at or after its receive time, de-jittered,
  + input_delay), so input_delay plus 0-1 period for a sender not locked to the ticks, more when the
  input arrived late; the rest is the output's delivery (the receive lag);
- whether the client kept up: the client never converts a message (at 700 muscles an
  applied_input is ~100 kB): its receive thread reads the stamp, muscle 0's activation and
  its step index from the CDR bytes (``bench.cdr``) and drops the bytes.  The node skips no
  step without skipping its tick, so the step indices say how many messages the node
  published between the first and the last received (``node_published``) against how many
  arrived (``client_received``); nothing lost, with the receive lag (arrival - stamp) below
  ``KEPT_UP_LAG_PERIODS`` and not growing over the window, is ``client_kept_up`` (the client's
  own CPU time is reported beside it).

``runs`` > 1 starts a fresh group per run and adds the spread (min / median / max) per size.
Figures on a shared machine are noisy; the benchmark belongs on an otherwise idle one.
"""

from __future__ import annotations

import functools
import json
import os
import resource
import statistics
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Generic, TypeVar

import numpy as np

from .nodes import BenchConfig, _prio_yaml, client_rt
from .cdr import CdrError, JointStateLayout, stamp_ns
from ..clients.process import NodeProcess
from .window import first_seen, percentile, stream_window

__all__ = [
    "AppliedInputSampler",
    "CONTROLLER_READS",
    "GroupFigures",
    "Shard",
    "StampSampler",
    "bench_muscles",
    "format_group_spread",
    "format_group_table",
    "group_args",
    "group_figures_json",
    "process_cpu_seconds",
    "run_group_bench",
    "shard_sizes",
    "shards_yaml",
]


@dataclass(frozen=True)
class GroupFigures:
    muscles: int
    points: int
    seconds: float
    grid_ticks: int
    received_ticks: int
    published_percent: float
    node_period_error_p99_ms_run: float
    node_period_error_p99_ms_worst_second: float
    node_step_time_p99_us_worst_second: float
    node_overruns: int
    node_skipped: int
    cpu_fraction: float               # of one core, group process, over the window
    inputs_sent: int
    inputs_seen: int
    latency_p50_periods: float
    latency_p99_periods: float
    latency_max_periods: float
    node_rt_priority: int
    client_rt_priority: int
    run: int = 1
    node_published: int = 0           # step indices of muscle 0 from the first to the last received
    client_received: int = 0          # distinct step indices received
    client_cpu_fraction: float = float("nan")   # this client process (all threads), of one core
    receive_lag_p99_periods: float = float("nan")      # arrival - stamp
    receive_lag_growth_periods: float = float("nan")   # median lag, last tenth of the window - first tenth
    client_kept_up: bool = False      # nothing lost, lag p99 < KEPT_UP_LAG_PERIODS, not growing by 2 periods
    # the node's tick phases (inputs, step, outputs: ``timing.PHASES``), µs: the median over the
    # diagnostics windows of each window's p50, and the worst window's p99
    phase_p50_us: tuple[float, ...] = ()
    phase_p99_us: tuple[float, ...] = ()
    shard: str = ""                   # the group's namespace when one size is split over processes
    # the stamp (tick time) of the first applied_input that used an input - its send time: the input's
    # delivery + input_delay + the wait for the next tick; latency = this + the output's delivery
    applied_after_p50_periods: float = float("nan")
    applied_after_p99_periods: float = float("nan")
    # muscles/state and muscles/origin_force (the state and the forces), which the client also takes
    # as a controller would: the fewer distinct stamps of the two received within applied_input's
    # span, and that against its tick grid (-1: not listened to)
    state_received_ticks: int = -1
    state_percent: float = float("nan")


#: a receive lag (arrival - stamp) p99 beyond this many periods counts as not keeping up: a reader
#: with a stable backlog is behind even when it loses nothing (and a reliable writer whose
#: history is full then blocks the node)
KEPT_UP_LAG_PERIODS = 100.0
#: the outputs the client takes besides applied_input, as a controller would (the state and the
#: forces); the node does not send the others (surface_points, lengths) to nobody
CONTROLLER_READS = ("state", "origin_force")


Row = TypeVar("Row", bound=tuple[Any, ...])


class _RawSampler(Generic[Row]):
    """One row read from the serialized bytes of each message of a topic, in the receive thread
    (no message object is built); a message it cannot read is counted in ``undecodable``."""

    def __init__(self) -> None:
        self.rows: list[Row] = []
        self.undecodable = 0

    def _row(self, t: int, data: bytes) -> Row:
        raise NotImplementedError

    def __call__(self, data: bytes) -> None:
        t = time.time_ns()
        try:
            self.rows.append(self._row(t, data))
        except (CdrError, IndexError):
            self.undecodable += 1

    def __len__(self) -> int:
        return len(self.rows)

    def clear(self) -> None:
        self.rows = []


class AppliedInputSampler(_RawSampler[tuple[int, int, float, float]]):
    """Receive time, stamp, muscle 0's activation and step index of each group applied_input."""

    def __init__(self) -> None:
        super().__init__()
        self._layout: JointStateLayout | None = None

    def _row(self, t: int, data: bytes) -> tuple[int, int, float, float]:
        lay = self._layout
        if lay is None or not lay.fits(data):
            lay = self._layout = JointStateLayout.of(data)
        return t, stamp_ns(data), lay.position(data, 1), lay.position(data, 4)


class StampSampler(_RawSampler[tuple[int, int]]):
    """Receive time and stamp of each message of a topic with a header (the group's
    muscles/state and origin_force: what a controller reads)."""

    def _row(self, t: int, data: bytes) -> tuple[int, int]:
        return t, stamp_ns(data)


def bench_muscles(m: int, first: int = 0) -> list[dict[str, str]]:
    """The bench's mix, muscles ``first`` .. ``first + m - 1``: forms cycling over the 54, every
    4th muscle on IDE, every 3rd in displacement drive; per muscle its ``<muscle>.`` parameters
    (form, then solver and drive where they are not the defaults)."""
    from ..model import form_names

    forms = form_names()
    out = []
    for i in range(first, first + m):
        mp = {"form": forms[i % len(forms)]}
        if i % 4 == 3:
            mp["solver"] = "ide"
        if i % 3 == 2:
            mp["drive"] = "displacement"
        out.append(mp)
    return out


def group_args(cfg: BenchConfig, m: int, namespace: str = "/bench") -> list[str]:
    """--ros-args of a group of m mixed muscles (``bench_muscles``)."""
    args = ["-r", f"__ns:={namespace}", "-r", "__node:=muscles",
            "-p", f"muscles:=[{','.join(f'm{i}' for i in range(m))}]",
            "-p", f"rate_hz:={cfg.rate_hz}", "-p", f"loop:={cfg.loop.value}", "-p", f"gc_mode:={cfg.gc_mode.value}",
            "-p", f"realtime_priority:={_prio_yaml(cfg.realtime_priority)}",
            "-p", f"cpu_dma_latency_us:={_prio_yaml(cfg.cpu_dma_latency_us)}", "-p", "stale_timeout_s:=1.0"]
    for i, mp in enumerate(bench_muscles(m)):
        for key, value in mp.items():
            args += ["-p", f"m{i}.{key}:={value}"]
    for extra in cfg.extra_params:                   # e.g. input_delay:=0.0, surface_points_rate_hz:=100.0
        args += ["-p", extra]
    return args


def process_cpu_seconds(pid: int) -> float:
    """utime + stime of every thread of ``pid`` so far (/proc/<pid>/stat fields 14, 15)."""
    text = Path(f"/proc/{pid}/stat").read_text()
    fields = text[text.rindex(")") + 2:].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


@dataclass(frozen=True)
class Shard:
    """One group process of a measurement: its namespace, muscles and process id."""

    base: str
    muscles: int
    pid: int


def shard_sizes(m: int, shards: int) -> list[int]:
    """m muscles over ``shards`` groups, as even as can be (the first ones one more)."""
    if not 1 <= shards <= m:
        raise ValueError(f"{shards} shards for {m} muscles (allowed: 1 .. {m})")
    return [m // shards + (1 if k < m % shards else 0) for k in range(shards)]


def shards_yaml(cfg: BenchConfig, m: int, shards: int, namespace: str = "/bench") -> str:
    """A ``muscle-ros launch`` file of ``shards`` group sections ``<namespace>/s<k>/muscles``
    sharing m muscles of the bench's mix (``bench_muscles``)."""
    import yaml

    doc: dict[str, Any] = {}
    first = 0
    for k, n in enumerate(shard_sizes(m, shards)):
        names = [f"m{i}" for i in range(first, first + n)]
        p: dict[str, Any] = {"muscles": names, "rate_hz": cfg.rate_hz, "loop": cfg.loop.value,
                             "gc_mode": cfg.gc_mode.value, "realtime_priority": _prio_yaml(cfg.realtime_priority),
                             "cpu_dma_latency_us": _prio_yaml(cfg.cpu_dma_latency_us), "stale_timeout_s": 1.0}
        for i, mp in enumerate(bench_muscles(n, first), start=first):
            p[f"m{i}"] = mp
        for extra in cfg.extra_params:
            key, _, value = extra.partition(":=")
            p[key] = yaml.safe_load(value)
        doc[f"{namespace}/s{k}/muscles"] = {"ros__parameters": p}
        first += n
    return str(yaml.safe_dump(doc, sort_keys=False))


def run_group_bench(cfg: BenchConfig, sizes: Sequence[int], log: Any = sys.stderr, runs: int = 1,
                    all_inputs: bool = False, shards: int = 1) -> list[GroupFigures]:
    """``runs`` measurements per size, each with a fresh group process; ``all_inputs``: every send
    also carries external_force and insertion_displacement arrays (zeros), as a full controller.
    ``shards`` > 1: each size split over that many group processes (``muscle-ros launch --pin``,
    ``shards_yaml``), one client sending to and listening to all of them; a row per shard."""
    tmp = Path(tempfile.mkdtemp(prefix="muscle_group_bench_"))
    out: list[GroupFigures] = []
    with client_rt(cfg, log) as prio:
        for m in sizes:
            for run in range(1, runs + 1):
                if shards == 1:
                    proc = NodeProcess(cfg.domain_id, group_args(cfg, m), module="muscle_ros.group",
                                       log_path=tmp / f"group{m}_{run}.log")
                else:
                    launch = tmp / f"shards{m}_{run}.yaml"
                    launch.write_text(shards_yaml(cfg, m, shards))
                    proc = NodeProcess(cfg.domain_id, module="muscle_ros", extra_args=["launch", str(launch), "--pin"],
                                       log_path=tmp / f"shards{m}_{run}.log")
                try:
                    found = [Shard("/bench", m, proc.pid)] if shards == 1 else _shard_processes(proc.pid, m, shards)
                    # the group stops as soon as the window is over: the client's figures (a
                    # core's worth of Python at SCHED_FIFO) would otherwise compete with its last
                    # ticks, and the group's bag (``record``) would end with ticks it skipped then
                    figs = _measure(cfg, found, prio, run, all_inputs,
                                    stop_group=functools.partial(proc.stop, timeout=20))
                    out += figs
                finally:
                    proc.stop(timeout=20)
                print(format_group_table(figs, header=len(out) == len(figs)), file=log, flush=True)
    return out


def _shard_processes(launcher_pid: int, m: int, shards: int, timeout_s: float = 60.0) -> list[Shard]:
    """The launcher's group processes, by the namespace in their command line."""
    import subprocess

    end = time.monotonic() + timeout_s
    while True:
        kids = subprocess.run(["pgrep", "-P", str(launcher_pid)], capture_output=True, text=True).stdout.split()
        found: dict[int, int] = {}
        for pid in map(int, kids):
            try:
                cmd = Path(f"/proc/{pid}/cmdline").read_text().split("\0")
            except OSError:
                continue
            for k in range(shards):
                if f"__ns:=/bench/s{k}" in cmd:
                    found[k] = pid
        if len(found) == shards:
            sizes = shard_sizes(m, shards)
            return [Shard(f"/bench/s{k}", sizes[k], found[k]) for k in range(shards)]
        if time.monotonic() > end:
            raise RuntimeError(f"the launcher started {len(found)} of {shards} group processes")
        time.sleep(0.2)


def _client_cpu() -> float:
    ru = resource.getrusage(resource.RUSAGE_SELF)
    return ru.ru_utime + ru.ru_stime


def _measure(cfg: BenchConfig, shards: Sequence[Shard], client_prio: int, run: int = 1,
             all_inputs: bool = False, stop_group: Callable[[], object] | None = None) -> list[GroupFigures]:
    """The figures of one window; ``stop_group()`` once the window's last diagnostics are in,
    before the figures are computed."""
    from ..clients.group_probe import GroupProbe

    samplers = [AppliedInputSampler() for _ in shards]
    # a controller reads the state and the forces (the node sends an output only to a subscriber)
    states = [{r: StampSampler() for r in CONTROLLER_READS} for _ in shards]
    probes: list[Any] = []
    try:
        for k, (sh, sampler, st) in enumerate(zip(shards, samplers, states, strict=True)):
            probes.append(GroupProbe(cfg.domain_id, sh.base, listen=(), name=f"group_bench{k}",
                                     samplers={"applied_input": sampler, **st}))
        for probe in probes:
            probe.wait_connected(timeout=600.0)        # IDE coefficients may be derived at start-up
        time.sleep(2.0)
        for probe, sampler, st in zip(probes, samplers, states, strict=True):
            sampler.clear()
            for x in st.values():
                x.clear()
            probe.probe.clear()
        sent: list[list[tuple[float, int]]] = [[] for _ in shards]
        values = [np.full(sh.muscles, 0.5) for sh in shards]
        zeros = [np.zeros(sh.muscles) for sh in shards]

        def cpu_now() -> tuple[list[float], float, float]:
            return [process_cpu_seconds(sh.pid) for sh in shards], time.monotonic(), _client_cpu()

        cpu = [cpu_now()]

        def send(k: int) -> None:
            for j, probe in enumerate(probes):
                values[j][0] = k * 1e-7
                if all_inputs:
                    probe.publish("external_force", zeros[j])
                    probe.publish("insertion_displacement", zeros[j])
                sent[j].append((float(values[j][0]), probe.publish("activation", values[j])))

        def stop_receiving() -> None:
            for probe in probes:
                probe.stop_receiving()

        win = stream_window(cfg.duration_s, cfg.input_rate_hz, send, stop_receiving=stop_receiving,
                            after_s=1.2,             # the next diagnostics
                            at_last_send=lambda: cpu.append(cpu_now()))
        if stop_group is not None:
            stop_group()
        (cpu0, wall0, ccpu0), (cpu1, wall1, ccpu1) = cpu
        client = (ccpu1 - ccpu0) / (wall1 - wall0)
        return [_figures(cfg, sh, probe, sampler, sent[j], (cpu1[j] - cpu0[j]) / (wall1 - wall0), client,
                         win.t_start_ns, win.t_end_ns, client_prio, run, states[j])
                for j, (sh, probe, sampler) in enumerate(zip(shards, probes, samplers, strict=True))]
    finally:
        for probe in probes:
            probe.close()


def _figures(cfg: BenchConfig, sh: Shard, probe: Any, sampler: AppliedInputSampler, sent: list[tuple[float, int]],
             cpu_fraction: float, client_cpu: float, t_start: int, t_end: int, client_prio: int,
             run: int, state: dict[str, StampSampler] | None = None) -> GroupFigures:
    """One group's figures over the window [t_start, t_end] (ns, the client's clock)."""
    m = sh.muscles
    period = 1.0 / cfg.rate_hz
    kept = [r for r in sampler.rows if t_start <= r[0] <= t_end]
    recv = np.array([r[0] for r in kept], dtype=np.int64)          # ns: int64 (float64 would round them)
    stamps = np.array([r[1] for r in kept], dtype=np.int64)
    rows = np.array([r[2:] for r in kept], dtype=np.float64).reshape(-1, 2)     # activation, step
    uniq = np.unique(stamps)
    p_ns = 1e9 * period
    grid = round((uniq[-1] - uniq[0]) / p_ns) + 1 if uniq.size else 0
    seen = first_seen(rows[:, 0].tolist())
    lat = np.array([(recv[seen[v]] - t) / p_ns for v, t in sent if v in seen])
    after = np.array([(stamps[seen[v]] - t) / p_ns for v, t in sent if v in seen])
    steps = np.unique(rows[:, 1])
    published = int(steps[-1] - steps[0]) + 1 if steps.size else 0
    lag = (recv - stamps) / p_ns
    tenth = max(1, lag.size // 10)
    growth = float(np.median(lag[-tenth:]) - np.median(lag[:tenth])) if lag.size else float("nan")
    diags = [d for d in probe.statuses(f"{sh.base}/muscles: muscle group")]
    jit = np.array([float(d["period_jitter_p99_ms"]) for d in diags[1:]])
    stp = np.array([float(d["step_time_p99_us"]) for d in diags[1:]])
    last, first = (diags[-1], diags[0]) if diags else ({}, {})
    p50, p99 = _phases(diags[1:])
    state_ticks = -1
    for x in (state or {}).values():     # each output's stamps within applied_input's received span
        st = np.unique(np.array([r[1] for r in x.rows if t_start <= r[0] <= t_end], dtype=np.int64))
        n = int(((st >= uniq[0]) & (st <= uniq[-1])).sum()) if uniq.size else 0
        state_ticks = n if state_ticks < 0 else min(state_ticks, n)
    return GroupFigures(
        muscles=m, points=int(last.get("points", -1)), seconds=(t_end - t_start) / 1e9, grid_ticks=grid,
        received_ticks=int(uniq.size), published_percent=100.0 * uniq.size / grid if grid else 0.0,
        node_period_error_p99_ms_run=float(last.get("period_jitter_p99_ms_run", "nan")),
        node_period_error_p99_ms_worst_second=float(jit.max()) if jit.size else float("nan"),
        node_step_time_p99_us_worst_second=float(stp.max()) if stp.size else float("nan"),
        node_overruns=int(last.get("overruns", -1)) - int(first.get("overruns", 0)),
        node_skipped=int(last.get("skipped_ticks", -1)) - int(first.get("skipped_ticks", 0)),
        cpu_fraction=cpu_fraction, inputs_sent=len(sent), inputs_seen=int(lat.size),
        latency_p50_periods=percentile(lat, 50), latency_p99_periods=percentile(lat, 99),
        latency_max_periods=float(lat.max()) if lat.size else float("nan"),
        node_rt_priority=int(last.get("realtime_priority", -1)), client_rt_priority=client_prio,
        run=run, node_published=published, client_received=int(steps.size),
        client_cpu_fraction=client_cpu, receive_lag_p99_periods=percentile(lag, 99),
        receive_lag_growth_periods=growth, phase_p50_us=p50, phase_p99_us=p99,
        applied_after_p50_periods=percentile(after, 50), applied_after_p99_periods=percentile(after, 99),
        client_kept_up=bool(steps.size) and published == steps.size and sampler.undecodable == 0
        and growth < 2.0 and percentile(lag, 99) < KEPT_UP_LAG_PERIODS,
        shard="" if sh.base == "/bench" else sh.base, state_received_ticks=state_ticks,
        state_percent=100.0 * state_ticks / grid if grid and state_ticks >= 0 else float("nan"))


def _phases(diags: Sequence[dict[str, str]]) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """(median of the windows' p50, worst window's p99) per tick phase, from the group's statuses."""
    from ..ros.runtime.timing import PHASES

    if not diags or any(f"tick_{n}_us_p50" not in d for d in diags for n in PHASES):
        return (), ()
    return (tuple(statistics.median(float(d[f"tick_{n}_us_p50"]) for d in diags) for n in PHASES),
            tuple(max(float(d[f"tick_{n}_us_p99"]) for d in diags) for n in PHASES))


def format_group_table(figs: Sequence[GroupFigures], header: bool = True) -> str:
    head = ("| muscles | run | points | published (state and origin_force received) | "
            "node p99 period error (run / worst s) | step p99 worst | "
            "CPU (one core) | latency p50 / p99 / max (of it the tick: p50 / p99) | overruns / skipped | "
            "rt node/client | "
            "client: received / node published, CPU, lag p99 (growth), kept up | "
            "tick inputs / step / outputs p50 (p99) µs |\n"
            "|---|---|---|---|---|---|---|---|---|---|---|---|")
    rows = [f"| {f.muscles}{f' ({f.shard})' if f.shard else ''} | {f.run} | {f.points} | "
            f"{f.published_percent:.2f}% ({f.received_ticks}/{f.grid_ticks})"
            + (f", state {f.state_percent:.2f}%" if f.state_received_ticks >= 0 else "") + " | "
            f"{f.node_period_error_p99_ms_run:.3f} / {f.node_period_error_p99_ms_worst_second:.3f} ms | "
            f"{f.node_step_time_p99_us_worst_second:.0f} us | {100 * f.cpu_fraction:.0f}% | "
            f"{f.latency_p50_periods:.2f} / {f.latency_p99_periods:.2f} / {f.latency_max_periods:.2f} periods "
            f"({f.applied_after_p50_periods:.2f} / {f.applied_after_p99_periods:.2f}) | "
            f"{f.node_overruns} / {f.node_skipped} | {f.node_rt_priority}/{f.client_rt_priority} | "
            f"{f.client_received}/{f.node_published}, {100 * f.client_cpu_fraction:.0f}%, "
            f"{f.receive_lag_p99_periods:.2f} ({f.receive_lag_growth_periods:+.2f}) periods, "
            f"{'yes' if f.client_kept_up else 'NO'} | "
            + (" / ".join(f"{a:.0f} ({b:.0f})" for a, b in zip(f.phase_p50_us, f.phase_p99_us, strict=True)) or "-")
            + " |" for f in figs]
    return "\n".join(([head] if header else []) + rows)


_SPREAD: tuple[tuple[str, str, float], ...] = (
    ("published %", "published_percent", 1.0), ("node p99 period error ms", "node_period_error_p99_ms_run", 1.0),
    ("CPU %", "cpu_fraction", 100.0), ("latency p99 periods", "latency_p99_periods", 1.0),
    ("client CPU %", "client_cpu_fraction", 100.0))


def format_group_spread(figs: Sequence[GroupFigures]) -> str:
    """Per size: min / median / max over the runs of the main figures, and in how many runs the client kept up."""
    head = ("| muscles | runs | " + " | ".join(name for name, _, _ in _SPREAD) + " | client kept up |\n"
            + "|---" * (len(_SPREAD) + 3) + "|")
    rows = []
    for m, shard in dict.fromkeys((f.muscles, f.shard) for f in figs):
        fs = [f for f in figs if (f.muscles, f.shard) == (m, shard)]
        cells = []
        for _, key, scale in _SPREAD:
            v = [scale * float(getattr(f, key)) for f in fs]
            cells.append(f"{min(v):.2f} / {statistics.median(v):.2f} / {max(v):.2f}")
        label = f"{m} ({shard})" if shard else str(m)
        kept = sum(f.client_kept_up for f in fs)
        rows.append(f"| {label} | {len(fs)} | " + " | ".join(cells) + f" | {kept}/{len(fs)} |")
    return "\n".join([head, *rows])


def group_figures_json(figs: Sequence[GroupFigures]) -> str:
    return json.dumps([asdict(f) for f in figs], indent=2)
