"""The controller of tests/ros/test_hosts.py, run on the other "host" (network namespace):
drives the muscle node over DDS, then prints what it received as one JSON line.

usage: python controller.py DOMAIN NAMESPACE P_ZEW HOLD_S
"""

from __future__ import annotations

import json
from itertools import pairwise
import sys
import time

from muscle_ros.clients.probe import Probe


def main() -> int:
    domain, ns, p_zew, hold = int(sys.argv[1]), sys.argv[2], float(sys.argv[3]), float(sys.argv[4])
    probe = Probe(domain, bases=(ns,), listen=("contractile_force", "surface_points"), name="remote_controller")
    try:
        t0 = time.monotonic()
        probe.wait_connected(timeout=120.0)
        connected_s = time.monotonic() - t0
        end = time.monotonic() + hold
        while time.monotonic() < end:
            probe.publish(f"{ns}/external_force", p_zew)
            probe.publish(f"{ns}/activation", 0.0)
            time.sleep(0.02)
        # rate: output messages received over the last second, by their header stamps
        cf = probe.messages("contractile_force")
        stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _t, m in cf]
        last = stamps[-1]
        window = [s for s in stamps if s > last - 1_000_000_000]
        sp = probe.messages("surface_points")
        diags = probe.diagnostics(f"{ns}/muscle")
        print(json.dumps({
            "connected_s": connected_s,
            "received_last_s": len(window),
            "stamp_gaps_over_1ms": sum(1 for a, b in pairwise(window) if b - a > 1_000_000),
            "p_kurcz": cf[-1][1].wrench.force.x,
            "x": list(sp[-1][1].position),
            "rate_hz_achieved": float(diags[-1]["rate_hz_achieved"]) if diags else None,
        }), flush=True)
    finally:
        probe.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
