"""Errors of offline re-simulation of recorded bags."""

from __future__ import annotations

from ..recording.errors import RecordingError

__all__ = ["CompareError"]


class CompareError(RecordingError, ValueError):
    """A bag cannot be re-simulated (not a muscle recording, missing topics or metadata)."""
