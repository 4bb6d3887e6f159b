"""The nodes' process entry points: ``muscle_node`` / ``muscle_group`` (``ros2 run``) and
``python -m muscle_ros.node`` / ``python -m muscle_ros.group``.

The SIGINT/SIGTERM handlers go in before the heavy imports (rclpy, numpy, scipy, the model
layers: about a second, several under load).  A signal that arrives while Python is still
importing is then an ordered stop like any other (exit 0, no traceback) instead of a
KeyboardInterrupt raised out of the middle of an import.  This module imports nothing
heavy itself.

SIGUSR1 makes a node print every thread's Python stack to stderr (``faulthandler``), also
while a thread is stuck in C (rclpy, DDS): ``kill -USR1 <pid>`` on a node that hangs says
where.  ``clients.process.NodeProcess`` asks for it before it kills a node that ignored SIGINT.
"""

from __future__ import annotations

import faulthandler
import signal
import sys
from collections.abc import Sequence

from .shutdown import StopRequest

__all__ = ["node", "group"]


def _stacks_on_sigusr1() -> None:
    faulthandler.register(signal.SIGUSR1, all_threads=True, chain=False)


def node(args: Sequence[str] | None = None) -> int:
    """One muscle node (``--managed``: lifecycle) until SIGINT/SIGTERM; the exit code."""
    stop = StopRequest()
    _stacks_on_sigusr1()
    from .ros.nodes.single_node import main

    return main(sys.argv[1:] if args is None else args, stop)


def group(args: Sequence[str] | None = None) -> int:
    """One muscle group node (``--managed``: lifecycle) until SIGINT/SIGTERM; the exit code."""
    stop = StopRequest()
    _stacks_on_sigusr1()
    from .ros.nodes.group_node import main

    return main(sys.argv[1:] if args is None else args, stop)
