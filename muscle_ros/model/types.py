"""Enums shared by the model layer: which solver, which drive."""

from __future__ import annotations

from enum import Enum
from typing import TypeVar

from .errors import ConfigError

__all__ = ["Parsable", "Solver", "Drive"]

_E = TypeVar("_E", bound="Parsable")


class Parsable(str, Enum):
    """A string Enum parsed case-insensitively from its value (the base of Solver, Drive, Precision)."""

    @classmethod
    def parse(cls: type[_E], value: "str | _E", field: str | None = None) -> _E:
        """The member named by ``value`` (case-insensitive); ConfigError naming the allowed values."""
        if isinstance(value, cls):
            return value
        try:
            return cls(str(value).lower())
        except ValueError:
            allowed = ", ".join(m.value for m in cls)
            raise ConfigError(field or cls.__name__.lower(), f"unknown {cls.__name__.lower()} {value!r}",
                              allowed) from None


class Solver(Parsable):
    """DES: the full 2n-state system.  IDE: the insertion-point integro-differential equation."""

    DES = "des"
    IDE = "ide"


class Drive(Parsable):
    """FORCE: external force P_zew drives the insertion.  DISPLACEMENT: x_0(t) is imposed."""

    FORCE = "force"
    DISPLACEMENT = "displacement"
