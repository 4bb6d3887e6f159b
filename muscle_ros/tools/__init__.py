"""What measures or drives the product (benchmarks, demo controllers).  May import ros/;
never imported by it."""

from __future__ import annotations

__all__: list[str] = []
