"""The error of calibration: data or options that cannot be fitted (the CLI exits 2)."""

from __future__ import annotations

__all__ = ["FitError"]


class FitError(ValueError):
    """Bad data or options; names ``what`` (a column, an option, a parameter) and what is allowed."""

    def __init__(self, what: str, problem: str, allowed: str | None = None) -> None:
        self.what = what
        self.problem = problem
        self.allowed = allowed
        text = f"{what}: {problem}"
        if allowed:
            text += f" (allowed: {allowed})"
        super().__init__(text)
