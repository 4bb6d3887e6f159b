"""The benchmarks (`muscle-ros bench`, `bench-node`, `bench-ramp`, `soak`, `bench-report`) and
the measurement helpers they share."""

from __future__ import annotations

__all__: list[str] = []
