"""The ROS 2 layer: the muscle node, its topic contract, the launcher.

Imports rclpy (lazily for the node, so the contract and the launch plan stay
usable without a ROS environment).
"""

from __future__ import annotations

from typing import Any

from .contract import Contract, Direction, QosSpec, Reliability, TopicSpec, load_contract
from .errors import ContractError, LaunchError, ParameterError, RecordingUnavailable, RosLayerError
from .launcher import LaunchPlan, NodeLaunch, plan_launch, run_plan
from .engine.params import DEFAULTS, GcMode, LoopKind, NodeParams, parse_params

__all__ = [
    "Contract", "Direction", "QosSpec", "Reliability", "TopicSpec", "load_contract",
    "ContractError", "LaunchError", "ParameterError", "RecordingUnavailable", "RosLayerError",
    "LaunchPlan", "NodeLaunch", "plan_launch", "run_plan",
    "DEFAULTS", "GcMode", "LoopKind", "NodeParams", "parse_params",
    "ManagedMuscleNode", "MuscleNode", "main",
]


def __getattr__(name: str) -> Any:
    if name in ("MuscleNode", "main"):
        from .nodes import single_node as node

        return getattr(node, name)
    if name == "ManagedMuscleNode":
        from .nodes import single_node as node

        return node.managed_node_class()
    raise AttributeError(name)
