"""The ``muscle-ros`` command: a thin layer of typed functions returning exit codes.

One command module per kind of task (``TASKS``: the model, the study and calibration, nodes,
bags, demos, benchmarks); each registers its sub-commands with ``register(subparsers)`` and
sets ``func`` (a callable taking the parsed namespace, returning int).  The modules import
their heavy dependencies (rclpy, matplotlib) inside the commands.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any, Callable, Sequence

from . import analysis_cmds, bag_cmds, bench_cmds, demo_cmds, fit_cmds, model_cmds, nodes_cmds

__all__ = ["TASKS", "main", "build_parser"]

# The command modules by kind of task, in help order; each has register(subparsers) -> None.
TASKS: tuple[tuple[str, Any], ...] = (
    ("the model", model_cmds), ("the study and calibration", analysis_cmds), ("", fit_cmds),
    ("nodes", nodes_cmds), ("bags", bag_cmds), ("demos", demo_cmds), ("benchmarks", bench_cmds))


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="muscle-ros", formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Multi-part fusiform muscle models (DES/IDE) as ROS 2 nodes, with MCAP recording.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    groups: list[tuple[str, list[str]]] = []
    for title, module in TASKS:
        before = set(sub.choices)
        module.register(sub)
        names = [n for n in sub.choices if n not in before]
        if title or not groups:
            groups.append((title, names))
        else:
            groups[-1][1].extend(names)
    parser.epilog = "commands by task:\n" + "\n".join(f"  {t + ':':<28}{', '.join(n)}" for t, n in groups)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    # ROS-style arguments (--ros-args ...) are passed through untouched to the
    # node command; argparse must not see them.
    args_in = list(sys.argv[1:] if argv is None else argv)
    ros_args: list[str] = []
    if "--ros-args" in args_in:
        i = args_in.index("--ros-args")
        args_in, ros_args = args_in[:i], args_in[i:]
    parser = build_parser()
    ns = parser.parse_args(args_in)
    ns.ros_args = ros_args
    func: Callable[[argparse.Namespace], int] = ns.func
    try:
        return int(func(ns))
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:       # e.g. piped into head
        sys.stderr.close()
        return 0


if __name__ == "__main__":
    sys.exit(main())
