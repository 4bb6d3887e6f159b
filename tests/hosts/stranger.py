"""The remote publisher of tests/ros/test_security.py, run on the other "host" (network namespace):
for up to HOLD_S seconds publishes P_ZEW on the muscle node's external_force and watches the
graph for the node; prints what it saw as one JSON line.  Ends early once the node has applied
its command (seen in applied_input) and its name is in the graph.

usage: python stranger.py DOMAIN NAMESPACE P_ZEW HOLD_S
"""

from __future__ import annotations

import json
import sys
import time

from muscle_ros.clients.probe import Probe


def main() -> int:
    domain, ns, p_zew, hold = int(sys.argv[1]), sys.argv[2], float(sys.argv[3]), float(sys.argv[4])
    probe = Probe(domain, bases=(ns,), listen=("applied_input",), name="remote_stranger")
    seen_s = None
    applied = 0
    try:
        t0 = time.monotonic()
        while time.monotonic() - t0 < hold:
            probe.publish(f"{ns}/external_force", p_zew)
            if seen_s is None and f"{ns}/muscle" in probe.node.get_fully_qualified_node_names():
                seen_s = time.monotonic() - t0
            applied = sum(1 for _t, m in probe.messages("applied_input") if m.position[0] == p_zew)
            # both: the node's name reaches the graph (ros_discovery_info) after its endpoints,
            # so 20 applied commands can come first (seen in a full run: 40 applied, name not yet seen)
            if applied >= 20 and seen_s is not None:
                break
            time.sleep(0.02)
        print(json.dumps({"saw_node_after_s": seen_s, "applied_messages": applied,
                          "outputs_received": probe.count("applied_input"),
                          "elapsed_s": time.monotonic() - t0}), flush=True)
    finally:
        probe.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
