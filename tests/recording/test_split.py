"""Split bags (rosbag2's max bag duration / size): writer -> every reader, recover after kill -9."""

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
from mcap.reader import make_reader

from muscle_ros.recording import BagReader, BagWriter, RecordingInputError, recover

from repo_paths import SUPPORT
from recording_support import float64_cdr, joint_state_cdr, read_all_rosbags

T0 = 1_700_000_000_000_000_000


def write_split_bag(path: Path, n: int, **kw) -> BagWriter:
    w = BagWriter(path, **kw)
    w.add_topic("/m/activation", "std_msgs/msg/Float64")
    w.add_topic("/m/surface_points", "sensor_msgs/msg/JointState")
    w.add_metadata("muscle_ros", {"form": "M1_I_A1"})
    for i in range(n):
        t = T0 + i * 1_000_000
        w.write("/m/activation", float64_cdr(float(i)), t, t - 500)
        w.write("/m/surface_points", joint_state_cdr(i), t + 10, t)
    w.close()
    return w


def test_split_by_duration_round_trip(tmp_path):
    bag = tmp_path / "run"
    w = write_split_bag(bag, 2000, max_file_duration_s=0.5)   # 2 s of messages
    names = [f"run_{k}.mcap" for k in range(4)]
    assert sorted(os.listdir(bag)) == sorted(["metadata.yaml", *names])
    assert w.stats().files == 4 and w.stats().messages_written == 4000
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["relative_file_paths"] == names
    assert [f["path"] for f in info["files"]] == names
    assert sum(f["message_count"] for f in info["files"]) == info["message_count"] == 4000
    starts = [f["starting_time"]["nanoseconds_since_epoch"] for f in info["files"]]
    for k, f in enumerate(info["files"]):
        # rosbag2's rule: a file ends before the first message more than 0.5 s after its first
        assert f["duration"]["nanoseconds"] <= 500_000_000
        if k:
            assert starts[k] - starts[k - 1] > 500_000_000
            assert starts[k] - (starts[k - 1] + info["files"][k - 1]["duration"]["nanoseconds"]) <= 1_000_000
    assert info["starting_time"]["nanoseconds_since_epoch"] == T0
    assert info["duration"]["nanoseconds"] == 1999 * 1_000_000 + 10

    for k, name in enumerate(names):  # every file a complete MCAP of its own
        with open(bag / name, "rb") as f:
            reader = make_reader(f, validate_crcs=True)
            summary = reader.get_summary()
            assert summary is not None
            assert sorted(c.topic for c in summary.channels.values()) == ["/m/activation", "/m/surface_points"]
            assert len(summary.schemas) == 2
            assert summary.statistics.message_count == info["files"][k]["message_count"]
            meta = {m.name: m.metadata for m in reader.iter_metadata()}
            assert meta["muscle_ros"] == {"form": "M1_I_A1"}
            own = yaml.safe_load(meta["rosbag2"]["serialized_metadata"])   # bare, as rosbag2_storage_mcap
            assert own["relative_file_paths"] == names[:k + 1]   # the bag so far, as rosbag2 writes it
            assert sum(1 for _ in reader.iter_messages()) == summary.statistics.message_count

    msgs = read_all_rosbags(bag)  # rosbags reads multi-file bags from metadata.yaml
    assert [m.data for topic, _, m in msgs if topic == "/m/activation"] == [float(i) for i in range(2000)]
    times = [t for _, t, _ in msgs]
    assert times == sorted(times)

    r = BagReader(bag)
    assert r.complete and r.message_count == 4000 and r.mcap_paths == [bag / n for n in names]
    assert {t: i.message_count for t, i in r.topics.items()} == {"/m/activation": 2000, "/m/surface_points": 2000}
    assert r.metadata["muscle_ros"] == {"form": "M1_I_A1"}
    ours = list(r.messages())
    assert [(m.topic, m.log_time) for m in ours] == [(topic, t) for topic, t, _ in msgs]
    assert [m.data for m in r.messages(["/m/activation"])] == [float64_cdr(float(i)) for i in range(2000)]
    assert recover(bag).was_complete      # nothing to do on a complete split bag


@pytest.mark.slow
def test_split_by_size(tmp_path):
    bag = tmp_path / "big"
    w = write_split_bag(bag, 6000, max_file_size=64 * 1024, chunk_size=16 * 1024, compression="none")
    files = BagReader(bag).mcap_paths
    assert len(files) == w.stats().files >= 3
    # rosbag2: split when the file holds max_file_size or more, so all but the last reach it
    assert all(p.stat().st_size >= 64 * 1024 for p in files[:-1])
    assert len(read_all_rosbags(bag)) == 12000


def test_split_limits_are_validated(tmp_path):
    with pytest.raises(RecordingInputError, match="max_file_duration_s"):
        BagWriter(tmp_path / "a", max_file_duration_s=-1)
    with pytest.raises(RecordingInputError, match="max_file_size"):
        BagWriter(tmp_path / "b", max_file_size=1000)
    assert not (tmp_path / "a").exists() or not any((tmp_path / "a").iterdir())


CHILD = textwrap.dedent("""
    import sys, time
    sys.path.insert(0, sys.argv[2])
    from recording_support import float64_cdr, joint_state_cdr
    from muscle_ros.recording import BagWriter
    w = BagWriter(sys.argv[1], chunk_size=32 * 1024, chunk_interval_s=0.1, max_file_duration_s=0.3)
    w.add_topic("/a", "std_msgs/msg/Float64")
    w.add_topic("/sp", "sensor_msgs/msg/JointState")
    w.add_metadata("muscle_ros", {"form": "M2_I_A1"})
    i = 0
    while True:
        t = time.time_ns()
        w.write("/a", float64_cdr(float(i)), t, t)
        w.write("/sp", joint_state_cdr(i), t + 1, t)
        i += 1
        if i % 50 == 0:
            time.sleep(0.02)
            print(w.stats().files, flush=True)
""")


@pytest.mark.slow
def test_recover_after_sigkill_of_a_splitting_writer(tmp_path):
    bag = tmp_path / "crash"
    proc = subprocess.Popen([sys.executable, "-c", CHILD, str(bag), str(SUPPORT)], stdout=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        for line in proc.stdout:
            if int(line) >= 4 or time.monotonic() > deadline:  # three files finished, the fourth open
                break
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(10)
    assert proc.returncode == -signal.SIGKILL
    assert not (bag / "metadata.yaml").exists()
    files = sorted(bag.glob("crash_*.mcap"), key=lambda p: int(p.stem.split("_")[1]))
    assert len(files) >= 4
    closed = {p.name: p.read_bytes() for p in files[:-1]}

    plain = BagReader(bag)            # readable as it is: the finished files and the complete chunks
    assert not plain.complete and plain.mcap_paths == files
    assert plain.metadata["muscle_ros"] == {"form": "M2_I_A1"}

    summary = recover(bag)
    assert not summary.was_complete and summary.rebuilt == (files[-1],) and summary.files == tuple(files)
    assert summary.messages == plain.message_count
    for name, data in closed.items():  # the finished files are left exactly as they were
        assert (bag / name).read_bytes() == data
    assert (bag / (files[-1].name + ".orig")).exists()
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["relative_file_paths"] == [p.name for p in files]
    assert info["message_count"] == summary.messages == sum(f["message_count"] for f in info["files"])

    msgs = read_all_rosbags(bag)
    assert len(msgs) == summary.messages
    values = [m.data for topic, _, m in msgs if topic == "/a"]
    assert values == [float(i) for i in range(len(values))]  # a gap-free prefix over all files
    again = BagReader(bag)
    assert again.complete and again.message_count == summary.messages
    assert recover(bag).was_complete
