"""Crash recovery: a writer process killed with SIGKILL mid-write, then recover()."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
import yaml

from muscle_ros.recording import BagReader, BagWriter, recover

from repo_paths import SUPPORT
from recording_support import float64_cdr, read_all_rosbags, rosbag2_mcap_metadata

RATE = 4000  # messages per second written by the child (two topics)

CHILD = textwrap.dedent("""
    import sys, time
    sys.path.insert(0, sys.argv[2])
    from recording_support import float64_cdr, joint_state_cdr
    from muscle_ros.recording import BagWriter
    w = BagWriter(sys.argv[1], chunk_size=32 * 1024, chunk_interval_s=0.2)
    w.add_topic("/a", "std_msgs/msg/Float64")
    w.add_topic("/sp", "sensor_msgs/msg/JointState")
    w.add_metadata("muscle_ros", {"form": "M2_I_A1"})
    rate = int(sys.argv[3])
    t_start = time.monotonic()
    i = 0
    while True:
        due = t_start + i * 2 / rate
        now = time.monotonic()
        if due > now:
            time.sleep(due - now)
        t = time.time_ns()
        w.write("/a", float64_cdr(float(i)), t, t)
        w.write("/sp", joint_state_cdr(i), t + 1, t)
        i += 1
        if i % 100 == 0:
            print(i, flush=True)
""")


def run_and_kill(bag: Path, seconds: float) -> int:
    proc = subprocess.Popen([sys.executable, "-c", CHILD, str(bag), str(SUPPORT), str(RATE)],
                            stdout=subprocess.PIPE, text=True)
    last = 0
    deadline = time.monotonic() + 60
    t_first = None
    try:
        for line in proc.stdout:
            last = int(line)
            if t_first is None:
                t_first = time.monotonic()
            if time.monotonic() - t_first >= seconds or time.monotonic() > deadline:
                break
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(10)
    assert proc.returncode == -signal.SIGKILL
    return last


@pytest.mark.slow
def test_recover_after_sigkill(tmp_path):
    bag = tmp_path / "crash"
    reported = run_and_kill(bag, 1.5)
    assert reported >= 1000
    assert not (bag / "metadata.yaml").exists()

    # Plain reading of the killed file already gives everything in complete chunks
    plain = BagReader(bag)
    assert not plain.complete and plain.chunk_count >= 3
    assert plain.metadata["muscle_ros"] == {"form": "M2_I_A1"}

    summary = recover(bag)
    assert not summary.was_complete and summary.bad_chunks == 0
    assert summary.complete_chunks == plain.chunk_count
    assert summary.messages == plain.message_count
    pairs = summary.topics["/a"]
    # Lost at most the open chunk: 0.2 s of data (+ what was still queued), never more.
    lost = reported - pairs
    assert -100 <= lost <= 0.3 * RATE / 2 + 200, (reported, pairs)
    assert summary.topics["/sp"] in (pairs, pairs - 1, pairs + 1)

    msgs = read_all_rosbags(bag)  # rosbags: metadata.yaml, footer, summary all present
    assert len(msgs) == summary.messages
    values = [m.data for topic, _, m in msgs if topic == "/a"]
    assert values == [float(i) for i in range(len(values))]  # a gap-free prefix
    times = [t for _, t, _ in msgs]
    assert times == sorted(times)
    from mcap_ros2.reader import read_ros2_messages

    assert sum(1 for _ in read_ros2_messages(str(bag / "crash_0.mcap"))) == summary.messages
    again = BagReader(bag)
    assert again.complete and again.metadata["muscle_ros"] == {"form": "M2_I_A1"}
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["message_count"] == summary.messages
    back = rosbag2_mcap_metadata(bag / "crash_0.mcap")      # as rosbag2_storage_mcap reads it
    assert back["message_count"] == summary.messages and back["custom_data"] == {"recovered_by": "muscle_ros recover"}
    assert (bag / "crash_0.mcap.orig").exists()
    # Idempotent on a complete bag
    assert recover(bag).was_complete


def test_recover_truncated_mid_chunk(tmp_path):
    """A file cut inside a chunk record (kill during the write): the cut chunk is dropped."""
    bag = tmp_path / "cut"
    w = BagWriter(bag, chunk_size=4096)
    w.add_topic("/a", "std_msgs/msg/Float64")
    for i in range(3000):
        w.write("/a", float64_cdr(float(i)), 10 + i, 10 + i)
    w.close()
    full = BagReader(bag)
    mcap = bag / "cut_0.mcap"
    data = mcap.read_bytes()
    (bag / "metadata.yaml").unlink()
    mcap.write_bytes(data[: len(data) // 2])
    summary = recover(bag)
    assert 0 < summary.messages < full.message_count and summary.truncated_bytes > 0
    values = [m.data for _, _, m in read_all_rosbags(bag)]
    assert values == [float(i) for i in range(summary.messages)]


@pytest.fixture(scope="module")
def small_chunk_bag(tmp_path_factory):
    bag = tmp_path_factory.mktemp("cuts") / "src"
    w = BagWriter(bag, chunk_size=2048)
    w.add_topic("/a", "std_msgs/msg/Float64")
    w.add_metadata("muscle_ros", {"k": "v"})
    for i in range(2000):
        w.write("/a", float64_cdr(float(i)), 100 + i, 100 + i)
    w.close()
    from mcap.reader import make_reader

    data = (bag / "src_0.mcap").read_bytes()
    with open(bag / "src_0.mcap", "rb") as f:
        summary = make_reader(f).get_summary()
    chunks = sorted((ci.chunk_start_offset + ci.chunk_length, ci) for ci in summary.chunk_indexes)
    return data, chunks


from hypothesis import HealthCheck, given, settings, strategies as st  # noqa: E402


@pytest.mark.slow
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.floats(0.02, 1.0))
def test_recover_any_cut_gives_exactly_the_complete_chunks(tmp_path_factory, small_chunk_bag, frac):
    data, chunks = small_chunk_bag
    cut = int(len(data) * frac)
    bag = tmp_path_factory.mktemp("cut") / "b"
    bag.mkdir()
    (bag / "b_0.mcap").write_bytes(data[:cut])
    summary = recover(bag)
    # messages of every chunk that ends before the cut (and of the last one if the cut is at the end)
    expected = sum(1 for i in range(2000) if any(end <= cut and ci.message_start_time <= 100 + i <= ci.message_end_time
                                                 for end, ci in chunks))
    assert summary.messages == expected
    values = [m.data for _, _, m in read_all_rosbags(bag)]
    assert values == [float(i) for i in range(expected)]
    assert BagReader(bag).metadata["muscle_ros"] == {"k": "v"}
