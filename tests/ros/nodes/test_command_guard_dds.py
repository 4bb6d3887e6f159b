"""command_publishers over real DDS: a node that lists who may command it refuses the commands
of a topic while another node publishes on it, says so (log, /diagnostics at ERROR, the bag's
``events``) and follows its controller again when the stranger has left."""

from __future__ import annotations

import threading
import time

import pytest

pytest.importorskip("rclpy")

from rclpy.serialization import deserialize_message

pytestmark = [pytest.mark.ros, pytest.mark.slow]

ERROR = "2"


class Streamer:
    """Publish ``value`` on ``topic`` of a probe at ~200 Hz from a thread until stopped."""

    def __init__(self, probe, topic: str, value: float) -> None:
        self.probe, self.topic, self.value = probe, topic, value
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            self.probe.publish(self.topic, self.value)
            time.sleep(0.005)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)


def _applied_forces(probe, since_ns: int = 0) -> list[float]:
    return [float(m.position[0]) for _t, m in probe.messages("applied_input", since_ns)]


def _wait(cond, timeout: float, what: str) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return
        time.sleep(0.05)
    raise AssertionError(f"not within {timeout} s: {what}")


def test_stranger_on_a_command_topic_is_refused_reported_and_recorded(ros, tmp_path):
    from muscle_ros.recording import BagReader
    from muscle_ros.clients.probe import Probe
    from rcl_interfaces.msg import Log

    domain = ros.domain()
    bag = tmp_path / "guarded"
    node = ros.node(domain, ["-r", "__node:=muscle", "-p", "command_publishers:=[/bar_ctl]",
                             "-p", f"record:={bag}", "-p", "diagnostics_rate_hz:=5.0"])
    ctl = ros.probe(domain, name="bar_ctl", listen=["applied_input"])
    ctl.wait_connected(timeout=60)
    bar = Streamer(ctl, "external_force", 10.0)
    intruder = None
    try:
        _wait(lambda: 10.0 in _applied_forces(ctl)[-50:], 30, "the node applies /bar_ctl's 10 N")
        # the stranger: publishes 99 N from the moment its publisher exists (no waiting for a match)
        intruder = Probe(domain, name="intruder", diagnostics=False, listen=[])     # closed here, not by ros
        t_in = time.time_ns()
        bad = Streamer(intruder, "external_force", 99.0)
        _wait(lambda: any(d["_level"] == ERROR and "/intruder" in d.get("command_strangers", "")
                          for d in ctl.diagnostics("/muscle")), 30, "/diagnostics names /intruder at ERROR")
        time.sleep(1.0)                                   # the stranger keeps publishing for a while
        during = _applied_forces(ctl, t_in)
        bad.stop()
        intruder.close()
        intruder = None
        t_out = time.time_ns()
        bar.value = 12.0                                  # /bar_ctl's new command, to be followed again
        _wait(lambda: 12.0 in _applied_forces(ctl, t_out), 30, "after /intruder left the node follows /bar_ctl")
        _wait(lambda: any(d.get("command_strangers") == "" and "not in command_publishers" not in d["_message"]
                          for d in ctl.diagnostics("/muscle")[-3:]), 30, "diagnostics clear after it left")
    finally:
        bar.stop()
        if intruder is not None:
            intruder.close()
    forces = _applied_forces(ctl)
    assert 99.0 not in forces, "a tick applied the stranger's 99 N"
    assert during and set(during) <= {10.0}, set(during)          # held /bar_ctl's last value meanwhile
    err = [d for d in ctl.diagnostics("/muscle") if "/intruder" in d.get("command_strangers", "")]
    assert err and all(d["_level"] == ERROR for d in err)
    d = err[-1]
    assert "/intruder@" in d["_message"] and "/external_force" in d["command_strangers"]
    assert len(d["command_stranger_gids"].split(",")[0]) == 32                     # 16-byte GID, hex
    assert int(d["command_strangers_seen"]) >= 1 and int(d["command_refused_samples"]) > 0
    assert d["command_publishers"] == "/bar_ctl"
    assert ros.close() == [0]
    log = node.output
    appeared = [ln for ln in log.splitlines() if "stranger_appeared" in ln and "/intruder" in ln]
    assert appeared and all("[ERROR]" in ln and "gid=" in ln for ln in appeared), log
    topics = {ln.split("topic=")[1].split()[0] for ln in appeared}
    assert len(appeared) == len(topics), "ERROR logged more than once per topic"
    assert any("stranger_left" in ln and "/intruder" in ln for ln in log.splitlines()), log
    # the bag: one appeared (ERROR) and one left (INFO) event per topic the stranger was on
    r = BagReader(bag)
    events = [deserialize_message(m.data, Log) for m in r.messages(["/events"])]
    assert r.types["/events"] == "rcl_interfaces/msg/Log"
    kinds = [(e.function, e.msg.split("topic=")[1].split()[0]) for e in events if "/intruder" in e.msg]
    assert sorted(t for k, t in kinds if k == "stranger_appeared") == sorted(topics)
    assert sorted(t for k, t in kinds if k == "stranger_left") == sorted(topics)
    assert all(e.level == (Log.ERROR if e.function == "stranger_appeared" else Log.INFO) for e in events)
    from rosbags.highlevel import AnyReader                     # an independent reader decodes them too
    with AnyReader([bag]) as ar:
        conns = [c for c in ar.connections if c.topic == "/events"]
        msgs = [ar.deserialize(raw, c.msgtype).msg for c, _t, raw in ar.messages(connections=conns)]
    assert msgs == [e.msg for e in events]


def test_without_command_publishers_anyone_commands(ros):
    """The default (empty list): today's behaviour, a second publisher is obeyed."""
    domain = ros.domain()
    ros.node(domain, ["-r", "__node:=muscle", "-p", "diagnostics_rate_hz:=5.0"])
    ctl = ros.probe(domain, name="bar_ctl", listen=["applied_input"])
    ctl.wait_connected(timeout=60)
    other = ros.probe(domain, name="intruder", diagnostics=False, listen=[])
    s = Streamer(other, "external_force", 99.0)
    try:
        _wait(lambda: 99.0 in _applied_forces(ctl)[-50:], 30, "the node applies the other node's 99 N")
        _wait(lambda: bool(ctl.diagnostics("/muscle")), 30, "diagnostics")
    finally:
        s.stop()
    d = ctl.diagnostics("/muscle")[-1]
    assert d["command_publishers"] == "" and "command_strangers" not in d


def test_group_node_refuses_a_stranger_on_its_array_and_per_muscle_topics(ros, tmp_path):
    """The group node: /intruder on muscles/external_force and on a/external_force (per-muscle
    topics) — neither is applied, the group status names both at ERROR, /bar_ctl is followed again."""
    from muscle_ros.clients.group_probe import GroupProbe

    domain = ros.domain()
    ros.node(domain, ["-r", "__ns:=/g", "-r", "__node:=muscles", "-p", "muscles:=[a,b]",
                      "-p", "per_muscle_topics:=true", "-p", "command_publishers:=[/bar_ctl]",
                      "-p", "diagnostics_rate_hz:=5.0", "-p", f"record:={tmp_path / 'gbag'}"],
             module="muscle_ros.group")
    ctl = ros.group_probe(domain, "/g", listen=("applied_input",), name="bar_ctl")
    ctl.wait_connected(timeout=120)

    def forces(since_ns: int = 0) -> list[tuple[float, float]]:
        # each muscle's external_force by its name (the layout has grown: excitation is a sixth column)
        return [(float(m.position[list(m.name).index("a/external_force")]),
                 float(m.position[list(m.name).index("b/external_force")]))
                for t, m in ctl.messages("applied_input") if t >= since_ns]

    def group_status() -> list[dict[str, str]]:
        return ctl.statuses("/g/muscles: muscle group")

    stop = threading.Event()
    cmd = [10.0, 10.0]

    def stream() -> None:
        while not stop.is_set():
            ctl.publish("external_force", cmd)
            time.sleep(0.005)

    th = threading.Thread(target=stream, daemon=True)
    th.start()
    intruder = None
    try:
        _wait(lambda: (10.0, 10.0) in forces()[-50:], 30, "the group applies /bar_ctl's 10 N")
        intruder = GroupProbe(domain, "/g", listen=(), muscle_bases=("/g/a",), muscle_listen=(), name="intruder")
        t_in = time.time_ns()
        end = time.monotonic() + 30
        seen = False
        while time.monotonic() < end and not seen:
            intruder.publish("external_force", [99.0, 99.0])
            intruder.probe.publish("/g/a/external_force", 99.0)
            seen = any(d["_level"] == ERROR and "/intruder@/g/muscles/external_force" in d.get("command_strangers", "")
                       and "/intruder@/g/a/external_force" in d.get("command_strangers", "") for d in group_status())
            time.sleep(0.005)
        assert seen, group_status()[-1:]
        during = forces(t_in)
        intruder.close()
        intruder = None
        t_out = time.time_ns()
        cmd[:] = [12.0, 11.0]
        _wait(lambda: (12.0, 11.0) in forces(t_out), 30, "after /intruder left the group follows /bar_ctl")
    finally:
        stop.set()
        th.join(timeout=5)
        if intruder is not None:
            intruder.close()
    assert all(99.0 not in f for f in forces()), "a tick applied the stranger's 99 N"
    assert during and set(during) <= {(10.0, 10.0)}
    d = [s for s in group_status() if "/intruder" in s.get("command_strangers", "")][-1]
    assert d["_level"] == ERROR and "/intruder@" in d["_message"]
    assert ros.close() == [0]
    from muscle_ros.recording import BagReader
    from rcl_interfaces.msg import Log

    events = [deserialize_message(m.data, Log) for m in BagReader(tmp_path / "gbag").messages(["/g/events"])]
    topics = {e.msg.split("topic=")[1].split()[0] for e in events if e.function == "stranger_appeared"}
    assert {"/g/muscles/external_force", "/g/a/external_force"} <= topics
    assert topics == {e.msg.split("topic=")[1].split()[0] for e in events if e.function == "stranger_left"}


def test_joint_space_node_refuses_a_stranger_on_joint_states(ros):
    """/joint_states is a command input of a joint-space muscle: a stranger's angle is not applied."""
    from sensor_msgs.msg import JointState

    from muscle_ros.model.joints import JointMuscle, MomentArm
    from muscle_ros.clients.probe import WRITER_QOS, Probe

    domain = ros.domain()
    ros.node(domain, ["-r", "__node:=muscle", "-p", "joint:=elbow", "-p", "moment_arm:=0.02",
                      "-p", "drive:=displacement", "-p", "command_publishers:=[/bar_ctl]",
                      "-p", "diagnostics_rate_hz:=5.0"])
    ctl = ros.probe(domain, name="bar_ctl", listen=["applied_input"])
    x0 = JointMuscle("elbow", MomentArm((0.02,)), 0.0).x0
    good, bad = x0(0.1), x0(0.5)
    assert abs(good - bad) > 1e-3

    def publisher(probe):
        return probe.node.create_publisher(JointState, "/joint_states", WRITER_QOS)

    def angle(pub, q: float) -> None:
        pub.publish(JointState(name=["elbow"], position=[q]))

    def x_cmds(since_ns: int = 0) -> list[float]:
        return [float(m.position[2]) for _t, m in ctl.messages("applied_input", since_ns)]

    mine = publisher(ctl)
    _wait(lambda: (angle(mine, 0.1), any(abs(x - good) < 1e-12 for x in x_cmds()[-20:]))[1], 60,
          "the node applies /bar_ctl's angle")
    intruder = Probe(domain, name="intruder", diagnostics=False, listen=[])
    try:
        theirs = publisher(intruder)
        t_in = time.time_ns()
        end = time.monotonic() + 30
        seen = False
        while time.monotonic() < end and not seen:
            angle(theirs, 0.5)
            angle(mine, 0.1)
            seen = any(d["_level"] == ERROR and "/intruder@/joint_states" in d.get("command_strangers", "")
                       for d in ctl.diagnostics("/muscle"))
            time.sleep(0.005)
        assert seen
        during = x_cmds(t_in)
    finally:
        intruder.close()
    assert during and all(abs(x - good) < 1e-12 for x in during), sorted(set(during))
    assert all(abs(x - bad) > 1e-6 for x in x_cmds())
