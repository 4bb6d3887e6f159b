"""Node parameters: validation (pure), bad values stop start-up, ROS-standard remaps and params files."""

from __future__ import annotations

import os
from itertools import pairwise
import time

import pytest

from muscle_ros.model import Drive, Solver
from muscle_ros.ros.errors import ParameterError
from muscle_ros.ros.engine.params import DEFAULTS, LoopKind, RtAuto, TopicScope, build_chain, parse_params


def test_defaults_match_the_contract_docs():
    assert DEFAULTS.form == "M1_I_A1" and DEFAULTS.solver is Solver.DES
    assert DEFAULTS.drive is Drive.FORCE and DEFAULTS.rate_hz == 1000.0
    assert DEFAULTS.max_internal_force is RtAuto.AUTO and DEFAULTS.record == ""
    assert DEFAULTS.loop is LoopKind.THREAD and DEFAULTS.topic_scope is TopicScope.RELATIVE


@pytest.mark.parametrize("name,value,allowed", [
    ("solver", "rk4", "des, ide"),
    ("drive", "sideways", "force, displacement"),
    ("rate_hz", 0, "> 0"),
    ("rate_hz", -5.0, "> 0"),
    ("rate_hz", float("nan"), "> 0"),
    ("rate_hz", "fast", "> 0"),
    ("rate_hz", True, "> 0"),
    ("loop", "spin", "thread, timer, events"),
    ("max_internal_force", -1.0, ">= 0"),
    ("topic_scope", "global", "relative, private"),
    ("realtime_priority", 120, "0 (off) .. 99"),
    ("realtime_priority", "fast", "auto or an integer 0 (off) .. 99"),
    ("cpu_dma_latency_us", -2, "-1 (leave the system alone)"),
    ("cpu_dma_latency_us", 2.5, "-1 (leave the system alone)"),
])
def test_bad_values_name_the_parameter_and_allowed_values(name, value, allowed):
    with pytest.raises(ParameterError) as exc:
        parse_params({name: value})
    assert f"parameter '{name}'" in str(exc.value) and allowed in str(exc.value)


def test_realtime_priority_auto_by_default_and_explicit_values():
    from muscle_ros.ros.engine.params import AUTO_RT_PRIORITY, RtAuto
    from muscle_ros.ros.runtime.realtime import requested_priority

    assert DEFAULTS.realtime_priority is RtAuto.AUTO and DEFAULTS.as_ros()["realtime_priority"] == "auto"
    assert requested_priority(DEFAULTS) == AUTO_RT_PRIORITY
    assert parse_params({"realtime_priority": "AUTO"}).realtime_priority is RtAuto.AUTO
    assert requested_priority(parse_params({"realtime_priority": 0})) == 0
    assert requested_priority(parse_params({"realtime_priority": 35.0})) == 35
    assert DEFAULTS.cpu_dma_latency_us is RtAuto.AUTO and DEFAULTS.as_ros()["cpu_dma_latency_us"] == "auto"
    assert parse_params({"cpu_dma_latency_us": 0}).cpu_dma_latency_us == 0
    assert parse_params({"cpu_dma_latency_us": -1}).cpu_dma_latency_us == -1


def test_cpu_latency_request_reports_an_unopenable_device(monkeypatch):
    from muscle_ros.ros.runtime import realtime

    monkeypatch.setattr(realtime, "_DMA_LATENCY", "/proc/no/such/cpu_dma_latency")
    req = realtime.CpuLatencyRequest(0)
    assert not req.active and "/proc/no/such/cpu_dma_latency" in req.error
    req.close()


def test_lifting_threads_needs_permission_or_changes_them():
    import threading

    from muscle_ros.ros.runtime.realtime import lift_process_threads

    done = threading.Event()
    t = threading.Thread(target=done.wait)
    t.start()
    try:
        tid = t.native_id
        assert tid is not None
        skip = frozenset(int(x) for x in os.listdir("/proc/self/task")) - {tid}
        n = lift_process_threads(1, skip)
        policy = os.sched_getscheduler(tid)
        if n:
            os.sched_setscheduler(tid, os.SCHED_OTHER, os.sched_param(0))   # undo
        assert n in (0, 1) and policy == (os.SCHED_FIFO if n else os.SCHED_OTHER)
        if os.geteuid() == 0:
            assert n == 1           # root may: the thread was lifted
    finally:
        done.set()
        t.join()


def test_form_accepts_names_and_chain_yaml(tmp_path):
    chain = build_chain(parse_params({"form": "M2_II_B3", "max_internal_force": 30.0}))
    assert chain.name == "M2_II_B3" and chain.max_internal_force == 30.0
    y = tmp_path / "two.yaml"
    y.write_text("name: two\nmasses: [0.001, 0.1]\nstiffness: [30000, 5000]\ncontractile: [0]\n")
    custom = build_chain(parse_params({"form": str(y)}))
    assert custom.n == 2 and custom.name == "two"
    # max_internal_force auto (the default): the chain's own F_max; a number overrides it
    y.write_text("name: two\nmasses: [0.001, 0.1]\nstiffness: [30000, 5000]\ncontractile: [0]\n"
                 "max_internal_force: 25\n")
    assert build_chain(parse_params({"form": str(y)})).max_internal_force == 25.0
    assert build_chain(parse_params({"form": str(y), "max_internal_force": "auto"})).max_internal_force == 25.0
    assert build_chain(parse_params({"form": str(y), "max_internal_force": 12.0})).max_internal_force == 12.0
    assert build_chain(parse_params({"form": "M1_I_A1"})).max_internal_force == 20.0
    with pytest.raises(ParameterError, match="parameter 'form'.*M{1,2,3}"):
        build_chain(parse_params({"form": "M9_I_A1"}))
    with pytest.raises(ParameterError, match="parameter 'form'"):
        build_chain(parse_params({"form": str(tmp_path / "missing.yaml")}))


# -- real processes -------------------------------------------------------------------------
rclpy = pytest.importorskip("rclpy")


@pytest.mark.slow
@pytest.mark.ros
def test_bad_parameters_stop_start_up_with_exit_2(ros, domain_id):
    cases = {("-p", "form:=M9_I_A1"): "'form'", ("-p", "rate_hz:=0.0"): "'rate_hz'",
             ("-p", "solver:=rk4"): "des, ide", ("-p", "drive:=x"): "force, displacement",
             ("-p", "record:=/proc/no/such/bag"): "'record'"}
    procs = {args: ros.node(domain_id, list(args)) for args in cases}   # in parallel: ~1 s each
    for args, needle in cases.items():
        rc = _wait(procs[args])
        assert rc == 2, (args, procs[args].output)
        assert needle in procs[args].output, procs[args].output
        assert "Traceback" not in procs[args].output


def _wait(node, timeout: float = 30.0) -> int:
    end = time.monotonic() + timeout
    while node.alive() and time.monotonic() < end:
        time.sleep(0.05)
    return node.stop(timeout=5)


@pytest.mark.ros
def test_remaps_params_file_and_cli_entry(ros, domain_id, tmp_path):
    params = tmp_path / "p.yaml"
    params.write_text("/**:\n  ros__parameters:\n    rate_hz: 500\n    topic_scope: private\n"
                      "/lab/flexor:\n  ros__parameters:\n    form: M2_I_A1\n    solver: ide\n")
    # through the CLI sub-command, with -r remaps and --params-file as for any ROS 2 node
    node = ros.node(domain_id, ["-r", "__node:=flexor", "-r", "__ns:=/lab", "--params-file", str(params),
                                "-p", "drive:=displacement"],
                   module="muscle_ros", extra_args=["node"])
    probe = ros.probe(domain_id, bases=("/lab/flexor",), name="param_probe")
    probe.wait_connected(timeout=20.0)
    time.sleep(1.2)
    d = probe.diagnostics("/lab/flexor")[-1]
    assert d["form"] == "M2_I_A1" and d["solver"] == "ide" and d["drive"] == "displacement"
    assert float(d["rate_hz_configured"]) == 500.0
    pts = probe.messages("/lab/flexor/surface_points")
    assert list(pts[-1][1].name) == ["x0", "x1", "x2"]
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
              for _t, m in probe.messages("/lab/flexor/applied_input")]
    assert {b - a for a, b in pairwise(stamps)} == {2_000_000}
    (rc,) = ros.close()
    assert rc == 0, node.output


@pytest.mark.slow
@pytest.mark.ros
def test_use_sim_time_ticks_follow_clock(ros, domain_id):
    from builtin_interfaces.msg import Time
    from rosgraph_msgs.msg import Clock


    node = ros.node(domain_id, ["-p", "use_sim_time:=true", "-p", "rate_hz:=100", "-r", "__ns:=/sim"])
    probe = ros.probe(domain_id, bases=("/sim",), name="sim_probe")
    clock_pub = probe.node.create_publisher(Clock, "/clock", 10)
    t = 1000 * 10**9
    end = time.monotonic() + 20
    while probe.count("/sim/applied_input") == 0 and time.monotonic() < end:
        t += 10_000_000
        clock_pub.publish(Clock(clock=Time(sec=t // 10**9, nanosec=t % 10**9)))
        time.sleep(0.01)
    assert probe.count("/sim/applied_input") > 0, "no ticks under /clock"
    # sim time advances 0.5 s in 5 ms steps while wall time goes at ~1/2 speed
    probe.clear()
    for _ in range(100):
        t += 5_000_000
        clock_pub.publish(Clock(clock=Time(sec=t // 10**9, nanosec=t % 10**9)))
        time.sleep(0.01)
    time.sleep(0.3)
    stamps = sorted(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
                    for _t, m in probe.messages("/sim/applied_input"))
    # on the sim clock (its epoch starts at 1000 s; wall-clock stamps would be ~1.8e18 ns), never ahead
    # of it; ticks published before the clear may still arrive after it (a loaded node's backlog:
    # 100 ms behind t_start seen in a full run), so no bound below t_start
    assert stamps and all(1000 * 10**9 < s <= t for s in stamps)
    assert stamps[-1] >= t - 20_000_000                                   # it kept up with /clock
    assert {b - a for a, b in pairwise(stamps)} == {10_000_000}   # every 100 Hz tick, no gaps
    assert len(stamps) >= 45                                             # ~0.5 s of sim time at 100 Hz
    (rc,) = ros.close()
    assert rc == 0, node.output
