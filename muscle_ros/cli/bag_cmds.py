"""Bag sub-commands: ``record``, ``replay``, ``recover`` (and ``demo``)."""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from typing import Any

from ..shutdown import StopRequest

__all__ = ["register"]


def _domain_note() -> str:
    return f"ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID', '0')}"


def _domain_refused() -> bool:
    """An unusable ROS_DOMAIN_ID, said on stderr (Fast DDS would end the process with exit code 1)."""
    from ..ros.runtime.runner import domain_id_error

    error = domain_id_error()
    if error:
        print(f"muscle-ros: {error}", file=sys.stderr)
    return bool(error)


def _init_ros(ns: argparse.Namespace, node_name: str) -> tuple[Any, Any, Any]:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    if _domain_refused():
        raise SystemExit(2)
    rclpy.init(args=["muscle-ros", *getattr(ns, "ros_args", [])], signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(node_name)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    return rclpy, node, executor


def _close_ros(node: Any) -> None:
    """Destroy the node, shut rclpy down and finalise its context (ros.runner.release_context)."""
    import rclpy

    from ..ros.runtime.runner import release_context

    node.destroy_node()
    rclpy.try_shutdown()
    release_context()


def _cmd_record(ns: argparse.Namespace) -> int:
    from ..recording import BagWriter, RecordingError

    stop = StopRequest()
    try:
        writer = BagWriter(ns.output, compression=ns.compression)
    except RecordingError as exc:
        print(f"muscle-ros record: {exc}", file=sys.stderr)
        return 2
    rclpy, node, executor = _init_ros(ns, "muscle_ros_recorder")
    from ..ros.bag.record_meta import ParameterFetch
    from ..ros.bag.recorder import TopicRecorder

    code = 0
    fetch = None
    try:
        fetch = ParameterFetch(node, writer, log=lambda s: print(s, flush=True),
                               wanted=[node.resolve_topic_name(t) for t in ns.topics if t])
        rec = TopicRecorder(node, writer, ns.topics, on_topic=fetch.offer)
        print(f"recording {len(ns.topics)} topic(s) to {ns.output} ({_domain_note()}); Ctrl-C to stop", flush=True)
        t_end = time.monotonic() + ns.duration if ns.duration else None
        while not stop() and (t_end is None or time.monotonic() < t_end):
            executor.spin_once(timeout_sec=0.05)
            if rec.error is not None:
                print(f"muscle-ros record: {rec.error}", file=sys.stderr)
                code = 1
                break
        st = rec.stats()
    finally:
        # The bag first: no callback runs once we stop spinning, and tearing DDS down can take
        # seconds under load (a second signal or a kill then would leave no metadata.yaml).
        try:
            writer.close()
        except RecordingError as exc:
            print(f"muscle-ros record: {exc}", file=sys.stderr)
            code = 1
        _close_ros(node)
    for t, n in st.received.items():
        print(f"  {t} [{st.topics[t]}]: {n} messages")
    for t in st.waiting_for:
        print(f"  {t}: never appeared in the graph (nothing recorded)")
    if fetch is not None:
        print(_compare_note(fetch, st.topics), flush=True)
    print(f"bag: {ns.output}", flush=True)
    return code


def _compare_note(fetch: Any, recorded: dict[str, str]) -> str:
    """What ``muscle-ros compare`` can do with the bag just recorded."""
    from ..recording.node_record import GroupRecord
    from ..recording.needs import needed_topics

    record = fetch.record
    if record is None:
        return ("compare: no muscle node publishes the recorded topics (or its parameters could not be "
                "fetched), so the bag has no muscle_ros metadata; `muscle-ros compare` needs a muscle node's "
                "recording")
    missing = [t for t in needed_topics(record.node, record.parameters, isinstance(record, GroupRecord))[:1]
               if t not in recorded]
    if missing:
        return (f"compare: the bag describes {record.node}, but `muscle-ros compare` needs {', '.join(missing)} "
                f"(the inputs every tick used); record it too: muscle-ros record -o BAG "
                f"{' '.join(sorted(set(recorded) | set(missing)))}")
    return f"compare: ready (muscle-ros compare BAG re-simulates {record.node})"


def _cmd_replay(ns: argparse.Namespace) -> int:
    from ..recording import RecordingError
    from ..ros.bag.replay import ReplayOptions, replay_bag

    stop = StopRequest()
    try:
        opts = ReplayOptions(rate=ns.rate, loop=ns.loop, topics=tuple(ns.topics) if ns.topics else None,
                             clock_hz=ns.clock, wait_s=ns.wait, namespace=ns.namespace, events=not ns.no_events,
                             require_subscribers=ns.require_subscribers)
    except RecordingError as exc:
        print(f"muscle-ros replay: {exc}", file=sys.stderr)
        return 2
    rclpy, node, _executor = _init_ros(ns, "muscle_ros_player")
    try:
        stats = replay_bag(node, ns.bag, opts, should_stop=stop, log=lambda s: print(s, flush=True),
                           warn=lambda s: print(s, file=sys.stderr, flush=True))
    except RecordingError as exc:
        print(f"muscle-ros replay: {exc}", file=sys.stderr)
        return 2
    finally:
        _close_ros(node)
    out = {"published": stats.published, "unmatched": list(stats.unmatched), "events": stats.events,
           "loops": stats.loops,
           "clock_messages": stats.clock_messages,
           "max_lateness_ms": round(stats.max_lateness_s * 1e3, 3), "wall_duration_s": round(stats.wall_duration_s, 3)}
    print(json.dumps(out), flush=True)
    return 0


def _cmd_recover(ns: argparse.Namespace) -> int:
    from ..recording import RecordingError, recover

    try:
        summary = recover(ns.path, keep_original=not ns.no_backup)
    except RecordingError as exc:
        print(f"muscle-ros recover: {exc}", file=sys.stderr)
        return 2
    if ns.json:
        print(json.dumps(summary.to_dict(), indent=2))
    else:
        state = "already complete" if summary.was_complete else "rebuilt"
        print(f"{summary.mcap_path}: {state}; {summary.messages} messages from {summary.complete_chunks} complete "
              f"chunks ({summary.bad_chunks} corrupt, {summary.truncated_bytes} truncated bytes dropped)")
        for t, n in summary.topics.items():
            print(f"  {t}: {n}")
        if summary.original_kept:
            print(f"original kept as {summary.original_kept}")
    return 0


def register(sub: Any) -> None:
    p = sub.add_parser("record", help="record topics to a rosbag2 MCAP bag (types from the graph)")
    p.add_argument("-o", "--output", required=True, help="bag directory to create")
    p.add_argument("topics", nargs="+", metavar="TOPIC")
    p.add_argument("--compression", default="zstd", choices=["zstd", "lz4", "none"])
    p.add_argument("--duration", type=float, default=None, help="stop after this many seconds")
    p.set_defaults(func=_cmd_record)

    p = sub.add_parser("replay", help="publish a bag's (input) topics with their original timing")
    p.add_argument("bag", help="bag directory or .mcap file")
    p.add_argument("--rate", type=float, default=1.0, help="speed factor (2 = twice as fast)")
    p.add_argument("--loop", action="store_true", help="repeat until Ctrl-C")
    p.add_argument("--topics", nargs="+", default=None, metavar="TOPIC",
                   help="topics to publish (default: a muscle recording's inputs, else all)")
    p.add_argument("--clock", type=float, nargs="?", const=40.0, default=None, metavar="HZ",
                   help="publish /clock at HZ (default 40, as ros2 bag play --clock); it never passes a "
                        "message still to be sent and ends at the bag's last one")
    p.add_argument("--wait", type=float, default=2.0, metavar="S",
                   help="wait up to S seconds for subscribers before starting (default 2)")
    p.add_argument("--namespace", default=None, metavar="NS",
                   help="publish the recorded node's topics under namespace NS instead (e.g. /arm2)")
    p.add_argument("--no-events", action="store_true",
                   help="do not re-issue the recorded resets and parameter changes (default: they are, "
                        "at their recorded times, with the default topics)")
    p.add_argument("--require-subscribers", action="store_true",
                   help="exit 2 (nothing replayed) when a topic has no subscriber after --wait")
    p.set_defaults(func=_cmd_replay)

    p = sub.add_parser("recover", help="rebuild a complete, indexed bag after a crash")
    p.add_argument("path", help="bag directory or .mcap file")
    p.add_argument("--json", action="store_true")
    p.add_argument("--no-backup", action="store_true", help="do not keep the damaged file as .mcap.orig")
    p.set_defaults(func=_cmd_recover)
