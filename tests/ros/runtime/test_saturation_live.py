"""A real node at a rate it cannot hold: its loop thread gives SCHED_FIFO up, tries again after
2 s, and waits twice as long after a try that falls behind again (``SaturationGuard``)."""

from __future__ import annotations

import time

import pytest

from ros_support import thread_scheduling


@pytest.mark.ros
@pytest.mark.slow
def test_a_saturated_loop_drops_realtime_tries_again_and_backs_off(domain_id, tmp_path):
    from muscle_ros.clients.process import NodeProcess

    log = tmp_path / "node.log"
    node = NodeProcess(domain_id, ["-r", "__ns:=/saturated", "-p", "rate_hz:=20000.0"], module="muscle_ros.node",
                       log_path=log)
    try:
        deadline = time.monotonic() + 60
        text = ""
        while time.monotonic() < deadline and "tried again in 4 s" not in text:
            time.sleep(0.2)
            text = log.read_text()
            if "SCHED_FIFO refused" in text:
                pytest.skip("this process may not use SCHED_FIFO")
        assert node.alive(), text
        lines = [ln.split(": ", 1)[1] for ln in text.splitlines() if "SCHED_FIFO" in ln and ": " in ln]
        assert len(lines) >= 3, text
        assert lines[0].startswith("loop behind for 0.5 s: SCHED_FIFO 20 dropped") and lines[0].endswith(
            "tried again in 2 s"), lines
        assert lines[1] == "loop: SCHED_FIFO 20 again after 2 s without it, to see whether the overload has passed"
        assert lines[2].startswith("loop behind for 0.5 s") and lines[2].endswith("tried again in 4 s"), lines
        # dropped now: the loop thread runs at normal scheduling (0), the executor stays SCHED_FIFO (1)
        policies = {k: policy for k, (policy, _prio) in thread_scheduling(node.pid).items()}
        assert 0 in policies.values() and 1 in policies.values(), policies
    finally:
        rc = node.stop()
    assert rc == 0, node.output
