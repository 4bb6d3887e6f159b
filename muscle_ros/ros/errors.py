"""Errors of the ROS layer."""

from __future__ import annotations

__all__ = ["RosLayerError", "ParameterError", "ContractError", "LaunchError", "RecordingUnavailable"]


class RosLayerError(Exception):
    """Base class of every error the ROS layer raises."""


class ParameterError(RosLayerError, ValueError):
    """A node parameter is invalid; names the parameter and the allowed values."""

    def __init__(self, name: str, value: object, allowed: str) -> None:
        self.name = name
        self.value = value
        self.allowed = allowed
        super().__init__(f"parameter '{name}': invalid value {value!r} (allowed: {allowed})")


class ContractError(RosLayerError, ValueError):
    """msgs_spec/ is malformed or disagrees with what the code expects."""


class LaunchError(RosLayerError, ValueError):
    """A launch (params) file cannot be turned into a plan."""


class RecordingUnavailable(RosLayerError, RuntimeError):
    """``record`` was set but recording cannot be started."""
