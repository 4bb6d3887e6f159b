"""What ``muscle-ros compare`` needs of a bag, and how to record it (the error texts).  No rclpy.

A bag can be re-simulated when it has the ``muscle_ros`` metadata record (the node's
parameters and chain: written by the node's own recording, ``record:=BAG``, and by
``muscle-ros record`` when the recorded topics come from a muscle node) and the node's
``applied_input`` (the inputs every tick used, in tick order).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .reader import BagReader

__all__ = ["COMPARED_OUTPUTS", "GROUP_COMPARED_OUTPUTS", "needed_topics", "missing_applied_input",
           "missing_metadata"]

COMPARED_OUTPUTS = ("applied_input", "contractile_force", "origin_force", "surface_points")
GROUP_COMPARED_OUTPUTS = ("muscles/applied_input", "muscles/state", "muscles/origin_force", "muscles/surface_points")


def _base(node: str, parameters: Mapping[str, Any]) -> str:
    """The prefix of the node's relative topics: its namespace, or its name with topic_scope private."""
    private = str(parameters.get("topic_scope", "relative")).lower() == "private"
    return node.rstrip("/") if private else node.rsplit("/", 1)[0]


def needed_topics(node: str, parameters: Mapping[str, Any], group: bool) -> tuple[str, ...]:
    """The node's topics compare uses, applied_input first (required; the others are compared if present)."""
    base = _base(node, parameters)
    return tuple(f"{base}/{t}" for t in (GROUP_COMPARED_OUTPUTS if group else COMPARED_OUTPUTS))


def missing_metadata(path: Path, reader: BagReader) -> str:
    """The error for a bag without the muscle_ros record."""
    return (f"{path}: no 'muscle_ros' metadata record (the node's parameters and chain), so it cannot be "
            f"re-simulated (metadata records: {sorted(reader.metadata)}; topics: {sorted(reader.topics)}). "
            "Record a running muscle node with `muscle-ros record -o BAG /applied_input /contractile_force ...` "
            "(its topics, in its namespace: the parameters are fetched from the node), or let the node "
            "record itself: `muscle-ros node --ros-args -p record:=BAG`")


def missing_applied_input(path: Path, reader: BagReader, node: str, parameters: Mapping[str, Any],
                          group: bool) -> str:
    """The error for a muscle node's bag without its applied_input."""
    need = needed_topics(node, parameters, group)
    have = sorted(reader.topics)
    cmd = " ".join(sorted(set(have) | set(need)))
    return (f"{path}: no {need[0]} topic: compare re-simulates the inputs every tick of {node} used "
            f"(applied_input), and the bag has only {have}. Record it with the node's outputs: "
            f"muscle-ros record -o BAG {cmd}")
