"""Errors of the model layer."""

from __future__ import annotations

__all__ = ["ModelError", "ConfigError"]


class ModelError(Exception):
    """Base class of every error the model layer raises."""


class ConfigError(ModelError, ValueError):
    """A configuration value is invalid; names the field and what is allowed."""

    def __init__(self, field: str, message: str, allowed: str | None = None) -> None:
        self.field = field
        self.allowed = allowed
        text = f"{field}: {message}"
        if allowed:
            text += f" (allowed: {allowed})"
        super().__init__(text)
