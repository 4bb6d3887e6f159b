"""The ``muscle-ros`` command: a thin layer of typed functions returning exit codes.

Each command module registers its sub-commands with ``register(subparsers)``
and sets ``func`` (a callable taking the parsed namespace, returning int).
"""

from __future__ import annotations

import argparse
import sys
from typing import Callable, Sequence

__all__ = ["main", "build_parser"]

# Command modules, in help order.  Each has register(subparsers) -> None.
_MODULES = ("model_cmds", "analysis_cmds", "fit_cmds", "ros_cmds", "bag_cmds", "tools_cmds")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="muscle-ros",
        description="Multi-part fusiform muscle models (DES/IDE) as ROS 2 nodes, with MCAP recording.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    import importlib

    for name in _MODULES:
        importlib.import_module(f"{__name__}.{name}").register(sub)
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
