"""The group benchmark's client: fields read from CDR bytes (against rclpy's serializer), the
spread table, and a short run over real DDS (the client keeps up at a small size)."""

from __future__ import annotations

import io
import struct

import numpy as np
import pytest

pytest.importorskip("rclpy")

from rclpy.serialization import serialize_message  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from muscle_ros.bench.cdr import CdrError, JointStateLayout, stamp_ns  # noqa: E402
from muscle_ros.bench.group import AppliedInputSampler, GroupFigures, format_group_spread  # noqa: E402


def _joint_state(sec: int, nsec: int, frame: str, names: list[str], pos: list[float],
                 vel: list[float] = (), eff: list[float] = ()) -> bytes:
    msg = JointState(name=names, position=pos, velocity=list(vel), effort=list(eff))
    msg.header.stamp.sec, msg.header.stamp.nanosec, msg.header.frame_id = sec, nsec, frame
    return serialize_message(msg)


@pytest.mark.parametrize("frame", ["", "a", "base_link", "xyz"])
@pytest.mark.parametrize("names", [[], ["x"], ["m0/external_force", "m0/activation", "ab"],
                                   [f"m{i}/x{i % 7}" for i in range(37)]])
def test_stamp_and_position_from_cdr_equal_rclpy(frame, names) -> None:
    rng = np.random.default_rng(len(frame) * 100 + len(names))
    pos = rng.normal(size=max(len(names), 5)).tolist()
    for sec, nsec in [(0, 0), (1_766_000_000, 999_999_999), (-5, 7), (2**31 - 1, 123)]:
        data = _joint_state(sec, nsec, frame, names, pos, vel=pos[:2], eff=pos[:3])
        assert stamp_ns(data) == sec * 1_000_000_000 + nsec
        lay = JointStateLayout.of(data)
        assert lay.count == len(pos) and lay.fits(data)
        assert [lay.position(data, j) for j in range(len(pos))] == pos        # bitwise: float64 both ways
        with pytest.raises(IndexError):
            lay.position(data, len(pos))


def test_layout_is_refound_when_the_message_changes_and_garbage_is_refused() -> None:
    a = _joint_state(1, 2, "", ["a", "b"], [1.0, 2.0, 3.0])
    b = _joint_state(1, 2, "", ["a", "bbbbbb"], [1.0, 2.0, 3.0])      # "bb" would pad to the same layout
    c = _joint_state(1, 2, "", ["a", "b"], [1.0, 2.0])
    lay = JointStateLayout.of(a)
    assert not lay.fits(b) and not lay.fits(c)
    assert JointStateLayout.of(b).position(b, 2) == 3.0
    for bad in (b"", b"\x00\x01\x00\x00" + b"\x00" * 4, b"\x07\x07\x00\x00" + a[4:], a[:30]):
        with pytest.raises(CdrError):
            JointStateLayout.of(bad)
    # the sampler reads muscle 0's activation (position[1]) and step (position[4]); counts what it cannot read
    s = AppliedInputSampler()
    s(_joint_state(3, 4, "", [f"m0/{k}" for k in "fadxs"], [9.0, 0.25, 0.0, 1.0, 17.0]))
    s(b"\x00\x01\x00\x00" + struct.pack("<iI", 1, 1))
    assert len(s) == 1 and s.rows[0][1:] == (3_000_000_004, 0.25, 17.0) and s.undecodable == 1


def _fig(m: int, run: int, published: float, kept: bool) -> GroupFigures:
    nan = float("nan")
    return GroupFigures(m, 5 * m, 1.0, 1000, 990, published, 0.1, 0.2, 100.0, 0, 0, 0.3, 10, 10, 1.0, 2.0, 3.0,
                        -1, -1, run=run, client_cpu_fraction=0.2, client_kept_up=kept,
                        receive_lag_p99_periods=nan)


def test_spread_table_per_size() -> None:
    figs = [_fig(10, 1, 99.0, True), _fig(10, 2, 97.0, True), _fig(10, 3, 98.0, False), _fig(700, 1, 90.0, True)]
    text = format_group_spread(figs)
    row10 = next(line for line in io.StringIO(text) if line.startswith("| 10 |"))
    assert "97.00 / 98.00 / 99.00" in row10 and row10.rstrip().endswith("| 2/3 |")
    assert any(line.startswith("| 700 | 1 |") for line in io.StringIO(text))


@pytest.mark.ros
@pytest.mark.slow
def test_group_bench_short_run_client_counts_what_the_node_published(domain_id) -> None:
    from muscle_ros.bench.nodes import BenchConfig
    from muscle_ros.bench.group import format_group_table, run_group_bench

    cfg = BenchConfig(duration_s=1.5, input_rate_hz=200.0, domain_id=domain_id)
    figs = run_group_bench(cfg, [4], log=io.StringIO(), runs=2)
    assert [f.run for f in figs] == [1, 2]
    for f in figs:
        assert f.points > 0 and f.node_published > 500          # ~1.7 s at 1 kHz, whatever the load
        assert f.client_received <= f.node_published
        # reliable QoS, a 1000-deep reader, 4 muscles: nothing is lost between node and client
        assert f.client_received == f.node_published, format_group_table([f])
        assert 0.0 < f.client_cpu_fraction < 2.0 and f.inputs_seen > 0
        assert f.received_ticks <= f.grid_ticks
        # up to the tick: the first tick at or after receive (de-jittered, which may place a late send on
        # the sender's grid a little before it was sent) + input_delay (2 periods); then the delivery
        assert 1.5 <= f.applied_after_p50_periods <= 3.5 and f.applied_after_p50_periods < f.latency_p50_periods
    assert "| 4 | 2 |" in format_group_spread(figs)


def test_tick_phases_times_every_phase_of_a_small_group() -> None:
    from muscle_ros.bench.tick_phases import phase_costs

    r = phase_costs(5, ticks=20, runs=2)
    assert r["muscles"] == 5 and r["points"] > 5
    assert set(r["us"]) == {"inputs: deserialize x3", "inputs: offer x3", "step", "outputs", "recording"}
    assert all(0.0 < v["best"] <= v["median"] for v in r["us"].values())
    # the pre-serialized outputs hold 8-byte doubles: 3 per point for surface_points, 5 per muscle applied
    assert r["surface_points bytes"] > 3 * 8 * r["points"] and r["applied_input bytes"] > 5 * 8 * 5
    quiet = phase_costs(5, ticks=20, runs=1, record=False)
    assert quiet["us"]["recording"]["best"] < r["us"]["recording"]["best"]


def test_shards_split_the_bench_mix_into_launchable_group_sections(tmp_path) -> None:
    from muscle_ros.bench.group import shard_sizes, shards_yaml
    from muscle_ros.bench.nodes import BenchConfig
    from muscle_ros.model import form_names
    from muscle_ros.ros.launcher import plan_launch

    assert shard_sizes(1400, 2) == [700, 700] and shard_sizes(7, 3) == [3, 2, 2]
    with pytest.raises(ValueError, match="3 shards for 2 muscles"):
        shard_sizes(2, 3)
    f = tmp_path / "shards.yaml"
    f.write_text(shards_yaml(BenchConfig(extra_params=("input_delay:=0.0",)), 61, 2))
    plan = plan_launch(f, pin=True)                  # the launcher validates it as it will run it
    assert plan.names() == ("/bench/s0/muscles", "/bench/s1/muscles")
    a, b = plan.nodes
    assert a.parameters["muscles"] == [f"m{i}" for i in range(31)]
    assert b.parameters["muscles"] == [f"m{i}" for i in range(31, 61)]
    forms = form_names()
    assert b.parameters["m58.form"] == forms[58 % len(forms)]          # the mix of group_args, continued
    assert b.parameters["m59.solver"] == "ide" and b.parameters["m59.drive"] == "displacement"
    assert a.parameters["input_delay"] == 0.0
