"""``muscle-ros bench-node``: measure muscle nodes over real DDS.

Starts N node processes (one directly, several through ``muscle-ros launch``),
streams activation values that are unique per message to each, and listens to
``applied_input`` and, as a controller reads the force, to ``contractile_force``
(``CONTROLLER_READS``; a node sends an output only to a subscriber).  Per node it reports:

- published: distinct tick stamps received / grid ticks between the first
  and the last (skipped ticks and lost messages both count as missing);
- period error p99: |Δ receive time − P| at the client, and the node's own
  per-second p99 of |Δ tick start − P| from /diagnostics (worst second);
- latency: from sending an input to receiving the first applied_input that
  used it (and to that tick's stamp), in periods.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ..ros.engine.params import AUTO_RT_PRIORITY, GcMode, LoopKind, RtAuto
from ..clients.process import NodeProcess
from ..clients.rt import fifo
from .window import first_seen, percentile, stream_window

__all__ = ["CONTROLLER_READS", "BenchConfig", "NodeFigures", "run_bench", "measure", "format_figures",
           "figures_json"]

#: what the client takes besides applied_input, as a controller would (the force at the insertion);
#: a node does not send its other outputs (origin_force, surface_points, lengths) to nobody
CONTROLLER_READS = ("contractile_force",)

_FORMS = ("M1_I_A1", "M2_II_B2", "M3_I_C3", "M1_II_A1")


@dataclass(frozen=True)
class BenchConfig:
    nodes: int = 1
    duration_s: float = 30.0
    rate_hz: float = 1000.0
    loop: LoopKind = LoopKind.THREAD
    gc_mode: GcMode = GcMode.FREEZE
    realtime_priority: int | RtAuto = RtAuto.AUTO     # of the nodes' loop threads
    # SCHED_FIFO priority of the measuring client (all its threads); auto: 10 below the nodes'
    # when they run real-time and this process may, else normal scheduling
    client_rt_priority: int | RtAuto = RtAuto.AUTO
    cpu_dma_latency_us: int | RtAuto = RtAuto.AUTO   # the nodes' parameter (-1 = leave the system alone)
    input_rate_hz: float = 100.0
    solver: str = "des"
    domain_id: int = 0
    listen: int = 0          # listen to applied_input of the first `listen` nodes (0 = all); others: node-side
    client_per_node: bool = False   # one measuring client process per node
    extra_params: tuple[str, ...] = ()   # more node parameters, each "name:=value" (bench-node --group --param)


@dataclass(frozen=True)
class NodeFigures:
    node: str
    loop: str
    gc_mode: str
    seconds: float
    grid_ticks: int
    received_ticks: int
    published_percent: float
    client_period_error_p99_ms: float
    client_period_error_max_ms: float
    node_period_error_p99_ms_worst_second: float
    node_period_error_p99_ms_median_second: float
    node_period_error_p99_ms_run: float
    node_step_time_p99_us_worst_second: float
    node_overruns: int
    node_skipped: int
    inputs_sent: int
    inputs_seen: int
    latency_p50_periods: float
    latency_p99_periods: float
    latency_max_periods: float
    latency_to_stamp_p99_periods: float
    node_rt_priority: int = -1          # SCHED_FIFO priority the node's loop got (0 = normal; -1 unknown)
    client_rt_priority: int = 0         # the measuring client's (0 = normal scheduling)


def _params_file(cfg: BenchConfig, path: Path) -> list[tuple[str, str]]:
    """A launch params file of cfg.nodes muscles under /bench (private topics); returns (fqn, base)."""
    lines = ["/**:", "  ros__parameters:", f"    rate_hz: {cfg.rate_hz}", f"    loop: {cfg.loop.value}",
             f"    gc_mode: {cfg.gc_mode.value}", f"    realtime_priority: {_prio_yaml(cfg.realtime_priority)}",
             f"    cpu_dma_latency_us: {_prio_yaml(cfg.cpu_dma_latency_us)}",
             "    topic_scope: private", "    stale_timeout_s: 1.0"]
    out = []
    for i in range(cfg.nodes):
        name = f"m{i}"
        lines += [f"/bench/{name}:", "  ros__parameters:", f"    form: {_FORMS[i % len(_FORMS)]}",
                  f"    solver: {cfg.solver}"]
        out.append((f"/bench/{name}", f"/bench/{name}"))
    path.write_text("\n".join(lines) + "\n")
    return out


def _prio_yaml(p: int | RtAuto) -> str:
    return p.value if isinstance(p, RtAuto) else str(p)


def client_priority(cfg: BenchConfig) -> int:
    """The measuring client's SCHED_FIFO priority (0 = normal scheduling)."""
    if isinstance(cfg.client_rt_priority, int):
        return cfg.client_rt_priority
    node = AUTO_RT_PRIORITY if isinstance(cfg.realtime_priority, RtAuto) else cfg.realtime_priority
    return max(1, node - 10) if node > 0 else 0


@contextmanager
def client_rt(cfg: BenchConfig, log: Any = sys.stderr) -> Iterator[int]:
    """The calling (client) thread on SCHED_FIFO inside the block, before its DDS threads exist,
    so they and the executor thread inherit it; yields the priority got (0 = normal).  The
    caller's scheduling comes back afterwards: a test process that ran a bench in-process must
    not go on at SCHED_FIFO (its threads would starve the nodes of later tests)."""
    prio = client_priority(cfg)
    with fifo(prio) as lifted:
        if prio > 0 and not lifted:
            print(f"bench client: SCHED_FIFO {prio} not permitted; measuring at normal priority", file=log)
        yield prio if lifted else 0


def run_bench(cfg: BenchConfig, log: Any = sys.stderr) -> list[NodeFigures]:
    tmp = Path(tempfile.mkdtemp(prefix="muscle_bench_"))
    nodes = _params_file(cfg, tmp / "bench.yaml")
    if cfg.nodes == 1:
        proc = NodeProcess(cfg.domain_id, ["-r", "__node:=m0", "-r", "__ns:=/bench", "--params-file",
                                           str(tmp / "bench.yaml")], log_path=tmp / "nodes.log")
    else:
        proc = NodeProcess(cfg.domain_id, module="muscle_ros", extra_args=["launch", str(tmp / "bench.yaml")],
                           log_path=tmp / "nodes.log")
    try:
        if cfg.client_per_node and len(nodes) > 1:
            return _measure_in_children(cfg, nodes, tmp, proc.env)
        return measure(cfg, nodes)
    finally:
        proc.stop(timeout=15)


def _measure_in_children(cfg: BenchConfig, nodes: Sequence[tuple[str, str]], tmp: Path,
                         env: dict[str, str]) -> list[NodeFigures]:
    """One client process per node (as one controller per muscle would be): a single Python
    client receiving every node's 1 kHz stream saturates one core by itself."""
    kids = []
    for i, (fqn, _base) in enumerate(nodes):
        out = tmp / f"client{i}.json"
        argv = [sys.executable, "-m", "muscle_ros", "bench-node", "--attach", fqn, "--duration", str(cfg.duration_s),
                "--rate", str(cfg.rate_hz), "--input-rate", str(cfg.input_rate_hz), "--domain", str(cfg.domain_id),
                "--loop", cfg.loop.value, "--gc", cfg.gc_mode.value, "--json", str(out),
                "--rt-priority", _prio_yaml(cfg.realtime_priority),
                "--client-rt-priority", _prio_yaml(cfg.client_rt_priority)]
        kids.append((out, subprocess.Popen(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)))
    figs: list[NodeFigures] = []
    for out, kid in kids:
        try:
            kid.wait(timeout=cfg.duration_s + 90)
        except subprocess.TimeoutExpired:
            kid.kill()
            kid.wait()
        if kid.returncode == 0 and out.is_file():
            figs.extend(NodeFigures(**d) for d in json.loads(out.read_text()))
    return figs


def measure(cfg: BenchConfig, nodes: Sequence[tuple[str, str]]) -> list[NodeFigures]:
    """Stream unique activations to already running ``nodes`` (fqn, topic base) and analyse."""
    from ..clients.probe import Probe

    n_listen = cfg.listen or len(nodes)
    with client_rt(cfg) as prio:
        probe = Probe(cfg.domain_id, bases=[b for _, b in nodes], listen=("applied_input", *CONTROLLER_READS),
                      name="muscle_bench",
                      listen_bases=[b for _, b in nodes[:n_listen]], fast_receive=True)
        try:
            figs = _measure(cfg, nodes, probe, n_listen, prio)
            return [replace(f, client_rt_priority=prio, node_rt_priority=_node_prio(probe, f.node)) for f in figs]
        finally:
            probe.close()


def _measure(cfg: BenchConfig, nodes: Sequence[tuple[str, str]], probe: Any, n_listen: int,
             client_prio: int) -> list[NodeFigures]:
    period = 1.0 / cfg.rate_hz
    sent: dict[str, list[tuple[float, int]]] = {fqn: [] for fqn, _ in nodes}
    probe.wait_connected(timeout=30.0)
    # warm-up: N nodes starting on few cores keep them saturated for a while (imports, DDS
    # discovery); measure the steady state, after any backlog in the client has drained
    time.sleep(1.0 + 1.0 * min(len(nodes) - 1, 3))
    probe.clear()

    def send(k: int) -> None:
        for fqn, base in nodes:
            value = k * 1e-7
            sent[fqn].append((value, probe.publish(f"{base}/activation", value)))

    win = stream_window(cfg.duration_s, cfg.input_rate_hz, send, stop_receiving=probe.stop_receiving)
    t_start, t_end = win.t_start_ns, win.t_end_ns
    results = []
    for i, (fqn, base) in enumerate(nodes):
        if i >= n_listen:
            results.append(_node_side(cfg, fqn, probe, t_start, t_end, len(sent[fqn])))
            continue
        rows = probe.messages(f"{base}/applied_input", since_ns=t_start, until_ns=t_end)
        recv = np.array([r for r, _ in rows], dtype=np.int64)
        stamps = np.array([m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec for _, m in rows],
                          dtype=np.int64)
        acts = [m.position[1] for _, m in rows]
        order = np.argsort(stamps, kind="stable")
        stamps_s, recv_s = stamps[order], recv[order]
        uniq = np.unique(stamps_s)
        p_ns = 1e9 * period
        grid = int(round((uniq[-1] - uniq[0]) / p_ns)) + 1 if uniq.size else 0
        d_recv = np.abs(np.diff(recv_s) - p_ns) / 1e6
        seen = first_seen(acts)
        lat, lat_stamp = [], []
        for value, t_send in sent[fqn]:
            if value in seen:
                i = seen[value]
                lat.append((int(recv[i]) - t_send) / p_ns)
                lat_stamp.append((int(stamps[i]) - t_send) / p_ns)
        lat_a, lat_s = np.array(lat), np.array(lat_stamp)
        diags = [d for d in probe.diagnostics(fqn)]
        jit = np.array([float(d["period_jitter_p99_ms"]) for d in diags[1:]]) if len(diags) > 1 else np.array([])
        stp = np.array([float(d["step_time_p99_us"]) for d in diags[1:]]) if len(diags) > 1 else np.array([])
        over = int(diags[-1]["overruns"]) - int(diags[0]["overruns"]) if len(diags) > 1 else -1
        skip = int(diags[-1]["skipped_ticks"]) - int(diags[0]["skipped_ticks"]) if len(diags) > 1 else -1
        results.append(NodeFigures(
            node=fqn, loop=cfg.loop.value, gc_mode=cfg.gc_mode.value, seconds=(t_end - t_start) / 1e9,
            grid_ticks=grid, received_ticks=int(uniq.size),
            published_percent=100.0 * uniq.size / grid if grid else 0.0,
            client_period_error_p99_ms=percentile(d_recv, 99),
            client_period_error_max_ms=float(d_recv.max()) if d_recv.size else float("nan"),
            node_period_error_p99_ms_worst_second=float(jit.max()) if jit.size else float("nan"),
            node_period_error_p99_ms_median_second=float(np.median(jit)) if jit.size else float("nan"),
            node_period_error_p99_ms_run=float(diags[-1]["period_jitter_p99_ms_run"]) if diags else float("nan"),
            node_step_time_p99_us_worst_second=float(stp.max()) if stp.size else float("nan"),
            node_overruns=over, node_skipped=skip,
            inputs_sent=len(sent[fqn]), inputs_seen=int(lat_a.size),
            latency_p50_periods=percentile(lat_a, 50), latency_p99_periods=percentile(lat_a, 99),
            latency_max_periods=float(lat_a.max()) if lat_a.size else float("nan"),
            latency_to_stamp_p99_periods=percentile(lat_s, 99)))
    return results


def _node_prio(probe: Any, node: str) -> int:
    diags = probe.diagnostics(node.split(" ")[0])
    try:
        return int(diags[-1]["realtime_priority"]) if diags else -1
    except (KeyError, ValueError):
        return -1


def _node_side(cfg: BenchConfig, fqn: str, probe: Any, t_start: int, t_end: int, n_sent: int) -> NodeFigures:
    """Figures of a node the client does not listen to: from its /diagnostics only."""
    rows = [(t, st) for t, arr in probe.messages("/diagnostics", since_ns=t_start) for st in arr.status
            if st.name == f"{fqn}: muscle"]
    nan = float("nan")
    if len(rows) < 2:
        return NodeFigures(fqn, cfg.loop.value, cfg.gc_mode.value, (t_end - t_start) / 1e9, 0, 0, 0.0,
                           nan, nan, nan, nan, nan, nan, -1, -1, n_sent, 0, nan, nan, nan, nan)
    d = [{kv.key: kv.value for kv in st.values} for _t, st in rows]
    secs = (rows[-1][0] - rows[0][0]) / 1e9           # receive times of the first and last status
    ticks = int(d[-1]["ticks"]) - int(d[0]["ticks"])
    grid = int(round(secs * cfg.rate_hz))
    jit = np.array([float(x["period_jitter_p99_ms"]) for x in d[1:]])
    stp = np.array([float(x["step_time_p99_us"]) for x in d[1:]])
    return NodeFigures(
        node=fqn + " (node-side)", loop=cfg.loop.value, gc_mode=cfg.gc_mode.value, seconds=secs,
        grid_ticks=grid, received_ticks=ticks, published_percent=100.0 * ticks / grid if grid else 0.0,
        client_period_error_p99_ms=nan, client_period_error_max_ms=nan,
        node_period_error_p99_ms_worst_second=float(jit.max()),
        node_period_error_p99_ms_median_second=float(np.median(jit)),
        node_period_error_p99_ms_run=float(d[-1]["period_jitter_p99_ms_run"]),
        node_step_time_p99_us_worst_second=float(stp.max()),
        node_overruns=int(d[-1]["overruns"]) - int(d[0]["overruns"]),
        node_skipped=int(d[-1]["skipped_ticks"]) - int(d[0]["skipped_ticks"]),
        inputs_sent=n_sent, inputs_seen=0, latency_p50_periods=nan, latency_p99_periods=nan,
        latency_max_periods=nan, latency_to_stamp_p99_periods=nan)


def format_figures(figs: Sequence[NodeFigures]) -> str:
    lines = []
    for f in figs:
        lines.append(
            f"{f.node} [{f.loop}, gc {f.gc_mode}, node rt {f.node_rt_priority}, client rt {f.client_rt_priority}] "
            f"{f.seconds:.1f} s: published {f.published_percent:.2f}% "
            f"({f.received_ticks}/{f.grid_ticks}); period error p99 client {f.client_period_error_p99_ms:.3f} ms "
            f"(max {f.client_period_error_max_ms:.2f}), node whole-run p99 {f.node_period_error_p99_ms_run:.3f} ms, "
            f"worst-second p99 {f.node_period_error_p99_ms_worst_second:.3f} ms "
            f"(median second {f.node_period_error_p99_ms_median_second:.3f}); step p99 worst "
            f"{f.node_step_time_p99_us_worst_second:.0f} us; overruns {f.node_overruns}, skipped {f.node_skipped}; "
            f"latency p50 {f.latency_p50_periods:.2f} / p99 {f.latency_p99_periods:.2f} / max "
            f"{f.latency_max_periods:.2f} periods ({f.inputs_seen}/{f.inputs_sent} inputs seen)")
    return "\n".join(lines)


def figures_json(figs: Sequence[NodeFigures]) -> str:
    return json.dumps([asdict(f) for f in figs], indent=2)
