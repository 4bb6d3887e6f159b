"""Reproduction of the study (Wojnicz & Wittbrodt 2012) against our model: tables, figures, claims.

Pure numerics and matplotlib; never imports rclpy.  ``reproduce`` writes the report.
"""

from __future__ import annotations

from .eigen import RatioRow, Table4, geometry_chain, mode_roots, stiffness_ratio, table_3, table_4
from .precision import FormErrors, Variant, cluster_root_error, form_errors, static_cancellation_percent
from .report import Reproduction, reproduce
from .study import ModelOutcome, StudyData, load_study
from .transition import Transition, isometric_start

__all__ = [
    "RatioRow", "Table4", "geometry_chain", "mode_roots", "stiffness_ratio", "table_3", "table_4",
    "FormErrors", "Variant", "cluster_root_error", "form_errors", "static_cancellation_percent",
    "Reproduction", "reproduce", "ModelOutcome", "StudyData", "load_study", "Transition", "isometric_start",
]
