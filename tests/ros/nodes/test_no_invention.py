"""Nothing invented, over real DDS: the stream that made the landed node apply +90 mm.

A controller process streams x_0 = -10 mm at 1 kHz, pauses 30 ms, then streams x_0 = 0 (the
demo's part change), unstamped, to a recording node (single and group).  Every applied x_0
lies in [-10 mm, 0], and |P_kurcz| stays within 2x the offline simulation of the same commands
applied as they arrived (each from the first tick after its receive time, read from the bag).
"""

from __future__ import annotations

import time

import numpy as np
import pytest

pytest.importorskip("rclpy")

from muscle_ros.model import Drive, form, make_stepper
from muscle_ros.recording import BagReader
from muscle_ros.recording.cdr_decode import decode_cdr

pytestmark = [pytest.mark.ros, pytest.mark.slow]

X = -0.010


def _stream(publish, n: int = 300) -> None:
    for values in ([X] * n, [0.0] * n):
        t0 = time.monotonic()
        for k, v in enumerate(values):
            publish(v)
            while time.monotonic() < t0 + (k + 1) * 1e-3:
                time.sleep(0.0002)
        time.sleep(0.030)                       # the pause


def _series(bag, suffix: str, extract) -> list[tuple[int, int, object]]:
    r = BagReader(bag)
    (topic,) = [t for t in r.topics if t.endswith(suffix)]
    return [(m.log_time, m.publish_time, extract(decode_cdr(m.data, r.topics[topic].msgtype)))
            for m in r.messages([topic])]


def _offline_peak(commands: list[tuple[int, float]], ticks: list[int]) -> float:
    """|P_kurcz| peak of M1_I_A1 (a = 1) fed the received commands, each from the first tick
    at or after its receive time."""
    st = make_stepper(form("M1_I_A1"), "des", 1000.0)
    x, i, peak = 0.0, 0, 0.0
    for tick in ticks:
        while i < len(commands) and commands[i][0] <= tick:
            x = commands[i][1]
            i += 1
        out = st.step(0.0, 1.0, x, Drive.DISPLACEMENT)
        peak = max(peak, abs(float(out[3 * st.n])))
    return peak


def test_single_node_applies_nothing_outside_a_paused_step_stream(ros, tmp_path):
    bag = tmp_path / "single"
    domain = ros.domain()
    node = ros.node(domain, ["-r", "__ns:=/inv", "-p", "drive:=displacement", "-p", f"record:={bag}"])
    probe = ros.probe(domain, bases=("/inv",), listen=("applied_input",), name="inv_probe")
    probe.wait_connected(timeout=60.0)
    probe.publish("/inv/activation", 1.0)
    _stream(lambda v: probe.publish("/inv/insertion_displacement", v))
    time.sleep(0.3)
    assert ros.close() == [0], node.output
    applied = _series(bag, "/applied_input", lambda d: d["position"])
    x = np.array([p[2] for _l, _p, p in applied])
    assert x.min() >= X and x.max() <= 0.0, (x.min(), x.max())
    assert np.any(x == X) and np.any((x == 0.0) & (np.arange(x.size) > np.argmax(x == X)))
    force = np.array([f for _l, _p, f in _series(bag, "/contractile_force", lambda d: d["wrench"]["force"]["x"])])
    commands = [(log, v) for log, _p, v in _series(bag, "/insertion_displacement", lambda d: d["data"])]
    peak = _offline_peak(commands, [p for _l, p, _x in applied])
    assert np.abs(force).max() <= 2.0 * peak, (np.abs(force).max(), peak)


def test_group_applies_nothing_outside_a_paused_step_stream(ros, tmp_path):
    bag = tmp_path / "group"
    domain = ros.domain()
    node = ros.node(domain, ["-r", "__ns:=/ginv", "-r", "__node:=muscles", "-p", "muscles:=[a,b]",
                             "-p", "drive:=displacement", "-p", f"record:={bag}"], module="muscle_ros.group")
    probe = ros.group_probe(domain, "/ginv", listen=("state",), name="ginv_probe")
    probe.wait_connected(timeout=60.0)
    probe.publish("activation", [1.0, 1.0])
    _stream(lambda v: probe.publish("insertion_displacement", [v, 0.5 * v]))
    time.sleep(0.3)
    assert ros.close() == [0], node.output
    applied = _series(bag, "muscles/applied_input", lambda d: np.asarray(d["position"]).reshape(2, -1))
    x = np.array([p[:, 2] for _l, _p, p in applied])
    assert x[:, 0].min() >= X and x[:, 0].max() <= 0.0, (x[:, 0].min(), x[:, 0].max())
    assert x[:, 1].min() >= 0.5 * X and x[:, 1].max() <= 0.0
    force = np.array([e for _l, _p, e in _series(bag, "muscles/state", lambda d: d["effort"])])
    commands = [(log, v[0]) for log, _p, v in _series(bag, "muscles/insertion_displacement", lambda d: d["data"])]
    peak = _offline_peak(commands, [p for _l, p, _x in applied])
    assert np.abs(force[:, 0]).max() <= 2.0 * peak, (np.abs(force[:, 0]).max(), peak)
