"""``main()`` of the node processes: rclpy.init, spin until SIGINT/SIGTERM, an ordered stop.

rclpy's own signal handlers are off (see ``shutdown``): a signal ends the spin loop;
then the tick loop is joined, the bag closed, the node destroyed and only then the
context shut down, so no callback or tick ever runs against a dead context.  The
same for a plain node (configured and started here) and a managed one (left
unconfigured for its lifecycle manager; it may be in any state when the signal comes).
"""

from __future__ import annotations

import sys
from typing import Any, Callable, Sequence

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.signals import SignalHandlerOptions

from ...shutdown import SPIN_TIMEOUT_S, StopRequest
from ..errors import ContractError, ParameterError, RecordingUnavailable
from ..engine.param_hints import PARAMS_FILES, params_files

__all__ = ["EXIT_BAD_PARAM", "MANAGED_FLAG", "MAX_DOMAIN_ID", "domain_id_error", "managed_flag", "release_context",
           "run_node"]

EXIT_BAD_PARAM = 2
MANAGED_FLAG = "--managed"

NodeFactory = Callable[[Callable[[], None]], Any]      # on_loop_fail -> a node with start/stop


def run_node(plain: NodeFactory, managed: NodeFactory, args: Sequence[str] | None, label: str,
             stop: StopRequest | None = None) -> int:
    """Run one node until stopped; ``--managed`` (before ``--ros-args``) selects ``managed``.
    ``stop``: the handlers the entry point installed before its imports (muscle_ros.entry);
    a signal already seen there ends the run before the node is built.
    Returns the exit code: 0, 1 (the tick loop failed) or 2 (bad parameters or msgs_spec at start)."""
    argv = list(sys.argv if args is None else [label, *args])
    is_managed, argv = managed_flag(argv)
    stop = stop or StopRequest()    # first: a signal during start-up also means an ordered stop
    if stop():
        stop.restore()
        return 0
    bad_domain = domain_id_error()
    if bad_domain:
        stop.restore()
        print(f"muscle_ros {label}: {bad_domain}", file=sys.stderr)
        return EXIT_BAD_PARAM
    PARAMS_FILES.set(params_files(argv))      # for the nodes' params-file hints (param_hints)
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    node: Any = None
    executor: Any = None
    code = 0
    try:
        try:
            node = (managed if is_managed else plain)(stop.request)
        except (ParameterError, ContractError, RecordingUnavailable) as exc:
            print(f"muscle_ros {label}: {exc}", file=sys.stderr)
            return EXIT_BAD_PARAM
        executor = node.make_executor()
        executor.add_node(node)
        if not is_managed:
            node.start()
        try:
            while not stop() and executor.context.ok():
                executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        error = node.loop.error if node.configured else None
        if error is not None:
            print(f"muscle_ros {label}: loop failed: {error!r}", file=sys.stderr)
            code = 1
    finally:
        if node is not None:
            node.stop()
            node.destroy_node()
        if executor is not None:
            executor.shutdown(timeout_sec=1.0)
        rclpy.try_shutdown()
        release_context()
        stop.restore()
    return code


#: the largest ROS_DOMAIN_ID whose DDS ports exist (the RTPS well-known port formula of Fast DDS,
#: ROS 2's default RMW: 7400 + 250 * domain + offsets must stay below 65536)
MAX_DOMAIN_ID = 232


def domain_id_error(env: Any = None) -> str:
    """Why ROS_DOMAIN_ID is unusable ('' if it is fine).  Fast DDS refuses a domain id over 232
    and then ends the whole process with exit code 1 and a log line, so check it first."""
    import os

    value = (os.environ if env is None else env).get("ROS_DOMAIN_ID", "")
    if value.strip() == "":
        return ""
    try:
        domain = int(value)
    except ValueError:
        domain = -1
    if 0 <= domain <= MAX_DOMAIN_ID:
        return ""
    return f"ROS_DOMAIN_ID={value!r} is invalid: expected an integer 0..{MAX_DOMAIN_ID}"


def release_context(context: Any = None) -> None:
    """Finalise the rclpy context (default: the global one) before the interpreter exits.

    ``shutdown`` alone leaves the rmw context - its DDS participant and Fast DDS's graph
    listener thread - alive until the last handle is collected, which for a node's reference
    cycles is during interpreter finalisation or never; Fast DDS's static factory then deletes
    the participant at exit while that thread still runs, and the process aborts ("malloc_
    consolidate(): unaligned fastbin chunk detected", SIGABRT after a clean stop; core dumps
    show ~DomainParticipantFactory in exit handlers).  Collect the cycles, then destroy the
    context handle so rcl_context_fini runs now."""
    import gc

    gc.collect()
    (context or rclpy.get_default_context()).destroy()


def managed_flag(argv: list[str]) -> tuple[bool, list[str]]:
    """``--managed`` among the arguments before ``--ros-args``: (found, argv without it)."""
    end = argv.index("--ros-args") if "--ros-args" in argv else len(argv)
    head = argv[:end]
    return MANAGED_FLAG in head, [a for a in head if a != MANAGED_FLAG] + argv[end:]
