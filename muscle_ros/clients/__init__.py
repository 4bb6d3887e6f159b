"""Clients that drive and observe running nodes over DDS: the probes, the node process harness,
SCHED_FIFO for a block, the private-rclpy adapter.  Used by the demo, the benchmarks and the tests;
the product (ros/ and below) never imports them."""

from __future__ import annotations

__all__: list[str] = []
