"""``demo_session`` (demo/scenario_run.py), the frame of the scenario and EMG demos, without DDS:
the client's probes are closed before the node stops, a RuntimeError or TimeoutError of the
client becomes the session's error, anything else propagates, and the node is stopped in
every case."""

from __future__ import annotations

from typing import Any

import pytest

pytest.importorskip("rclpy")          # the demo's clients (muscle_ros.clients.probe) import it

from muscle_ros.demo import scenario_run  # noqa: E402

EXIT = -2                             # the node's exit code: SIGINT


@pytest.fixture
def events(monkeypatch: pytest.MonkeyPatch) -> list[tuple[str, Any]]:
    """What the session did to its node and probes (both stand-ins), in order."""
    log: list[tuple[str, Any]] = []

    class Node:
        def __init__(self, domain_id: int, ros_args: Any, log_path: Any) -> None:
            log.append(("node started", tuple(ros_args)))

        def stop(self, timeout: float) -> int:
            log.append(("node stopped", timeout))
            return EXIT

    class Probe:
        def __init__(self, domain_id: int, name: str, **kwargs: Any) -> None:
            self.name = name
            log.append(("probe", name))

        def close(self) -> None:
            log.append(("probe closed", self.name))

    monkeypatch.setattr(scenario_run, "NodeProcess", Node)
    monkeypatch.setattr(scenario_run, "Probe", Probe)
    return log


def test_probes_are_closed_last_first_then_the_node_is_stopped(events, tmp_path):
    with scenario_run.demo_session(["-p", "form:=M1_I_A1"], tmp_path / "node.log") as session:
        assert session.probe(name="a").name == "a"
        session.probe(name="b")
    assert events == [("node started", ("-p", "form:=M1_I_A1")), ("probe", "a"), ("probe", "b"),
                      ("probe closed", "b"), ("probe closed", "a"), ("node stopped", 30)]
    assert session.error == "" and session.node_exit_code == EXIT and session.probes == []


@pytest.mark.parametrize("exc", [RuntimeError("no subscriptions within 30 s"), TimeoutError("no answer")])
def test_a_client_failure_is_the_sessions_error(events, tmp_path, exc):
    with scenario_run.demo_session([], tmp_path / "node.log") as session:
        session.probe(name="c")
        raise exc
    assert session.error == str(exc) and session.node_exit_code == EXIT
    assert events[-2:] == [("probe closed", "c"), ("node stopped", 30)]


def test_anything_else_propagates_with_the_node_stopped(events, tmp_path):
    with pytest.raises(KeyError, match="x"):
        with scenario_run.demo_session([], tmp_path / "node.log") as session:
            session.probe(name="d")
            raise KeyError("x")
    assert session.error == "" and events[-2:] == [("probe closed", "d"), ("node stopped", 30)]
