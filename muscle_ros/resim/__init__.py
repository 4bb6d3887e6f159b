"""Offline re-simulation of recorded bags: every recorded tick's applied input stepped through
the model again and compared with what the node published (single muscles and groups).

``compare_bag`` picks the comparison a bag needs: ``group`` for a muscle group's recording,
``single`` for one muscle's; both build on ``core`` (the replay and the metric helpers) and
neither imports the other.  Reads bags through ``recording``; never imports rclpy.
"""

from __future__ import annotations

import os

from .core import Resimulation, resimulate, resimulate_group, static_segments
from .errors import CompareError
from .group import GroupComparison, GroupSummary, MuscleSummary, compare_group_bag, is_group_bag, load_group_comparison
from .plots import plot_bag_comparison, plot_comparison, plot_group_comparison
from .single import BagSummary, Comparison, load_comparison

__all__ = [
    "BagSummary", "Comparison", "compare_bag", "load_comparison",
    "Resimulation", "resimulate", "resimulate_group", "static_segments",
    "CompareError",
    "GroupComparison", "GroupSummary", "MuscleSummary", "compare_group_bag", "is_group_bag", "load_group_comparison",
    "plot_bag_comparison", "plot_comparison", "plot_group_comparison",
]


def compare_bag(path: "str | os.PathLike[str]") -> "Comparison | GroupComparison":
    """The DES/IDE re-simulation of a muscle (or muscle group) recording."""
    if is_group_bag(path):
        return load_group_comparison(path)
    return load_comparison(path)
