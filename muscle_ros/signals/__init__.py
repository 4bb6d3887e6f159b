"""Pure signal processing ahead of the muscle model: activation dynamics, EMG envelopes.  No ROS."""

from __future__ import annotations

from .activation import (
    ACTIVATION_TIME_CONSTANT,
    DEACTIVATION_TIME_CONSTANT,
    ActivationDynamics,
    ActivationKind,
    ActivationParams,
    shape,
)

__all__ = ["ACTIVATION_TIME_CONSTANT", "DEACTIVATION_TIME_CONSTANT", "ActivationDynamics", "ActivationKind",
           "ActivationParams", "shape"]
