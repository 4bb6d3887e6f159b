"""The decision logic of command_publishers (muscle_ros.ros.nodes.command_guard), without DDS."""

from __future__ import annotations

import subprocess
import sys

import pytest

from muscle_ros.ros.nodes.command_guard import UNKNOWN_NODE, CommandGuard, EventKind, Publisher, node_fqn
from muscle_ros.ros.errors import ParameterError
from muscle_ros.ros.engine.params import DEFAULTS, parse_params

CTL = Publisher("/bar_ctl", "aa" * 16)
BAD = Publisher("/intruder", "bb" * 16)
NEW = Publisher(UNKNOWN_NODE, "cc" * 16)       # endpoint seen before its node's name


def guard(grace: float = 2.0) -> CommandGuard:
    return CommandGuard(["/bar_ctl"], {"external_force": "/external_force", "activation": "/activation"},
                        unknown_grace_s=grace)


def test_the_module_is_pure():
    """The decision logic imports no rclpy (testable without DDS)."""
    code = "import sys, muscle_ros.ros.nodes.command_guard; sys.exit('rclpy' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], timeout=60).returncode == 0


def test_nothing_is_admitted_before_the_first_check():
    g = guard()
    assert not g.admits("external_force", 0) and not g.admits("external_force", 1)
    assert g.topics["external_force"].refused == 2


def test_allowed_publisher_is_admitted_until_the_count_changes():
    g = guard()
    assert g.observe("external_force", 1, [CTL], 1, 0.0) == []
    assert g.admits("external_force", 1)
    # a second publisher matched after the check: refused at once, before any graph check
    assert not g.admits("external_force", 2)
    assert g.needs_check("external_force", 2) and not g.needs_check("external_force", 1)
    # the other topic is independent
    assert not g.admits("activation", 1)


def test_a_stranger_blocks_the_topic_is_reported_once_and_resumes_when_it_leaves():
    g = guard()
    g.observe("external_force", 1, [CTL], 1, 0.0)
    ev = g.observe("external_force", 2, [CTL, BAD], 2, 1.0)
    assert [(e.kind, e.node, e.topic, e.gid) for e in ev] == [(EventKind.APPEARED, "/intruder", "/external_force",
                                                                  BAD.gid)]
    assert "node=/intruder" in ev[0].text() and f"gid={BAD.gid}" in ev[0].text()
    assert not g.admits("external_force", 2) and not g.admits("external_force", 1)
    assert g.observe("external_force", 2, [CTL, BAD], 2, 1.1) == []          # still there: no second report
    assert g.strangers() == (("/external_force", BAD),) and g.summary() == "/intruder@/external_force"
    assert g.blocked_topics() == ("/external_force", "/activation")
    ev = g.observe("external_force", 1, [CTL], 1, 2.0)
    assert [(e.kind, e.node) for e in ev] == [(EventKind.LEFT, "/intruder")]
    assert g.admits("external_force", 1) and g.strangers() == ()
    assert (g.appeared, g.left) == (1, 1) and g.refused() == 2


def test_an_unnamed_publisher_blocks_at_once_and_is_reported_only_after_the_grace():
    g = guard(grace=2.0)
    g.observe("external_force", 1, [CTL], 1, 0.0)
    assert g.observe("external_force", 2, [CTL, NEW], 2, 1.0) == []
    assert not g.admits("external_force", 2)
    assert g.needs_check("external_force", 2)                      # keep looking until it is named
    # named as an allowed node: admitted, never reported
    assert g.observe("external_force", 2, [CTL, Publisher("/bar_ctl", NEW.gid)], 2, 1.5) == []
    assert g.admits("external_force", 2)
    # another one that stays unnamed: a stranger after the grace, then named
    nm = Publisher(UNKNOWN_NODE, "dd" * 16)
    assert g.observe("external_force", 3, [CTL, CTL, nm], 3, 3.0) == []
    ev = g.observe("external_force", 3, [CTL, CTL, nm], 3, 5.0)
    assert [(e.kind, e.node) for e in ev] == [(EventKind.APPEARED, UNKNOWN_NODE)]
    ev = g.observe("external_force", 3, [CTL, CTL, Publisher("/intruder", nm.gid)], 3, 5.1)
    assert [(e.kind, e.node) for e in ev] == [(EventKind.APPEARED, "/intruder")]
    assert g.appeared == 1                                          # one stranger, named late


def test_a_check_that_raced_a_graph_change_vets_nothing():
    g = guard()
    g.observe("external_force", 1, [CTL], 2, 0.0)                   # count changed during the look-up
    assert not g.admits("external_force", 1) and not g.admits("external_force", 2)
    g.observe("external_force", 2, [CTL], 2, 0.1)                   # matched 2, graph lists 1: unknown one
    assert not g.admits("external_force", 2)
    g.observe("external_force", 1, [CTL], 1, 0.2)
    assert g.admits("external_force", 1)


def test_no_guard_without_allowed_nodes():
    with pytest.raises(ValueError, match="empty command_publishers"):
        CommandGuard([], {"external_force": "/external_force"})


def test_node_fqn():
    assert node_fqn("/", "bar_ctl") == "/bar_ctl" and node_fqn("/arm", "ctl") == "/arm/ctl"
    assert node_fqn("/arm/", "ctl") == "/arm/ctl"


def test_command_publishers_parameter():
    assert DEFAULTS.command_publishers == ()
    assert parse_params({"command_publishers": ["/bar_ctl", "/arm/ctl"]}).command_publishers == ("/bar_ctl",
                                                                                                  "/arm/ctl")
    assert parse_params({"command_publishers": []}).command_publishers == ()
    for bad in ("/bar_ctl", ["bar_ctl"], ["/bar ctl"], ["/arm/"], [3], None):
        with pytest.raises(ParameterError, match="command_publishers"):
            parse_params({"command_publishers": bad})


def test_event_message_for_the_bag():
    pytest.importorskip("rclpy")
    from rcl_interfaces.msg import Log

    from muscle_ros.ros.nodes.command_guard import StrangerEvent
    from muscle_ros.ros.nodes.command_watch import EVENTS, event_log, recorded_type

    assert recorded_type(EVENTS) == "rcl_interfaces/msg/Log"
    ev = StrangerEvent(EventKind.APPEARED, "/external_force", "/intruder", BAD.gid, 3.0)
    m = event_log(ev, "muscle", 1_700_000_000_123_456_789)
    assert (m.stamp.sec, m.stamp.nanosec, m.level, m.name, m.function) == (1_700_000_000, 123_456_789, Log.ERROR,
                                                                           "muscle", "stranger_appeared")
    assert m.msg == ev.text()
    left = event_log(StrangerEvent(EventKind.LEFT, "/external_force", "/intruder", BAD.gid, 4.0), "muscle", 0)
    assert left.level == Log.INFO and left.msg.startswith("stranger_left: node=/intruder")
