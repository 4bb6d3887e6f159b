"""Errors of the recording layer (MCAP / rosbag2 bags)."""

from __future__ import annotations

__all__ = [
    "RecordingError",
    "RecordingInputError",
    "SchemaError",
    "CdrError",
    "BagFormatError",
]


class RecordingError(Exception):
    """A bag cannot be written, read or recovered (I/O failure, bad bag, bad call)."""


class RecordingInputError(RecordingError, ValueError):
    """A caller passed an invalid argument; the message names the field and what is allowed."""

    def __init__(self, field: str, value: object, allowed: str) -> None:
        super().__init__(f"{field}={value!r} is invalid: expected {allowed}")
        self.field = field
        self.value = value
        self.allowed = allowed


class SchemaError(RecordingError):
    """A message type's definition cannot be found or parsed."""


class CdrError(RecordingError):
    """A CDR buffer does not match its message type."""


class BagFormatError(RecordingError):
    """A file is not a readable rosbag2/MCAP bag."""
