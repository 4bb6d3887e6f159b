"""A deliberately saturated node (a rate far above what the machine can step, recording a bag)
stops cleanly on SIGINT and on SIGTERM: exit 0, no traceback, a complete bag; and it says on
stderr that the rate is unreachable and that the loop is overloaded."""

from __future__ import annotations

import signal
import time
from pathlib import Path

import pytest
import yaml

pytest.importorskip("rclpy")
pytest.importorskip("rosbags")

from muscle_ros.clients.probe import NodeProcess

pytestmark = [pytest.mark.ros]

SATURATED = ["-p", "rate_hz:=200000.0", "-p", "diagnostics_rate_hz:=20.0"]


def _wait_for(node: NodeProcess, path: Path, text: str, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and node.alive():
        if text in path.read_text():
            return
        time.sleep(0.05)
    raise AssertionError(f"{text!r} never appeared; log:\n{path.read_text()}")


def _assert_bag_complete(bag: Path) -> None:
    from rosbags.rosbag2 import Reader

    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    declared = {t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]}
    with Reader(bag) as reader:
        counted = dict.fromkeys((c.topic for c in reader.connections), 0)
        for conn, _t, _raw in reader.messages():
            counted[conn.topic] += 1
        assert {c.topic: c.msgcount for c in reader.connections} == counted
    assert {k: v for k, v in declared.items() if v} == {k: v for k, v in counted.items() if v}
    assert sum(counted.values()) == meta["message_count"]
    assert counted["/contractile_force"] > 100 and counted["/diagnostics"] >= 1


def _run_and_stop(ros, domain: int, tmp_path: Path, sig: signal.Signals, k: int) -> tuple[int, str, Path]:
    bag = tmp_path / f"sat_{sig.name}_{k}"
    log = tmp_path / f"node_{sig.name}_{k}.log"
    node = ros.node(domain, [*SATURATED, "-p", f"record:={bag}"], log_path=str(log))
    _wait_for(node, log, "loop overloaded", timeout=20.0)
    time.sleep(0.3 + 0.2 * k)                 # stop at a different phase each run
    rc = node.stop(sig, timeout=15.0)
    return rc, node.output, bag


@pytest.mark.parametrize("k", [0, pytest.param(1, marks=pytest.mark.slow), pytest.param(2, marks=pytest.mark.slow)])
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_saturated_recording_node_stops_cleanly(ros, domain_id, tmp_path, sig, k):
    rc, out, bag = _run_and_stop(ros, domain_id, tmp_path, sig, k)
    assert rc == 0, out
    assert "Traceback" not in out and "RCLError" not in out, out
    assert "is unreachable here" in out               # the start-up warning
    assert "loop overloaded:" in out and "ticks skipped" in out
    _assert_bag_complete(bag)
