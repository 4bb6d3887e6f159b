"""Excitation and first-order activation dynamics over real DDS: the applied activation follows the
exact first-order step tick by tick (0 -> 1 with 0.010 s, 1 -> 0 with 0.040 s), activation messages
are refused and counted, and ``compare`` re-simulates the recorded run bit for bit (a from u, the
muscle from a); a group with one first_order muscle and one without."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

pytest.importorskip("rclpy")

from ros_support import hold

pytestmark = [pytest.mark.ros, pytest.mark.slow]

UP, DOWN = math.exp(-0.001 / 0.010), math.exp(-0.001 / 0.040)


def _applied_rows(bag, suffix="applied_input"):
    from muscle_ros.recording import BagReader
    from muscle_ros.recording.cdr_decode import decode_cdr

    r = BagReader(bag)
    (topic,) = [t for t in r.topics if t.endswith(suffix)]
    msgs = [decode_cdr(m.data, r.topics[topic].msgtype) for m in r.messages([topic])]
    msgs.sort(key=lambda d: d["header"]["stamp"]["sec"] * 10**9 + d["header"]["stamp"]["nanosec"])
    return list(msgs[0]["name"]), np.array([d["position"] for d in msgs])


def _check_steps(a: np.ndarray, u: np.ndarray, steps: np.ndarray) -> tuple[int, int]:
    """Every pair of consecutive ticks (no reset, no lost tick) against the exact first-order step."""
    n_up = n_down = 0
    for k in range(1, len(a)):
        if steps[k] != steps[k - 1] + 1:
            continue
        if u[k] == 1.0 and a[k - 1] < 1.0:
            assert abs((1.0 - a[k]) - (1.0 - a[k - 1]) * UP) <= 1e-12, k
            n_up += 1
        elif u[k] == 0.0 and a[k - 1] > 0.0:
            assert abs(a[k] - a[k - 1] * DOWN) <= 1e-12, k
            n_down += 1
    return n_up, n_down


def test_excitation_steps_follow_the_time_constants_and_compare_is_exact(ros, domain_id, tmp_path):
    bag = tmp_path / "exc"
    node = ros.node(domain_id, ["-r", "__ns:=/ex", "-r", "__node:=m", "-p", f"record:={bag}",
                                "-p", "activation_dynamics:=first_order", "-p", "input_delay:=0.0"])
    probe = ros.probe(domain_id, bases=("/ex",), listen=("applied_input",), name="exc_probe")
    probe.wait_connected(timeout=30.0)
    assert probe.call_reset("/ex/m").success
    hold(probe, {"external_force": 5.0, "excitation": 0.0}, 0.3, "/ex/")
    hold(probe, {"excitation": 1.0}, 0.6, "/ex/")
    for _ in range(5):                               # refused: the muscle takes excitation
        probe.publish("/ex/activation", 0.7)
    hold(probe, {"excitation": 0.0}, 0.6, "/ex/")
    time.sleep(1.2)                                  # one more diagnostics period
    diags = probe.diagnostics("/ex/m")
    assert ros.close() == [0], node.output
    assert diags and int(diags[-1]["activation.rejected"]) >= 3
    assert diags[-1]["activation_dynamics"] == "first_order"
    assert node.output.count("activation_dynamics is first_order") == 1        # said once

    names, rows = _applied_rows(bag)
    assert names == ["external_force", "activation", "insertion_displacement", "drive", "step", "excitation"]
    start = max(i for i in range(len(rows)) if rows[i, 4] == 1.0)              # the reset
    rows = rows[start:]
    a, u, steps = rows[:, 1], rows[:, 5], rows[:, 4]
    assert set(np.unique(u)) <= {0.0, 1.0} and a.max() > 0.99 and a[-1] < 0.01
    n_up, n_down = _check_steps(a, u, steps)
    assert n_up >= 300 and n_down >= 300, (n_up, n_down)
    assert not np.any(a == 0.7)                      # the refused activation never reached the muscle

    from muscle_ros.resim import compare_bag

    s = compare_bag(bag).to_json()
    assert s["activation"]["activation_dynamics"] == "first_order"
    assert s["activation"]["activation_vs_excitation"]["max_abs"] == 0.0
    assert s["des_vs_recorded"]["x"]["max_abs"] == 0.0 and s["des_vs_recorded"]["lengths"]["max_abs"] == 0.0


def test_group_excitation_for_first_order_muscles_and_activation_for_the_others(ros, domain_id, tmp_path):
    bag = tmp_path / "gexc"
    node = ros.node(domain_id, ["-r", "__ns:=/gx", "-r", "__node:=muscles", "-p", "muscles:=[fo,plain]",
                                "-p", f"record:={bag}", "-p", "input_delay:=0.0",
                                "-p", "fo.activation_dynamics:=first_order", "-p", "fo.form:=M2_I_A1",
                                "-p", "plain.form:=M1_I_A1"], module="muscle_ros.group")
    probe = ros.group_probe(domain_id, "/gx", listen=("applied_input",))
    probe.wait_connected(timeout=240.0)
    assert probe.probe.call_reset("/gx/muscles").success
    hold(probe, {"excitation": [0.0, 0.9], "activation": [0.4, 0.3]}, 0.3)
    hold(probe, {"excitation": [1.0, 0.9], "activation": [0.4, 0.3]}, 0.6)
    hold(probe, {"excitation": [0.0, 0.9], "activation": [0.4, 0.6]}, 0.6)
    time.sleep(1.2)
    statuses = probe.statuses("/gx/fo: muscle")
    plain = probe.statuses("/gx/plain: muscle")
    assert ros.close() == [0], node.output
    assert int(statuses[-1]["activation.rejected_dynamics"]) > 20 and int(statuses[-1]["excitation.rejected"]) == 0
    assert int(plain[-1]["excitation.rejected_dynamics"]) > 20 and int(plain[-1]["activation.rejected"]) == 0
    names, rows = _applied_rows(bag, "muscles/applied_input")
    assert names[:6] == [f"fo/{f}" for f in ("external_force", "activation", "insertion_displacement", "drive",
                                              "step", "excitation")]
    rows = rows.reshape(len(rows), 2, 6)
    start = max(i for i in range(len(rows)) if rows[i, 0, 4] == 1.0)
    rows = rows[start:]
    n_up, n_down = _check_steps(rows[:, 0, 1], rows[:, 0, 5], rows[:, 0, 4])
    assert n_up >= 300 and n_down >= 300, (n_up, n_down)
    assert set(np.unique(rows[:, 1, 1])) <= {0.0, 0.3, 0.6} and np.all(rows[:, 1, 5] == 0.0)   # plain: a as sent

    from muscle_ros.resim import compare_bag

    s = compare_bag(bag).to_json()
    fo, pl = s["per_muscle"]
    assert fo["activation"]["activation_vs_excitation"]["max_abs"] == 0.0 and pl["activation"] is None
    for mu in (fo, pl):
        assert all(v["max_rel"] == 0.0 for v in mu["recorded_vs_resim"].values()), mu["recorded_vs_resim"]
