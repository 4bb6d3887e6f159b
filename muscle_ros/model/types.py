"""Enums shared by the model layer: which solver, which drive."""

from __future__ import annotations

from enum import Enum

from .errors import ConfigError

__all__ = ["Solver", "Drive"]


class Solver(str, Enum):
    """DES: the full 2n-state system.  IDE: the insertion-point integro-differential equation."""

    DES = "des"
    IDE = "ide"

    @classmethod
    def parse(cls, value: "str | Solver", field: str = "solver") -> "Solver":
        if isinstance(value, cls):
            return value
        try:
            return cls(str(value).lower())
        except ValueError:
            raise ConfigError(field, f"unknown solver {value!r}", "des, ide") from None


class Drive(str, Enum):
    """FORCE: external force P_zew drives the insertion.  DISPLACEMENT: x_0(t) is imposed."""

    FORCE = "force"
    DISPLACEMENT = "displacement"

    @classmethod
    def parse(cls, value: "str | Drive", field: str = "drive") -> "Drive":
        if isinstance(value, cls):
            return value
        try:
            return cls(str(value).lower())
        except ValueError:
            raise ConfigError(field, f"unknown drive {value!r}", "force, displacement") from None
