"""A real node at a rate it cannot hold: its loop thread gives SCHED_FIFO 20 up, tries again after
2 s, and waits twice as long after a try that falls behind again (``SaturationGuard``).  With the
machine's other CPU idle it drops to SCHED_FIFO 18, under its executor and DDS threads (19)."""

from __future__ import annotations

import re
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
        # dropped now (for 4 s).  One saturated loop on a machine of >= 2 CPUs leaves idle CPU, so
        # the loop thread is at SCHED_FIFO 18, under the executor and DDS threads (19); only a
        # machine without idle CPU (< 5 %) sends it to normal scheduling
        idle = re.search(r"idle (\d+) %", lines[2])
        assert idle, lines[2]
        sched = thread_scheduling(node.pid).values()
        if int(idle.group(1)) >= 5:
            assert "dropped to SCHED_FIFO 18, below this node's executor and DDS threads" in lines[2], lines
            assert sorted(prio for policy, prio in sched if policy == 1).count(18) == 1, sched   # the loop
            assert all(prio in (18, 19) for policy, prio in sched if policy == 1), sched
        else:
            assert "dropped to normal scheduling: the machine had no idle CPU" in lines[2], lines
            assert (0, 0) in sched and any(policy == 1 for policy, _ in sched), sched
    finally:
        rc = node.stop()
    assert rc == 0, node.output
