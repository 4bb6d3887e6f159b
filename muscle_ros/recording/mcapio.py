"""The bag writer's compression setting."""

from __future__ import annotations

from enum import Enum

from .errors import RecordingInputError

__all__ = ["Compression"]


class Compression(Enum):
    ZSTD = "zstd"
    LZ4 = "lz4"
    NONE = "none"

    @classmethod
    def parse(cls, value: "str | Compression") -> "Compression":
        if isinstance(value, cls):
            return value
        try:
            return cls(str(value).lower())
        except ValueError:
            raise RecordingInputError("compression", value, "one of zstd, lz4, none") from None

    def mcap_name(self) -> str:
        """The chunk record's ``compression`` field (MCAP spec: "zstd", "lz4", "" for none)."""
        return "" if self is Compression.NONE else self.value
