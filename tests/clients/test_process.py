"""clients.process.NodeProcess: log appending, the kill after a refused SIGINT."""

from __future__ import annotations

import signal

from muscle_ros.clients.process import NodeProcess


def test_node_process_appends_to_its_log_and_reports_its_own_output(tmp_path) -> None:
    log = tmp_path / "node.log"
    for _ in range(2):
        p = NodeProcess(0, module="platform", log_path=log, append_log=True)
        p.proc.wait(timeout=30)
        assert p.stop() == 0 and not p.killed
        assert p.output.count("\n") == 1            # this run's line only
    assert log.read_text().count("\n") == 2         # both runs kept


def test_node_process_kills_what_ignores_sigint(tmp_path) -> None:
    p = NodeProcess(0, module="timeit", extra_args=["-n", "1000000000", "-r", "1", "pass"],
                    preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    assert p.alive()
    assert p.stop(timeout=0.5) == -signal.SIGKILL and p.killed and not p.alive()

