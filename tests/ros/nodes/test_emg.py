"""An EMG-driven muscle node over real DDS: every excitation a tick applied is a sample of scipy's
offline envelope of the recorded EMG (to 1e-12, in order), and ``compare`` re-simulates the recorded
run bit for bit (activation from excitation, the muscle from activation)."""

from __future__ import annotations

import time

import numpy as np
import pytest

pytest.importorskip("rclpy")

pytestmark = [pytest.mark.ros, pytest.mark.slow]

EMG_MAX = 0.8
BLOCK = 20          # samples per message at 1 kHz: one message every 20 ms


def _recorded(bag, suffix):
    from muscle_ros.recording import BagReader
    from muscle_ros.recording.cdr_decode import decode_cdr

    r = BagReader(bag)
    (topic,) = [t for t in r.topics if t.endswith(suffix)]
    return [decode_cdr(m.data, r.topics[topic].msgtype) for m in r.messages([topic])]


def _segments(published: list[np.ndarray], received: list[np.ndarray]) -> tuple[list[list[np.ndarray]], int]:
    """The received blocks split where a published block never arrived (the node restarts its filters
    there), and how many were lost between received ones (the sequence gaps the node can see)."""
    keys = [b.tobytes() for b in published]
    out: list[list[np.ndarray]] = []
    prev = None
    lost = 0
    for b in received:
        k = keys.index(b.tobytes())
        if prev is None or k != prev + 1:
            out.append([])
            lost += 0 if prev is None else k - prev - 1
        out[-1].append(b)
        prev = k
    return out, lost


def test_emg_driven_node_envelope_is_scipys_and_compare_is_exact(ros, domain_id, tmp_path):
    from std_msgs.msg import Float64MultiArray

    from muscle_ros.signals.emg import EmgFilter, excitation_of, offline_envelope
    from muscle_ros.signals.emg_synth import EmgBursts

    bag = tmp_path / "emg"
    node = ros.node(domain_id, ["-r", "__ns:=/em", "-r", "__node:=m", "-p", f"record:={bag}",
                                "-p", "activation_dynamics:=first_order", "-p", "excitation_source:=emg",
                                "-p", f"emg_max:={EMG_MAX}"])
    probe = ros.probe(domain_id, bases=("/em",), listen=("applied_input",), name="emg_probe")
    probe.wait_connected(timeout=30.0)
    assert probe.call_reset("/em/m").success
    blocks = EmgBursts(duration_s=2.4, bursts=((0.3, 1.0, 1.0), (1.6, 0.5, 0.6))).blocks(BLOCK)
    pub = probe.pubs["/em/emg"]
    start = time.monotonic()
    for k, b in enumerate(blocks):
        pub.publish(Float64MultiArray(data=b.tolist()))
        probe.publish("/em/external_force", 2.0)
        time.sleep(max(0.0, start + (k + 1) * BLOCK / 1000.0 - time.monotonic()))
    probe.publish("/em/excitation", 0.5)            # refused: this muscle's excitation is its EMG
    time.sleep(1.2)
    diags = probe.diagnostics("/em/m")
    assert ros.close() == [0], node.output

    received = [np.asarray(d["data"], float) for d in _recorded(bag, "/em/emg")]
    assert len(received) >= 0.9 * len(blocks)
    last = diags[-1]
    assert int(last["emg.blocks"]) == len(received) and int(last["emg.bad_samples"]) == 0
    assert int(last["excitation.rejected"]) >= 1 and last["activation_dynamics"] == "first_order"
    segments, lost = _segments(blocks, received)
    assert int(last["emg.lost_blocks"]) == lost
    design = EmgFilter()
    offline = np.concatenate([excitation_of(offline_envelope(design, np.concatenate(seg)), EMG_MAX)
                              for seg in segments])
    rows = np.array([d["position"] for d in sorted(
        _recorded(bag, "/em/applied_input"),
        key=lambda d: d["header"]["stamp"]["sec"] * 10**9 + d["header"]["stamp"]["nanosec"])])
    rows = rows[max(i for i in range(len(rows)) if rows[i, 4] == 1.0):]          # from the reset
    u = rows[:, 5]
    inner = [k for k in range(len(u)) if 0.0 < u[k] < 1.0]
    assert len(inner) >= 1000, len(inner)
    j = 0
    for k in inner:                                  # in order: each applied u is a sample of the envelope
        while j < len(offline) and abs(offline[j] - u[k]) > 1e-12:
            j += 1
        assert j < len(offline), (k, u[k])
    assert u.max() == 1.0 or u.max() > 0.9           # the full burst drives u to (near) saturation

    from muscle_ros.resim import compare_bag

    s = compare_bag(bag).to_json()
    assert s["activation"]["activation_vs_excitation"]["max_abs"] == 0.0
    assert s["des_vs_recorded"]["x"]["max_abs"] == 0.0 and s["des_vs_recorded"]["p_kurcz"]["max_abs"] == 0.0
