"""Errors of the ROS layer."""

from __future__ import annotations

__all__ = ["RosLayerError", "ParameterError", "UnknownParameter", "ContractError", "LaunchError",
           "RecordingUnavailable"]


class RosLayerError(Exception):
    """Base class of every error the ROS layer raises."""


class ParameterError(RosLayerError, ValueError):
    """A node parameter is invalid; names the parameter and the allowed values."""

    def __init__(self, name: str, value: object, allowed: str) -> None:
        self.name = name
        self.value = value
        self.allowed = allowed
        super().__init__(f"parameter '{name}': invalid value {value!r} (allowed: {allowed})")


class UnknownParameter(ParameterError):
    """A parameter name the node does not have (a typo, a key for another node); names the
    closest known names (``suggestions``) and what is allowed."""

    def __init__(self, name: str, value: object, allowed: str, suggestions: tuple[str, ...] = ()) -> None:
        super().__init__(name, value, allowed)
        self.suggestions = suggestions
        hint = f"; did you mean {' or '.join(repr(s) for s in suggestions)}?" if suggestions else ""
        self.args = (f"parameter '{name}' (= {value!r}) is unknown{hint} (allowed: {allowed})",)


class ContractError(RosLayerError, ValueError):
    """msgs_spec/ is malformed or disagrees with what the code expects."""


class LaunchError(RosLayerError, ValueError):
    """A launch (params) file cannot be turned into a plan."""


class RecordingUnavailable(RosLayerError, RuntimeError):
    """``record`` was set but recording cannot be started."""
