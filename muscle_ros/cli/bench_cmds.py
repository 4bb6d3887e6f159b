"""Benchmarks: ``bench`` (the model's step cost), ``bench-node`` (nodes over DDS), ``bench-ramp``,
``soak`` and ``bench-report`` (the figures README quotes) (thin: parse, call, exit code)."""

from __future__ import annotations

import argparse
import json
import os
import sys
from typing import Any

from ..bench.report import add_arguments

__all__ = ["register"]


def cmd_bench(ns: argparse.Namespace) -> int:
    from ..bench.model import run_benchmark

    result = run_benchmark(quick=ns.quick)
    if ns.json:
        print(json.dumps(result, indent=2))
        return 0
    print("Step cost (best of 5, GC paused), CPU µs per step:")
    print(f"  {'form':<9} {'n':>2} {'solver':<6} {'drive':<13} {'states':>6} {'µs/step':>8}"
          f" {'model-only muscles/core @1kHz':>30}")
    for r in result["step_costs"]:
        print(f"  {r['form']:<9} {r['n_points']:>2} {r['solver']:<6} {r['drive']:<13} {r['states']:>6}"
              f" {r['us_per_step']:>8.2f} {1000.0 / r['us_per_step']:>30.0f}")
    ivp = result["ivp"]
    ex = ivp["exact"]
    print(f"\n{ivp['form']}, scenario {ivp['scenario']} ({ivp['samples']} samples at {ivp['rate_hz']:g} Hz):")
    print(f"  exact stepper: {ex['seconds'] * 1e3:.2f} ms (+ {ex['setup_seconds'] * 1e3:.1f} ms discretisation),"
          f" max rel error {ex['max_rel_error']:.1e} against a 30-digit reference")
    for r in ivp["solve_ivp"]:
        print(f"  solve_ivp {r['method']:<6} rtol={r['rtol']:.0e}: {r['seconds']:8.3f} s = "
              f"{r['ratio_to_exact']:8.0f}x the exact stepper, max rel error {r['max_rel_error']:.1e}"
              f" ({r['nfev']} evaluations)")
    bt = ivp["batched"]
    print(f"  batched exact stepper, all {bt['forms']} forms at once: {bt['seconds_per_form'] * 1e3:.3f} ms per form"
          f" ({bt['seconds_per_form_with_setup'] * 1e3:.3f} ms with discretisation); solve_ivp per form is "
          + ", ".join(f"{r['method']} rtol={r['rtol']:.0e} {r['ratio_to_batched']:.0f}x" for r in ivp["solve_ivp"]))
    print("\nBatched stepping (forms cycling over the 54, DES/IDE alternating, every 3rd muscle displaced),"
          " µs per muscle-step, best / median / worst of the runs:")
    for r in result["batch"]:
        st = r["step"]
        line = (f"  {r['muscles']:>4} muscles ({r['shape_groups']} map shapes): step {st['best']:.3f} / "
                f"{st['median']:.3f} / {st['worst']:.3f}")
        for name, p in r.get("product_only", {}).items():
            line += f"; product only, {name} {p['best']:.3f}"
        print(line)
    oc = result["offline_compare"]
    print(f"\ncompare all ({oc['forms']} forms x DES/IDE = {oc['muscles']} muscles, "
          f"{oc['samples']} samples, one batch):"
          f" {oc['seconds']:.3f} s (set-up {oc['setup_seconds']:.3f} s, stepping {oc['simulate_seconds']:.3f} s)")
    hc = result["history"]
    print(f"offline vs online, {hc['muscles']} muscles through {hc['scenario']} ({hc['samples']} samples),"
          f" CPU µs per muscle-step, best of the runs: one step per tick (the node) {hc['step_per_tick_us']:.3f},"
          f" run with history {hc['run_history_us']:.3f}, simulate_many {hc['simulate_many_us']:.3f}")
    return 0


def _param_arg(text: str) -> str:
    """A ``name:=value`` node parameter (argparse type)."""
    name, sep, value = text.partition(":=")
    if not sep or not name or not value:
        raise argparse.ArgumentTypeError(f"{text!r}: NAME:=VALUE, e.g. input_delay:=0.0")
    return text


def _cmd_bench_node(ns: argparse.Namespace) -> int:
    from ..bench.nodes import BenchConfig, figures_json, format_figures, measure, run_bench
    from ..ros.engine.params import GcMode, LoopKind, RtAuto

    def prio(v: str) -> "int | RtAuto":
        return RtAuto.AUTO if v == "auto" else int(v)

    loops = [LoopKind(v) for v in ns.loop.split(",")]
    if ns.shards > 1 and (not ns.group or ns.shards > min(ns.group)):
        print(f"muscle-ros bench-node: --shards {ns.shards} needs --group sizes of at least {ns.shards} muscles "
              "(one or more muscles per process)", file=sys.stderr)
        return 2
    if ns.group:
        from ..bench.group import format_group_spread, format_group_table, group_figures_json, run_group_bench

        cfg = BenchConfig(duration_s=ns.duration, rate_hz=ns.rate, loop=loops[0], gc_mode=GcMode(ns.gc),
                          realtime_priority=prio(ns.rt_priority), client_rt_priority=prio(ns.client_rt_priority),
                          cpu_dma_latency_us=prio(ns.cpu_dma_latency), input_rate_hz=ns.input_rate,
                          extra_params=tuple(ns.param),
                          domain_id=ns.domain if ns.domain is not None
                          else int(os.environ.get("ROS_DOMAIN_ID", os.getpid() % 200 + 20)))
        gfigs = run_group_bench(cfg, ns.group, runs=ns.runs, all_inputs=ns.all_inputs, shards=ns.shards)
        print(format_group_table(gfigs), flush=True)
        if ns.runs > 1:
            print("\nspread over the runs, min / median / max:\n" + format_group_spread(gfigs), flush=True)
        if ns.json:
            with open(ns.json, "w") as fh:
                fh.write(group_figures_json(gfigs))
        return 0
    out: list[Any] = []
    for loop in loops:
        cfg = BenchConfig(nodes=ns.nodes, duration_s=ns.duration, rate_hz=ns.rate, loop=loop,
                          gc_mode=GcMode(ns.gc), realtime_priority=prio(ns.rt_priority),
                          client_rt_priority=prio(ns.client_rt_priority), cpu_dma_latency_us=prio(ns.cpu_dma_latency),
                          input_rate_hz=ns.input_rate, solver=ns.solver, listen=ns.listen,
                          client_per_node=ns.client_per_node,
                          domain_id=ns.domain if ns.domain is not None
                          else int(os.environ.get("ROS_DOMAIN_ID", os.getpid() % 200 + 20)))
        figs = measure(cfg, [(ns.attach, ns.attach)]) if ns.attach else run_bench(cfg)
        print(format_figures(figs), flush=True)
        out.extend(figs)
    if ns.json:
        with open(ns.json, "w") as fh:
            fh.write(figures_json(out))
    return 0


def _sizes_arg(v: str) -> tuple[int, ...]:
    try:
        sizes = tuple(int(x) for x in v.split(","))
    except ValueError:
        sizes = ()
    if not sizes or any(n < 1 for n in sizes):
        raise argparse.ArgumentTypeError(f"invalid group sizes {v!r} (allowed: comma-separated integers >= 1)")
    return sizes


def _runs_arg(v: str) -> int:
    try:
        n = int(v)
    except ValueError:
        n = 0
    if n < 1:
        raise argparse.ArgumentTypeError(f"invalid run count {v!r} (allowed: an integer >= 1)")
    return n


def _cmd_soak(ns: argparse.Namespace) -> int:
    from ..bench.soak import SoakConfig, format_soak, run_soak, write_json

    try:
        cfg = SoakConfig(duration_s=ns.duration, warmup_s=ns.warmup, sample_s=ns.sample, form=ns.form,
                         solver=ns.solver, rate_hz=ns.rate, input_rate_hz=ns.input_rate, record=not ns.no_record,
                         bag=ns.bag, record_max_duration_s=ns.max_duration, record_max_size_mb=ns.max_size_mb,
                         domain_id=ns.domain if ns.domain is not None
                         else int(os.environ.get("ROS_DOMAIN_ID", os.getpid() % 200 + 20)))
    except ValueError as exc:
        print(f"muscle-ros soak: {exc}", file=sys.stderr)
        return 2
    result = run_soak(cfg, progress=lambda s: print(s, flush=True))
    print(format_soak(result), flush=True)
    if ns.json:
        write_json(result, ns.json)
    return 0 if result.node_exit_code == 0 else 1


def _prio_arg(v: str) -> str:
    if v == "auto" or (v.isdigit() and 0 <= int(v) <= 99):
        return v
    raise argparse.ArgumentTypeError(f"invalid priority {v!r} (allowed: auto, 0 .. 99)")


def _latency_arg(v: str) -> str:
    if v == "auto" or v == "-1" or v.isdigit():
        return v
    raise argparse.ArgumentTypeError(f"invalid latency {v!r} (allowed: auto, -1, an integer >= 0 us)")


def _cmd_bench_ramp(ns: argparse.Namespace) -> int:
    from ..bench.ramp import RampConfig, format_result, result_dict, run_ramp

    results = []
    domain = ns.domain if ns.domain is not None else int(os.environ.get("ROS_DOMAIN_ID", "0"))
    for rate in ns.sender_rate:
        for stamped in ((False, True) if ns.both else (ns.stamped,)):
            for _ in range(ns.runs):
                cfg = RampConfig(sender_hz=rate, stamped=stamped, input_delay=ns.input_delay,
                                 dejitter=not ns.no_dejitter, rate_hz=ns.rate, form=ns.form, domain_id=domain)
                try:
                    r = run_ramp(cfg, ns.out)
                except (RuntimeError, TimeoutError) as exc:
                    print(f"muscle-ros bench-ramp: {exc}", file=sys.stderr)
                    return 1
                results.append(r)
                print(format_result(r), flush=True)
    if ns.json:
        with open(ns.json, "w") as fh:
            json.dump([result_dict(r) for r in results], fh, indent=2)
    return 0


def _cmd_bench_report(ns: argparse.Namespace) -> int:
    from ..bench.report import run_args

    return run_args(ns)


def register(sub: Any) -> None:
    p = sub.add_parser("bench", help="step cost per solver/model and exact stepper vs solve_ivp")
    p.add_argument("--json", action="store_true")
    p.add_argument("--quick", action="store_true", help="fewer steps, LSODA only (a smoke run)")
    p.set_defaults(func=cmd_bench)

    p = sub.add_parser("bench-node", help="measure node rate, jitter and latency over real DDS",
                       description="Start N muscle nodes (N>1 through `muscle-ros launch`), stream unique "
                                   "inputs, report published ticks, period error and input latency.")
    p.add_argument("--nodes", type=int, default=1)
    p.add_argument("--group", type=_sizes_arg, default=(), metavar="N[,N...]",
                   help="instead: one group node of N muscles per size (forms cycling over the 54, solvers and "
                        "drives mixed), e.g. --group 1,10,50,100,200,500; reports ticks published, node-side "
                        "period error, the group process's CPU (from /proc) and input latency")
    p.add_argument("--duration", type=float, default=30.0, help="measured seconds (after 1 s warm-up)")
    p.add_argument("--rate", type=float, default=1000.0)
    p.add_argument("--loop", default="thread", help="thread, timer, events or a comma list to compare")
    p.add_argument("--gc", default="freeze", choices=["freeze", "disable", "default"])
    p.add_argument("--rt-priority", default="auto", type=_prio_arg,
                   help="nodes' realtime_priority: auto (default: SCHED_FIFO 20 when permitted) or 0 (off) .. 99")
    p.add_argument("--client-rt-priority", default="auto", type=_prio_arg,
                   help="SCHED_FIFO priority of the measuring client: auto (10 below the nodes' when they "
                        "are real-time and this process may) or 0 (normal) .. 99")
    p.add_argument("--cpu-dma-latency", default="auto", metavar="US", type=_latency_arg,
                   help="nodes' cpu_dma_latency_us: auto (default: 0 while they run SCHED_FIFO), "
                        "-1 (leave the system alone) or >= 0 us")
    p.add_argument("--input-rate", type=float, default=100.0, help="input messages per second per node")
    p.add_argument("--solver", default="des", choices=["des", "ide"])
    p.add_argument("--listen", type=int, default=0,
                   help="client listens to the first K nodes only (0 = all); the rest are measured node-side")
    p.add_argument("--domain", type=int, default=None, help="ROS_DOMAIN_ID (default: env or from the pid)")
    p.add_argument("--param", action="append", default=[], type=_param_arg, metavar="NAME:=VALUE",
                   help="with --group: one more parameter of the group node (repeatable), e.g. input_delay:=0.0 "
                        "or surface_points_rate_hz:=100.0")
    p.add_argument("--client-per-node", action="store_true",
                   help="measure each node from its own client process (one controller per muscle)")
    p.add_argument("--attach", default="", metavar="FQN",
                   help="measure an already running node FQN (private topics) instead of starting nodes")
    p.add_argument("--runs", type=_runs_arg, default=1,
                   help="with --group: measurements per size, each with a fresh group (>= 3 for a spread)")
    p.add_argument("--shards", type=_runs_arg, default=1,
                   help="with --group: split each size over this many group processes (muscle-ros launch --pin, "
                        "one core each where allowed); one client drives them all, a row per process")
    p.add_argument("--all-inputs", action="store_true",
                   help="with --group: send external_force and insertion_displacement arrays with each activation")
    p.add_argument("--json", default="", help="also write the figures to this JSON file")
    p.set_defaults(func=_cmd_bench_node)

    p = sub.add_parser("soak", help="run one node for a long time and report its memory (RSS) slope",
                       description="Start one muscle node (recording by default), drive it with activation "
                                   "messages, sample its VmRSS and report the least-squares slope in MB/h "
                                   "after the warm-up.")
    p.add_argument("--duration", type=float, default=3600.0, help="seconds driven (default 3600)")
    p.add_argument("--warmup", type=float, default=60.0, help="seconds left out of the fit (default 60)")
    p.add_argument("--sample", type=float, default=5.0, help="seconds between RSS samples")
    p.add_argument("--form", default="M3_II_B2")
    p.add_argument("--solver", default="ide", choices=["des", "ide"])
    p.add_argument("--rate", type=float, default=1000.0, help="node rate_hz")
    p.add_argument("--input-rate", type=float, default=100.0, help="activation messages per second")
    p.add_argument("--no-record", action="store_true", help="run without recording (the reference)")
    p.add_argument("--bag", default="", help="bag directory to keep (default: a temporary one, deleted)")
    p.add_argument("--max-duration", type=float, default=None, metavar="S",
                   help="node parameter record_max_duration_s (default: the node's)")
    p.add_argument("--max-size-mb", type=float, default=None, metavar="MB",
                   help="node parameter record_max_size_mb (default: the node's)")
    p.add_argument("--domain", type=int, default=None, help="ROS_DOMAIN_ID (default: env or from the pid)")
    p.add_argument("--json", default="", help="also write the result (with every sample) to this JSON file")
    p.set_defaults(func=_cmd_soak)

    p = sub.add_parser("bench-ramp", help="stream the isokinetic ramp to a live node and compare with the ideal ramp")
    p.add_argument("--sender-rate", type=float, nargs="+", default=[1000.0], metavar="HZ",
                   help="controller rate(s) [Hz] (default 1000)")
    p.add_argument("--stamped", action="store_true", help="stream insertion_displacement_stamped (PointStamped)")
    p.add_argument("--both", action="store_true", help="run unstamped and stamped")
    p.add_argument("--input-delay", default="auto", help="the node's input_delay [s] or auto (0: immediate)")
    p.add_argument("--no-dejitter", action="store_true", help="node parameter dejitter:=false")
    p.add_argument("--rate", type=float, default=1000.0, help="node rate [Hz]")
    p.add_argument("--form", default="M1_I_A1")
    p.add_argument("--runs", type=int, default=1)
    p.add_argument("--domain", type=int, default=None, help="ROS domain id (default ROS_DOMAIN_ID or 0)")
    p.add_argument("--out", default=None, help="directory for the bags (default a temporary one)")
    p.add_argument("--json", default=None, metavar="FILE", help="write the results as JSON")
    p.set_defaults(func=_cmd_bench_ramp)
    p = sub.add_parser("bench-report", help="measure the figures README quotes (bench-node, groups, bench-ramp; "
                       ">= 3 runs) into docs/benchmarks.json and .md")
    add_arguments(p)
    p.set_defaults(func=_cmd_bench_report)
