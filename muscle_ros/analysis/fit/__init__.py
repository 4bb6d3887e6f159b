"""Calibration: fit free parameters of a chain to measured data, with what the data determine.

``load_data`` reads a muscle node's bag (single or group) or a CSV; ``fit`` runs weighted
least squares on the exact DES simulator with the Jacobian of its sensitivity system and
returns estimates, standard errors, 95 % intervals, correlations and residual whiteness;
``design`` says which exertion of config/scenarios would make the parameters identifiable;
``report`` writes the fitted chain YAML, the text/JSON report and the plot.
Pure numerics and matplotlib; never imports rclpy.
"""

from __future__ import annotations

from .data import FitData, Signal, from_bag, from_csv, from_steps, load_data
from .design import Design, DesignRow, Identifiability, design
from .errors import FitError
from .params import FreeParameter, Kind, apply_values, parse_free, start_values
from .report import chain_dict, chain_yaml, plot_fit, to_json, to_text, write_chain
from .sim import Sensitivity, central_differences, predict, sensitivity
from .solve import Estimate, Fit, Jacobian, SignalFit, fit, initial_weights, whiteness

__all__ = [
    "FitData", "Signal", "from_bag", "from_csv", "from_steps", "load_data",
    "Design", "DesignRow", "Identifiability", "design",
    "FitError",
    "FreeParameter", "Kind", "apply_values", "parse_free", "start_values",
    "chain_dict", "chain_yaml", "plot_fit", "to_json", "to_text", "write_chain",
    "Sensitivity", "central_differences", "predict", "sensitivity",
    "Estimate", "Fit", "Jacobian", "SignalFit", "fit", "initial_weights", "whiteness",
]
