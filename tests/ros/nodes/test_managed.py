"""The managed (lifecycle) muscle node as a real process over real DDS, driven through the
standard lifecycle services (lifecycle_msgs ChangeState / GetState) by a client with its
own rclpy context: configure, activate, deactivate, cleanup, configure again, shutdown;
a bad parameter; clean exits on SIGINT/SIGTERM in every state."""

from __future__ import annotations

import signal
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("rclpy")
pytest.importorskip("rosbags")

from muscle_ros.model import form  # noqa: E402
from ros_support import hold
from muscle_ros.clients.probe import NodeProcess, Probe  # noqa: E402

pytestmark = [pytest.mark.ros]

FQN = "/lc/arm"
OUT = "/lc/contractile_force"


def _managed(ros, domain: int, ros_args: list[str], log: Path) -> NodeProcess:
    return ros.node(domain, ["-r", "__ns:=/lc", "-r", "__node:=arm", *ros_args],
                    extra_args=["--managed"], log_path=str(log))


def _close_and_stop(ros, node: NodeProcess, sig: signal.Signals) -> None:
    """Close the client, stop the node with ``sig``: exit 0 and no traceback, whatever its state."""
    (rc,) = ros.close(sig=sig, timeout=15.0)
    assert rc == 0, node.output
    assert "Traceback" not in node.output, node.output


def _wait_count(probe: Probe, topic: str, n: int, timeout: float = 20.0) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if probe.count(topic) >= n:
            return
        time.sleep(0.02)
    raise AssertionError(f"fewer than {n} messages on {topic} within {timeout} s")


def _wait_subscribed(probe: Probe, timeout: float = 20.0) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if all(p.get_subscription_count() > 0 for p in probe.pubs.values()):
            return
        time.sleep(0.05)
    raise AssertionError("the node's input subscriptions never appeared")


def _quiet(probe: Probe, seconds: float) -> int:
    """Messages of the node's outputs and diagnostics arriving during ``seconds``."""
    before = {t: probe.count(t) for t in probe.received}
    time.sleep(seconds)
    return sum(probe.count(t) - before[t] for t in probe.received)


def _bag_counts(bag: Path) -> dict[str, int]:
    from rosbags.highlevel import AnyReader

    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    with AnyReader([bag]) as reader:
        counts = dict.fromkeys((c.topic for c in reader.connections), 0)
        for conn, _t, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)
            counts[conn.topic] += 1
    assert sum(counts.values()) == meta["message_count"]
    return counts


def _msgs(probe: Probe, topic: str, start: int, stop: int | None = None) -> list:
    """Messages ``start:stop`` received on ``topic``, deserialized (only those: the whole
    history is tens of thousands)."""
    from rclpy.serialization import deserialize_message

    from muscle_ros.ros.contract import message_class

    typ = message_class(probe.contract.topic(topic.rsplit("/", 1)[1]).type)
    return [deserialize_message(r.data, typ) for r in probe.received[topic][start:stop]]


def _last(probe: Probe, topic: str):
    return _msgs(probe, topic, -1)[0]


def _bag_steps(bag: Path, muscles: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Step index (of each muscle) and stamp (ns) of every applied_input the node recorded."""
    from rosbags.highlevel import AnyReader

    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    steps, stamps = [], []
    with AnyReader([bag]) as reader:          # rosbags reads; rclpy decodes (see the group test)
        conns = [c for c in reader.connections if c.topic.endswith("/applied_input")]
        for _conn, _t, raw in reader.messages(connections=conns):
            m = deserialize_message(raw, JointState)
            steps.append(np.asarray(m.position).reshape(muscles, 6)[:, 4] if muscles > 1 else m.position[4])
            stamps.append(m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec)
    return np.array(steps), np.array(stamps)


def test_managed_flag_only_before_ros_args():
    from muscle_ros.ros.runtime.runner import managed_flag

    assert managed_flag(["node", "--managed", "--ros-args", "-p", "a:=1"]) == (True,
                                                                                ["node", "--ros-args", "-p", "a:=1"])
    assert managed_flag(["node", "--ros-args", "--managed"]) == (False, ["node", "--ros-args", "--managed"])
    assert managed_flag(["node"]) == (False, ["node"])


@pytest.mark.slow
def test_transitions_statics_state_kept_and_bags(ros, domain_id, tmp_path):
    chain = form("M1_I_A1")
    x0_static = -10.0 * sum(1.0 / k for k in chain.stiffness)
    bag1, bag2 = tmp_path / "first", tmp_path / "second"
    log = tmp_path / "node.log"
    node = _managed(ros, domain_id, ["-p", f"record:={bag1}", "-p", "diagnostics_rate_hz:=5.0"], log)
    probe = ros.probe(domain_id, bases=("/lc",), name="lifecycle_probe")
    assert probe.lifecycle_state(FQN, timeout=30.0) == "unconfigured"
    assert not bag1.exists()                                  # nothing opened before configure

    # configure: model built, topics created, bag opened; inactive publishes nothing
    assert probe.change_state("configure", FQN)
    assert probe.lifecycle_state(FQN) == "inactive"
    assert bag1.exists()
    _wait_subscribed(probe)
    hold(probe, {"external_force": 10.0, "activation": 0.0}, 0.3, "/lc/")
    assert _quiet(probe, 1.0) == 0
    assert probe.count(OUT) == 0 and probe.count("/diagnostics") == 0

    # activate: outputs flow; force drive P_zew = 10 N, a = 0 -> P_kurcz = -10 N, x0 static
    assert probe.change_state("activate", FQN)
    assert probe.lifecycle_state(FQN) == "active"
    hold(probe, {"external_force": 10.0, "activation": 0.0}, 2.5, "/lc/")
    _wait_count(probe, "/diagnostics", 1)
    pk = _last(probe, OUT).wrench.force.x
    x0 = _last(probe, "/lc/surface_points").position[0]
    assert abs(pk - (-10.0)) <= 1e-3 * 10.0, pk
    assert abs(x0 - x0_static) <= 1e-3 * abs(x0_static), (x0, x0_static)
    step_before = _last(probe, "/lc/applied_input").position[4]

    # deactivate: ticking stops (nothing more published), state kept
    assert probe.change_state("deactivate", FQN)
    assert probe.lifecycle_state(FQN) == "inactive"
    time.sleep(0.3)                                           # what was in flight has arrived
    assert _quiet(probe, 1.0) == 0
    n_pts = probe.count("/lc/surface_points")
    last_step = _last(probe, "/lc/applied_input").position[4]
    assert last_step >= step_before

    # reactivate: continues from the static state (not from rest)
    assert probe.change_state("activate", FQN)
    _wait_count(probe, "/lc/surface_points", n_pts + 50)
    for m in _msgs(probe, "/lc/surface_points", n_pts, n_pts + 5):
        assert abs(m.position[0] - x0_static) <= 1e-3 * abs(x0_static), m.position[0]
    first_new = _msgs(probe, "/lc/applied_input", probe.count("/lc/applied_input") - 1)[0]
    assert first_new.position[4] > last_step

    # cleanup: the bag is closed and readable, the node unconfigured (and publishes nothing)
    assert probe.change_state("deactivate", FQN)
    assert probe.change_state("cleanup", FQN)
    assert probe.lifecycle_state(FQN) == "unconfigured"
    time.sleep(0.3)
    published = probe.count(OUT)
    counts = _bag_counts(bag1)
    assert counts["/lc/contractile_force"] >= published > 0, (counts, published)
    assert counts["/lc/external_force"] > 0 and counts["/diagnostics"] >= 1
    # every tick in the bag, one model step each, across the pause (state kept, not reset);
    # the stamps jump by the pause (> 1 s) once (activate re-anchors the grid there); else
    # they stay on the 1 ms grid, where a tick the loop could not catch up under load (a
    # skipped tick, counted in diagnostics) is a gap of whole periods
    steps, stamps = _bag_steps(bag1)
    assert steps[0] == 1 and np.all(np.diff(steps) == 1), np.unique(np.diff(steps))
    gaps = np.diff(stamps)
    pause = gaps > 1_000_000_000
    assert np.sum(pause) == 1
    on_grid = gaps[~pause]
    assert np.all(on_grid % 1_000_000 == 0) and np.all(on_grid > 0), np.unique(on_grid % 1_000_000)
    # (skipped ticks: 29 of 1963 gaps in a CI run under load; the bound says 'mostly on time')
    assert np.sum(on_grid != 1_000_000) <= 0.05 * len(on_grid), np.unique(on_grid)
    assert _quiet(probe, 0.5) == 0

    # configure again (a new bag: parameters are settable while unconfigured), from rest
    res = probe.set_parameters({"record": str(bag2)}, FQN)
    assert res.results[0].successful, res.results[0].reason
    assert probe.change_state("configure", FQN)
    assert probe.change_state("activate", FQN)
    _wait_count(probe, OUT, published + 20)

    # shutdown from active: finalized, the bag closed, nothing published, the process still up
    assert probe.change_state("shutdown", FQN)
    assert probe.lifecycle_state(FQN) == "finalized"
    time.sleep(0.3)
    assert _quiet(probe, 0.5) == 0
    assert _bag_counts(bag2)["/lc/contractile_force"] >= 20
    steps, _stamps = _bag_steps(bag2)
    assert steps[0] == 1 and np.all(np.diff(steps) == 1)       # a new model: from rest, step 1
    assert node.alive()
    _close_and_stop(ros, node, signal.SIGINT)
    assert node.output.count("recording ended with an error") == 0


def test_bad_parameter_fails_configure_and_the_node_stays_up(ros, domain_id, tmp_path):
    log = tmp_path / "node.log"
    node = _managed(ros, domain_id, ["-p", "form:=M9_X"], log)
    probe = ros.probe(domain_id, bases=("/lc",), listen=(), diagnostics=False, name="lifecycle_bad")
    assert probe.lifecycle_state(FQN, timeout=30.0) == "unconfigured"
    assert not probe.change_state("configure", FQN)
    assert probe.lifecycle_state(FQN) == "unconfigured"
    assert node.alive()
    deadline = time.monotonic() + 5.0
    while "configure failed: parameter 'form'" not in log.read_text() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert "configure failed: parameter 'form': invalid value 'M9_X'" in log.read_text()
    # fix it while unconfigured, configure again
    assert probe.set_parameters({"form": "M1_I_A1"}, FQN).results[0].successful
    assert probe.change_state("configure", FQN)
    assert probe.lifecycle_state(FQN) == "inactive"
    _close_and_stop(ros, node, signal.SIGTERM)


@pytest.mark.parametrize(("state", "sig"), [("unconfigured", signal.SIGTERM), ("active", signal.SIGINT),
                                            pytest.param("inactive", signal.SIGINT, marks=pytest.mark.slow),
                                            pytest.param("active", signal.SIGTERM, marks=pytest.mark.slow)])
def test_signal_in_any_state_stops_cleanly(ros, domain_id, tmp_path, state, sig):
    bag = tmp_path / "bag"
    node = _managed(ros, domain_id, ["-p", f"record:={bag}"], tmp_path / "node.log")
    probe = ros.probe(domain_id, bases=("/lc",), listen=(), diagnostics=False, name="lifecycle_sig")
    assert probe.lifecycle_state(FQN, timeout=30.0) == "unconfigured"
    for transition in {"unconfigured": (), "inactive": ("configure",),
                       "active": ("configure", "activate")}[state]:
        assert probe.change_state(transition, FQN)
    assert probe.lifecycle_state(FQN) == state
    time.sleep(0.5)
    _close_and_stop(ros, node, sig)
    if state == "unconfigured":
        assert not bag.exists()
    else:
        counts = _bag_counts(bag)                               # closed by the ordered stop
        assert (counts.get("/lc/contractile_force", 0) > 0) == (state == "active")


@pytest.mark.slow
def test_group_node_transitions(ros, domain_id, tmp_path):
    """The group node, managed: a bad per-muscle parameter fails configure (node up), fixed while
    unconfigured; configure (inactive: quiet), activate (statics), deactivate (quiet), activate
    (continues), shutdown (bag closed and readable, every tick once); SIGINT exits 0."""
    bag = tmp_path / "group"
    log = tmp_path / "group.log"
    fqn = "/g/muscles"
    args = ["-r", "__ns:=/g", "-r", "__node:=muscles", "-p", "muscles:=[a,b]", "-p", "a.form:=M9_X",
            "-p", "b.form:=M2_I_B1", "-p", f"record:={bag}", "-p", "diagnostics_rate_hz:=5.0"]
    node = ros.node(domain_id, args, module="muscle_ros.group", extra_args=["--managed"],
                    log_path=str(log))
    probe = ros.group_probe(domain_id, "/g", listen=("state", "applied_input"), name="group_lifecycle")
    lc = probe.probe
    p_zew, act = [10.0, 10.0], [0.0, 0.0]

    def quiet(seconds: float) -> int:
        before = {r: len(v) for r, v in probe.received.items()} | {"d": lc.count("/diagnostics")}
        time.sleep(seconds)
        return sum(len(v) - before[r] for r, v in probe.received.items()) + lc.count("/diagnostics") - before["d"]

    def last(r: str):
        from rclpy.serialization import deserialize_message

        return deserialize_message(probe.received[r][-1].data, probe.types[r])

    assert lc.lifecycle_state(fqn, timeout=60.0) == "unconfigured"
    assert not lc.change_state("configure", fqn)
    assert lc.lifecycle_state(fqn) == "unconfigured" and node.alive()
    assert "configure failed: parameter 'a.form'" in log.read_text() or \
        "configure failed: parameter 'form'" in log.read_text(), log.read_text()
    assert lc.set_parameters({"a.form": "M1_I_A1"}, fqn).results[0].successful
    assert lc.change_state("configure", fqn) and lc.lifecycle_state(fqn) == "inactive"
    assert bag.exists()
    end = time.monotonic() + 20.0
    while not all(p.get_subscription_count() > 0 for p in probe.pubs.values()) and time.monotonic() < end:
        time.sleep(0.05)
    hold(probe, {"external_force": p_zew, "activation": act}, 0.3)
    assert quiet(1.0) == 0

    assert lc.change_state("activate", fqn)
    hold(probe, {"external_force": p_zew, "activation": act}, 2.5)
    state = last("state")
    assert list(state.name) == ["a", "b"]
    for i, f in enumerate(("M1_I_A1", "M2_I_B1")):
        assert state.effort[i] == pytest.approx(-10.0, rel=1e-3)
        x0 = -10.0 * sum(1.0 / k for k in form(f).stiffness)
        assert state.position[i] == pytest.approx(x0, rel=1e-3)
    x0_static = list(state.position)

    assert lc.change_state("deactivate", fqn) and lc.lifecycle_state(fqn) == "inactive"
    time.sleep(0.3)
    assert quiet(1.0) == 0
    n_state = len(probe.received["state"])

    assert lc.change_state("activate", fqn)
    end = time.monotonic() + 20.0
    while len(probe.received["state"]) < n_state + 50 and time.monotonic() < end:
        time.sleep(0.02)
    from rclpy.serialization import deserialize_message

    resumed = deserialize_message(probe.received["state"][n_state].data, probe.types["state"])
    assert list(resumed.position) == pytest.approx(x0_static, rel=1e-3)        # not from rest

    assert lc.change_state("shutdown", fqn) and lc.lifecycle_state(fqn) == "finalized"
    time.sleep(0.3)
    assert quiet(0.5) == 0
    steps, stamps = _bag_steps(bag, muscles=2)
    assert np.all(steps[0] == 1) and np.all(np.diff(steps, axis=0) == 1)
    assert np.sum(np.diff(stamps) > 1_000_000_000) == 1                     # the one pause
    assert len(steps) >= len(probe.received["applied_input"]) > 0
    assert node.alive()
    _close_and_stop(ros, node, signal.SIGINT)
    # (rosbags 0.10 refuses to decode the group's applied_input / origin_force JointStates, which
    # rclpy serialises to the same bytes: "CDR message size mismatch"; reported, not this test's subject)
