"""Sub-commands ``node``, ``launch`` and ``bench-node`` (thin: parse, call, exit code)."""

from __future__ import annotations

import argparse
import os
import shlex
import sys
from typing import Any

__all__ = ["register"]


def _cmd_node(ns: argparse.Namespace) -> int:
    from ..entry import node as main      # the signal handlers before the heavy imports

    return main((["--managed"] if ns.managed else []) + list(ns.ros_args))


def _cmd_group(ns: argparse.Namespace) -> int:
    from ..entry import group as main

    return main((["--managed"] if ns.managed else []) + list(ns.ros_args))


def _cmd_launch(ns: argparse.Namespace) -> int:
    from ..ros.errors import LaunchError
    from ..ros.launcher import plan_launch, run_plan

    try:
        plan = plan_launch(ns.params_file, ros_args=tuple(ns.ros_args[1:]) if ns.ros_args else (),
                           one_process=ns.one_process)
    except LaunchError as exc:
        print(f"muscle-ros launch: {exc}", file=sys.stderr)
        return 2
    if ns.dry_run:
        for node in plan.nodes:
            print(shlex.join(node.argv()))
        return 0
    return run_plan(plan, grace_s=ns.grace)


def _cmd_bench(ns: argparse.Namespace) -> int:
    from ..bench.nodes import BenchConfig, figures_json, format_figures, measure, run_bench
    from ..ros.params import GcMode, LoopKind, RtAuto

    def prio(v: str) -> "int | RtAuto":
        return RtAuto.AUTO if v == "auto" else int(v)

    loops = [LoopKind(v) for v in ns.loop.split(",")]
    if ns.group:
        from ..bench.group import format_group_spread, format_group_table, group_figures_json, run_group_bench

        cfg = BenchConfig(duration_s=ns.duration, rate_hz=ns.rate, loop=loops[0], gc_mode=GcMode(ns.gc),
                          realtime_priority=prio(ns.rt_priority), client_rt_priority=prio(ns.client_rt_priority),
                          cpu_dma_latency_us=prio(ns.cpu_dma_latency), input_rate_hz=ns.input_rate,
                          domain_id=ns.domain if ns.domain is not None
                          else int(os.environ.get("ROS_DOMAIN_ID", os.getpid() % 200 + 20)))
        gfigs = run_group_bench(cfg, ns.group, runs=ns.runs, all_inputs=ns.all_inputs)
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


def register(sub: Any) -> None:
    for name, func, default_node, help_text, description in (
            ("node", _cmd_node, "/muscle", "run one real-time muscle node (ROS 2); parameters via --ros-args",
             "Run one muscle node. All ROS arguments go after --ros-args, e.g. muscle-ros node --ros-args "
             "-p form:=M2_I_B1 -r __node:=biceps --params-file config/arm_muscles.yaml"),
            ("group", _cmd_group, "/muscles", "run a muscle group node (many muscles, one process, one loop; ROS 2)",
             "Run N muscles in one real-time process, stepped as one batch. muscle-ros group --ros-args "
             "--params-file config/arm_group.yaml (parameters: muscles, group defaults, <muscle>.<key>)")):
        p = sub.add_parser(name, help=help_text, description=description)
        p.add_argument("--managed", action="store_true",
                       help="a lifecycle (managed) node: it waits unconfigured for configure/activate on "
                            f"<node>/change_state (e.g. `ros2 lifecycle set {default_node} configure`)")
        p.set_defaults(func=func)

    p = sub.add_parser("launch", help="start one muscle node process per section of a ROS 2 params file",
                       description="Start one node per section of PARAMS_FILE; logs are prefixed with the "
                                   "muscle name; Ctrl-C stops all; exits 1 (naming it) if a node dies.")
    p.add_argument("params_file", help="ROS 2 params file, e.g. config/arm_muscles.yaml")
    p.add_argument("--dry-run", action="store_true", help="print the node command lines and exit")
    p.add_argument("--one-process", action="store_true",
                   help="run every section as one muscle of a single group node <namespace>/muscles "
                        "(each muscle keeps its topics under <namespace>/<muscle>/)")
    p.add_argument("--grace", type=float, default=5.0, help="seconds to wait for nodes after SIGINT")
    p.set_defaults(func=_cmd_launch)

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
    p.add_argument("--client-per-node", action="store_true",
                   help="measure each node from its own client process (one controller per muscle)")
    p.add_argument("--attach", default="", metavar="FQN",
                   help="measure an already running node FQN (private topics) instead of starting nodes")
    p.add_argument("--runs", type=_runs_arg, default=1,
                   help="with --group: measurements per size, each with a fresh group (>= 3 for a spread)")
    p.add_argument("--all-inputs", action="store_true",
                   help="with --group: send external_force and insertion_displacement arrays with each activation")
    p.add_argument("--json", default="", help="also write the figures to this JSON file")
    p.set_defaults(func=_cmd_bench)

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
