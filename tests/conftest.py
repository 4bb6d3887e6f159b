"""Shared test set-up: a private IDE coefficient cache per test session."""

from __future__ import annotations

import os
import tempfile

# Derive IDE coefficients afresh (into a throw-away cache) rather than trusting
# whatever a developer's ~/.cache holds.  Set before muscle_ros is imported.
os.environ.setdefault("MUSCLE_ROS_CACHE", tempfile.mkdtemp(prefix="muscle_ros_cache_"))
