"""The muscle node as a real process over real DDS: statics, run-time drive, reset, offline equality."""

from __future__ import annotations

import signal
import time

import numpy as np
import pytest

pytest.importorskip("rclpy")

from muscle_ros.model import Drive, form, make_stepper
from ros_support import hold
from muscle_ros.clients.probe import Probe

pytestmark = [pytest.mark.ros]

def _stamp(m) -> int:
    return m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec


@pytest.fixture()
def node_and_probe(ros, domain_id):
    node = ros.node(domain_id, ["-r", "__ns:=/t", "-r", "__node:=arm"])
    probe = ros.probe(domain_id, bases=("/t",), name="test_probe")
    probe.wait_connected(timeout=20.0)
    yield node, probe
    assert ros.close() == [0], node.output


def _wait_applied(probe: Probe, pred, timeout: float = 5.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        for _t, m in reversed(probe.messages("/t/applied_input")[-200:]):
            if pred(m.position):
                return m
        time.sleep(0.02)
    raise AssertionError("no applied_input matched within the timeout")


@pytest.mark.slow
def test_statics_drive_switch_reset_and_offline_equality(node_and_probe):
    node, probe = node_and_probe
    chain = form("M1_I_A1")
    compliance = sum(1.0 / k for k in chain.stiffness)
    p = np.array(chain.internal_force_weights())  # P_j at a = 1
    x0_static = -10.0 * compliance
    pk_static = -float(np.sum(p / np.array(chain.stiffness))) / compliance

    # start from rest so every tick from here on can be re-simulated
    assert probe.call_reset("/t/arm").success
    _wait_applied(probe, lambda pos: pos[4] == 1.0)
    # force drive: P_zew = 10 N, a = 0 for 2.3 s
    hold(probe, {"external_force": 10.0, "activation": 0.0}, 2.3, "/t/")
    # displacement drive at run time; the state carries over
    res = probe.set_parameters({"drive": "displacement"}, "/t/arm")
    assert res.results[0].successful, res.results[0].reason
    hold(probe, {"insertion_displacement": 0.0, "activation": 1.0}, 2.3, "/t/")
    bad = probe.set_parameters({"drive": "sideways"}, "/t/arm")
    assert not bad.results[0].successful and "force, displacement" in bad.results[0].reason
    ro = probe.set_parameters({"form": "M2_I_A1"}, "/t/arm")
    assert not ro.results[0].successful and "read-only" in ro.results[0].reason
    # reset: back to rest, step index restarts
    assert probe.call_reset("/t/arm").success
    hold(probe, {"activation": 0.0}, 0.3, "/t/")
    time.sleep(0.1)

    applied = sorted(probe.messages("/t/applied_input"), key=lambda r: _stamp(r[1]))
    rows = [(_stamp(m), np.array(m.position)) for _t, m in applied]
    # start at the first explicit reset: the probe may also have seen the node's own first
    # tick (step 1 at start-up) when discovery was quick; the last step 1 is the final reset
    ones = [i for i, (_s, pos) in enumerate(rows) if pos[4] == 1.0]
    assert len(ones) >= 2, ones
    rows = rows[ones[-2]:]
    steps = np.array([pos[4] for _s, pos in rows])
    # contiguous: +1 per tick except the reset (back to 1) - no tick lost or repeated
    jumps = np.diff(steps)
    assert np.all((jumps == 1) | (steps[1:] == 1)), np.unique(jumps)
    assert np.sum(steps == 1) == 2
    stamps = np.array([s for s, _ in rows])
    # stamps on the 1 ms grid: one period apart, except a tick the loop could not catch up
    # under load (skipped, a gap of whole periods; the step index stays contiguous)
    gaps = np.diff(stamps)
    assert np.all(gaps % 1_000_000 == 0) and np.all(gaps > 0), np.unique(gaps)
    assert np.sum(gaps != 1_000_000) <= 0.01 * len(gaps), np.unique(gaps)

    # offline re-run over the applied inputs, tick by tick
    pts = {_stamp(m): m for _t, m in probe.messages("/t/surface_points")}
    cf = {_stamp(m): m.wrench.force.x for _t, m in probe.messages("/t/contractile_force")}
    of = {_stamp(m): m.wrench.force.x for _t, m in probe.messages("/t/origin_force")}
    st = make_stepper(chain, "des", 1000.0)
    compared = 0
    force_x0, disp_pk = [], []
    segment = 0
    for stamp, pos in rows:
        if pos[4] == 1.0:
            st.reset()
            segment += 1
        drive = Drive.FORCE if pos[3] == 0.0 else Drive.DISPLACEMENT
        st.step(pos[0], pos[1], pos[2], drive)
        assert st.steps == int(pos[4])
        if stamp in pts:
            m = pts[stamp]
            assert np.array_equal(np.array(m.position), st.x)
            assert np.array_equal(np.array(m.velocity), st.v)
            assert np.array_equal(np.array(m.effort), st.element_force)
            assert cf[stamp] == st.p_kurcz and of[stamp] == st.f_origin
            compared += 1
        if segment == 1 and drive is Drive.FORCE and pos[0] == 10.0 and pos[1] == 0.0:
            force_x0.append(st.x[0])
        if segment == 1 and drive is Drive.DISPLACEMENT and pos[1] == 1.0 and pos[2] == 0.0:
            disp_pk.append(st.p_kurcz)
    assert compared >= 0.99 * len(rows)
    # statics within 0.1 % after 2 s of the inputs being applied
    assert len(force_x0) > 2100 and len(disp_pk) > 2100
    assert abs(force_x0[2000] - x0_static) <= 1e-3 * abs(x0_static)
    assert abs(force_x0[-1] - x0_static) <= 1e-3 * abs(x0_static)
    assert abs(disp_pk[2000] - pk_static) <= 1e-3 * abs(pk_static)
    assert abs(disp_pk[-1] - pk_static) <= 1e-3 * abs(pk_static)

    diags = probe.diagnostics("/t/arm")
    assert diags, "no diagnostics received"
    last = diags[-1]
    assert last["solver"] == "des" and last["form"] == "M1_I_A1" and last["drive"] == "displacement"
    assert int(last["resets"]) >= 1 and float(last["rate_hz_achieved"]) > 900.0


def test_sigterm_ends_cleanly(ros, domain_id):
    node = ros.node(domain_id, ["-p", "rate_hz:=500"])
    # up and ticking (its signal handlers are in place from the start of run_node, but Python's
    # imports alone may take seconds on a loaded machine: a fixed sleep is not enough)
    ros.probe(domain_id, listen=("applied_input",), diagnostics=False, name="sigterm_probe").wait_connected(60.0)
    time.sleep(0.5)
    assert node.alive(), node.output
    rc = node.stop(signal.SIGTERM)
    assert rc == 0, node.output
    assert "Traceback" not in node.output
