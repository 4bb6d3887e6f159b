"""The ``lengths`` outputs over real DDS: force-drive statics against the closed form (single node
and group), every message equal to the parts computed offline from the same tick's outputs, a chain
without geometry left out of the group's lengths, per-muscle lengths."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("rclpy")

from muscle_ros.model import form
from ros_support import hold

pytestmark = [pytest.mark.ros, pytest.mark.slow]

P_ZEW = 10.0


def _stamp(m) -> int:
    return m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec


def _closed_form_mt(chain) -> float:
    """Force drive, a = 0: x_0 = -P_zew * sum 1/K_j, so L_mt - x_0."""
    return 0.328 + P_ZEW * sum(1.0 / k for k in chain.stiffness)


def _offline(x, v, f, pk) -> tuple[list[float], list[float], list[float]]:
    """The parts from one tick's surface_points and P_kurcz, written out independently of model.lengths."""
    n = len(x)
    l_mt, l_b = 0.328, 0.211986
    pos = [l_mt - x[0], l_b + (x[n - 1] - x[1]), (l_mt - l_b) + (x[1] - x[0]) - x[n - 1]]
    vel = [-v[0], v[n - 1] - v[1], (v[1] - v[0]) - v[n - 1]]
    eff = [pk, float(np.add.reduce(np.asarray(f[1:n - 1]))) / (n - 2), (f[0] + f[n - 1]) / 2.0]
    return pos, vel, eff


def test_single_node_lengths_statics_and_every_tick(ros, domain_id):
    ros.node(domain_id, ["-r", "__ns:=/len", "-r", "__node:=m"])
    probe = ros.probe(domain_id, bases=("/len",), listen=("lengths", "surface_points", "contractile_force"),
                      name="lengths_probe")
    probe.wait_connected(timeout=30.0)
    assert probe.call_reset("/len/m").success
    hold(probe, {"external_force": P_ZEW, "activation": 0.0}, 3.5, "/len/")
    lengths = {_stamp(m): m for _t, m in probe.messages("/len/lengths")}
    pts = {_stamp(m): m for _t, m in probe.messages("/len/surface_points")}
    cf = {_stamp(m): m.wrench.force.x for _t, m in probe.messages("/len/contractile_force")}
    assert len(lengths) > 2000
    last = lengths[max(lengths)]
    assert list(last.name) == ["musculotendon", "belly", "tendon"]
    want = _closed_form_mt(form("M1_I_A1"))
    assert abs(last.position[0] - want) <= 1e-9 * want, (last.position[0], want)
    assert last.position[0] == pytest.approx(last.position[1] + last.position[2], rel=1e-14)
    np.testing.assert_allclose(last.effort, -P_ZEW, rtol=1e-9)
    compared = 0
    for s, m in lengths.items():
        if s in pts and s in cf:
            p = pts[s]
            pos, vel, eff = _offline(list(p.position), list(p.velocity), list(p.effort), cf[s])
            assert list(m.position) == pos and list(m.velocity) == vel
            np.testing.assert_allclose(m.effort, eff, rtol=1e-14, atol=1e-14)
            compared += 1
    assert compared >= 0.9 * len(lengths)


BARE = """name: bare
masses: [0.001, 0.1, 0.001]
stiffness: [30000, 900, 30000]
contractile: belly
"""


def test_group_lengths_statics_skip_a_chain_without_geometry(ros, domain_id, tmp_path):
    bare = tmp_path / "bare.yaml"
    bare.write_text(BARE)
    ros.node(domain_id, ["-r", "__ns:=/gl", "-r", "__node:=muscles", "-p", "muscles:=[a,bare,c]",
                         "-p", "per_muscle_topics:=true", "-p", "a.form:=M1_I_A1", "-p", f"bare.form:={bare}",
                         "-p", "c.form:=M3_II_B2"], module="muscle_ros.group")
    probe = ros.group_probe(domain_id, "/gl", listen=("lengths", "state", "applied_input"),
                            muscle_bases=("/gl/c",), muscle_listen=("lengths",))
    probe.wait_connected(timeout=240.0)
    assert probe.probe.call_reset("/gl/muscles").success
    hold(probe, {"external_force": [P_ZEW] * 3, "activation": [0.0] * 3}, 3.5)
    msgs = probe.messages("lengths")
    state = {_stamp(m): m for _t, m in probe.messages("state")}
    last = max((m for _t, m in msgs), key=_stamp)
    assert list(last.name) == [f"{mu}/{p}" for mu in ("a", "c") for p in ("musculotendon", "belly", "tendon")]
    for k, name in enumerate(("M1_I_A1", "M3_II_B2")):
        want = _closed_form_mt(form(name))
        assert abs(last.position[3 * k] - want) <= 1e-9 * want, (name, last.position[3 * k], want)
        np.testing.assert_allclose(last.effort[3 * k:3 * k + 3], -P_ZEW, rtol=1e-9)
    # musculotendon = L_mt - x_0 and its speed = -v_0 of the same tick's state
    st = state[_stamp(last)] if _stamp(last) in state else None
    if st is not None:
        assert last.position[0] == 0.328 - st.position[0] and last.velocity[3] == -st.velocity[2]
    # muscle c's own lengths topic: the same three numbers as its entries in muscles/lengths
    group_by_stamp = {_stamp(m): m for _t, m in msgs}
    own = probe.probe.messages("/gl/c/lengths")
    assert own and list(own[-1][1].name) == ["musculotendon", "belly", "tendon"]
    same = [m for _t, m in own if _stamp(m) in group_by_stamp]
    assert same
    for m in same[-50:]:
        g = group_by_stamp[_stamp(m)]
        assert list(m.position) == list(g.position[3:6]) and list(m.effort) == list(g.effort[3:6])
