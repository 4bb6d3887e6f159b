"""Offline re-simulation of recorded bags: every recorded tick's applied input stepped through
the model again and compared with what the node published (single muscles and groups).

Reads bags through ``recording``; never imports rclpy.
"""

from __future__ import annotations

from .bag import BagSummary, Comparison, compare_bag, load_comparison
from .core import Resimulation, resimulate, resimulate_group, static_segments
from .errors import CompareError
from .group import GroupComparison, GroupSummary, MuscleSummary, compare_group_bag, is_group_bag, load_group_comparison
from .plots import plot_bag_comparison, plot_comparison, plot_group_comparison

__all__ = [
    "BagSummary", "Comparison", "compare_bag", "load_comparison",
    "Resimulation", "resimulate", "resimulate_group", "static_segments",
    "CompareError",
    "GroupComparison", "GroupSummary", "MuscleSummary", "compare_group_bag", "is_group_bag", "load_group_comparison",
    "plot_bag_comparison", "plot_comparison", "plot_group_comparison",
]
