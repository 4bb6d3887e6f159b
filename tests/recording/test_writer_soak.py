"""Short soak of the bag writer: its memory must not grow with the number of chunks.

A node's stream (four outputs per tick, an input every tenth tick) goes into a BagWriter
in batches; after each batch the writer is let go quiet (queue drained, the timed flush
done, so no open chunk), and the traced Python memory (tracemalloc, deterministic unlike
RSS) is sampled.  Chunks close every 10 ms here (a node's 0.25 s, 25 times faster), so a
few seconds hold as many chunks as minutes of a real recording.
"""

from __future__ import annotations

import gc
import time
import tracemalloc
from pathlib import Path

import pytest

from muscle_ros.recording import BagWriter

from recording_support import float64_cdr, joint_state_cdr, wrench_cdr

T0 = 1_700_000_000_000_000_000
TOPICS = (("/m/contractile_force", "geometry_msgs/msg/WrenchStamped"),
          ("/m/origin_force", "geometry_msgs/msg/WrenchStamped"),
          ("/m/surface_points", "sensor_msgs/msg/JointState"), ("/m/applied_input", "sensor_msgs/msg/JointState"),
          ("/m/activation", "std_msgs/msg/Float64"))


def test_the_soak_stream_has_the_types_of_the_nodes_topics():
    """The soak writes what a node records: its topics typed as msgs_spec/topics.yaml types them
    (the forces are WrenchStamped, not Float64)."""
    from muscle_ros.ros.contract import load_contract

    contract = load_contract()
    assert dict(TOPICS) == {f"/m/{name}": contract.topic(name).type for name in
                            ("contractile_force", "origin_force", "surface_points", "applied_input", "activation")}


def _quiet(w: BagWriter, interval_s: float) -> None:
    """Until the queue is empty and no chunk has been closed for two 4-interval periods
    (so the last open chunk is flushed and its index packed), at most 10 s."""
    end = time.monotonic() + 10.0
    stable = 0
    last = w.stats()
    while stable < 2 and time.monotonic() < end:
        time.sleep(4 * interval_s)
        now = w.stats()
        done = now.messages_written == now.messages_queued
        stable = stable + 1 if done and now.timed_chunk_flushes == last.timed_chunk_flushes else 0
        last = now


def soak(path: Path, batches: int, **kw) -> tuple[list[int], int, int]:
    """(traced bytes after every 10th batch, chunks, files)."""
    interval = 0.01
    w = BagWriter(path, chunk_interval_s=interval, **kw)
    for name, msgtype in TOPICS:
        w.add_topic(name, msgtype)
    w.add_metadata("muscle_ros", {"form": "M3_II_B2"})
    joints = [joint_state_cdr(i, 6) for i in range(64)]
    wrenches = [wrench_cdr(i, -i * 1e-3) for i in range(64)]     # as the node publishes the forces
    samples = []
    tick = 0
    for b in range(batches):
        for _ in range(10):   # 10 ticks of 1 ms log time
            tick += 1
            t = T0 + tick * 1_000_000
            w.write("/m/contractile_force", wrenches[tick % 64], t, t)
            w.write("/m/origin_force", wrenches[(tick + 3) % 64], t, t)
            w.write("/m/surface_points", joints[tick % 64], t, t)
            w.write("/m/applied_input", joints[(tick + 7) % 64], t, t)
            if tick % 10 == 0:
                w.write("/m/activation", float64_cdr(0.5), t, t)
        if b % 10 == 9:
            _quiet(w, interval)
            gc.collect()
            samples.append(tracemalloc.get_traced_memory()[0])
        else:
            time.sleep(1.5 * interval)
    st = w.stats()
    w.close()
    return samples, st.timed_chunk_flushes, st.files


@pytest.mark.slow
def test_writer_memory_stays_bounded(tmp_path):
    tracemalloc.start()
    try:
        # One file: the mcap library keeps an index record per chunk until the file is finished;
        # packed, that is ~130-170 B per chunk (as ChunkIndex objects it was ~750 B).
        samples, chunks, files = soak(tmp_path / "one", 120)
        # every message reads back as the type its topic declares (WrenchStamped forces, as the node)
        from recording_support import read_all_rosbags

        msgs = read_all_rosbags(tmp_path / "one")
        assert {t for t, _, _ in msgs} == {name for name, _ in TOPICS}
        assert all(m.wrench.force.x <= 0.0 for t, _, m in msgs if t.endswith("_force"))
        grown = samples[-1] - samples[2]
        chunks_between = chunks * (len(samples) - 3) / len(samples)
        assert files == 1 and chunks > 40
        assert grown / chunks_between < 350, (grown, chunks_between, samples)
        # Split every 0.1 s of log time (~10 chunks per file): nothing accumulates over the files.
        samples, chunks, files = soak(tmp_path / "split", 100, max_file_duration_s=0.1)
        assert files >= 8
        tail = samples[3:]
        assert max(tail) - min(tail) < 10_000, samples
    finally:
        tracemalloc.stop()
