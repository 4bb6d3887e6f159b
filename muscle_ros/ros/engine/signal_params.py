"""The signal chain ahead of a node's model step, built from its parameters (pure, no rclpy)."""

from __future__ import annotations

from ...signals.activation import ActivationDynamics
from .params import NodeParams

__all__ = ["activation_dynamics", "wrong_dynamics_text"]


def activation_dynamics(params: NodeParams) -> ActivationDynamics | None:
    """One muscle's first-order activation dynamics at the node's rate; None for ``none``."""
    ap = params.activation_params()
    return ActivationDynamics([ap], params.rate_hz) if ap.dynamic else None


def wrong_dynamics_text(topic: str, params: NodeParams) -> str:
    """The one log line for an input the activation dynamics mode refuses (each is counted)."""
    mode = params.activation_dynamics.value
    other = "excitation (or emg)" if params.activation_params().dynamic else "activation"
    return (f"{topic}: rejected, activation_dynamics is {mode}: the muscle takes {other}; every such message "
            f"is counted ({topic.rsplit('/', 1)[-1]}.rejected), this is said once")
