"""Running nodes: ``node``, ``group`` and ``launch`` (thin: parse, call, exit code)."""

from __future__ import annotations

import argparse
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
                           one_process=ns.one_process, pin=ns.pin)
    except LaunchError as exc:
        print(f"muscle-ros launch: {exc}", file=sys.stderr)
        return 2
    if ns.dry_run:
        for node in plan.nodes:
            print(shlex.join(node.argv()))
        return 0
    return run_plan(plan, grace_s=ns.grace)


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

    p = sub.add_parser("launch", help="start one node process per section of a ROS 2 params file",
                       description="Start one node per section of PARAMS_FILE (a muscle node, or a group node "
                                   "for a section with a 'muscles' list: a body over several processes); logs "
                                   "are prefixed with the node name; Ctrl-C stops all; exits 1 (naming it) if a "
                                   "node dies.")
    p.add_argument("params_file", help="ROS 2 params file, e.g. config/arm_muscles.yaml")
    p.add_argument("--dry-run", action="store_true", help="print the node command lines and exit")
    p.add_argument("--one-process", action="store_true",
                   help="run every section as one muscle of a single group node <namespace>/muscles "
                        "(each muscle keeps its topics under <namespace>/<muscle>/)")
    p.add_argument("--pin", action="store_true",
                   help="run node k on CPU k (mod the CPUs allowed), one core per process where the OS "
                        "allows it; the launcher says where each runs")
    p.add_argument("--grace", type=float, default=5.0, help="seconds to wait for nodes after SIGINT")
    p.set_defaults(func=_cmd_launch)
