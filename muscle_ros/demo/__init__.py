"""The demos a user runs (`muscle-ros demo`): the scenario over DDS and its check against the
offline simulation, the closed-loop elbow, the EMG-driven run."""

from __future__ import annotations

__all__: list[str] = []
