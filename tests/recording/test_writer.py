"""BagWriter -> readers round trip (rosbags AnyReader on the directory, mcap-ros2 on the file)."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader

from muscle_ros.recording import (BagReader, BagWriter, QosProfile, RecordingError, RecordingInputError,
                                  SchemaError, definition_text)
from muscle_ros.recording.qos import Durability, Reliability, parse_qos

from repo_paths import SUPPORT
from recording_support import float64_cdr, joint_state_cdr, read_all_rosbags, rosbag2_mcap_metadata

T0 = 1_700_000_000_000_000_000


def write_bag(path: Path, n: int = 2000, **kw) -> BagWriter:
    w = BagWriter(path, **kw)
    w.add_topic("/m/activation", "std_msgs/msg/Float64")
    w.add_topic("/m/surface_points", "sensor_msgs/msg/JointState",
                qos=[QosProfile(depth=5, reliability=Reliability.BEST_EFFORT)])
    w.add_metadata("muscle_ros", {"form": "M1_I_A1", "rate_hz": "1000.0"})
    for i in range(n):
        w.write("/m/activation", float64_cdr(i / n), T0 + i * 1_000_000, T0 + i * 1_000_000 - 500)
        w.write("/m/surface_points", joint_state_cdr(i), T0 + i * 1_000_000 + 10, T0 + i * 1_000_000)
    w.close()
    return w


@pytest.mark.parametrize("compression", ["zstd", "lz4"])
def test_round_trip_all_readers(tmp_path, compression):
    bag = tmp_path / "run1"
    w = write_bag(bag, compression=compression, chunk_size=64 * 1024)   # several chunks
    assert w.stats().messages_written == 4000 and w.stats().messages_dropped == 0
    assert sorted(os.listdir(bag)) == ["metadata.yaml", "run1_0.mcap"]

    msgs = read_all_rosbags(bag)
    assert len(msgs) == 4000
    acts = [m.data for topic, _, m in msgs if topic == "/m/activation"]
    assert acts == [i / 2000 for i in range(2000)]
    sp = [m for topic, _, m in msgs if topic == "/m/surface_points"]
    assert sp[7].name == [f"x{j}" for j in range(5)] and sp[7].header.frame_id == "muscle"
    times = [t for _, t, _ in msgs]
    assert times == sorted(times) and min(times) > 0

    from mcap_ros2.reader import read_ros2_messages

    decoded = list(read_ros2_messages(str(bag / "run1_0.mcap")))
    assert len(decoded) == 4000
    assert decoded[3].ros_msg.position[3] == pytest.approx(3.0)  # i = 1

    with open(bag / "run1_0.mcap", "rb") as f:  # chunk CRCs and indexes check out
        assert sum(1 for _ in make_reader(f, validate_crcs=True).iter_messages()) == 4000

    r = BagReader(bag)
    assert r.complete and r.message_count == 4000
    assert r.types == {"/m/activation": "std_msgs/msg/Float64", "/m/surface_points": "sensor_msgs/msg/JointState"}
    assert r.topics["/m/surface_points"].qos[0].reliability is Reliability.BEST_EFFORT
    assert r.metadata["muscle_ros"] == {"form": "M1_I_A1", "rate_hz": "1000.0"}
    assert r.chunk_count > 1
    first = next(r.messages(["/m/activation"]))
    assert first.log_time == T0 and first.publish_time == T0 - 500 and first.data == float64_cdr(0.0)
    # Reading the .mcap file directly gives the same
    assert BagReader(bag / "run1_0.mcap").message_count == 4000


def test_mcap_layout_matches_spec(tmp_path):
    bag = tmp_path / "b"
    write_bag(bag, n=300)
    with open(bag / "b_0.mcap", "rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
        assert header.profile == "ros2"
        assert summary.statistics.message_count == 600
        assert summary.chunk_indexes and all(ci.compression == "zstd" for ci in summary.chunk_indexes)
        assert all(ci.message_index_offsets for ci in summary.chunk_indexes)
        assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
        schemas = {s.name: s for s in summary.schemas.values()}
        js = schemas["sensor_msgs/msg/JointState"]
        assert js.encoding == "ros2msg"
        text = js.data.decode()
        assert text == definition_text("sensor_msgs/msg/JointState")
        parts = text.split("\n" + "=" * 80 + "\n")
        # the type as written in the field (rosbag2_cpp): `std_msgs/Header header`, `builtin_interfaces/Time stamp`
        assert [p.splitlines()[0] for p in parts[1:]] == ["MSG: std_msgs/Header", "MSG: builtin_interfaces/Time"]
        assert parts[0].startswith((Path(sys.prefix) / "share/sensor_msgs/msg/JointState.msg").read_text()[:40])
        for ch in summary.channels.values():
            profiles = yaml.safe_load(ch.metadata["offered_qos_profiles"])
            assert isinstance(profiles, list) and profiles[0]["history"] == "keep_last"
            assert ch.metadata["topic_type_hash"].startswith("RIHS01_")
        md = {m.name: m.metadata for m in reader.iter_metadata()}
    meta_text = (bag / "metadata.yaml").read_text()
    info = yaml.safe_load(meta_text)["rosbag2_bagfile_information"]
    # the MCAP record is the bare BagMetadata (what metadata.yaml has under its root key), only
    # key serialized_metadata, and rosbag2_storage_mcap's reader decodes it
    assert set(md["rosbag2"]) == {"serialized_metadata"}
    assert yaml.safe_load(md["rosbag2"]["serialized_metadata"]) == info
    assert "rosbag2_bagfile_information" not in md["rosbag2"]["serialized_metadata"]
    back = rosbag2_mcap_metadata(bag / "b_0.mcap")
    assert back["version"] == 9 and back["message_count"] == 600 and back["relative_file_paths"] == ["b_0.mcap"]
    assert back["topics"]["/m/surface_points"]["message_count"] == 300 and back["ros_distro"] == "jazzy"
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    assert info["relative_file_paths"] == ["b_0.mcap"] and info["message_count"] == 600
    assert info["duration"]["nanoseconds"] == 299 * 1_000_000 + 10
    assert info["starting_time"]["nanoseconds_since_epoch"] == T0
    by_name = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    assert by_name["/m/surface_points"]["message_count"] == 300
    qos = by_name["/m/surface_points"]["topic_metadata"]["offered_qos_profiles"][0]
    assert qos["reliability"] == "best_effort" and qos["depth"] == 5
    assert qos["deadline"] == {"sec": 9223372036, "nsec": 854775807}


def test_diagnostic_array_schema_has_each_dependency_once():
    text = definition_text("diagnostic_msgs/msg/DiagnosticArray")
    heads = [line for line in text.splitlines() if line.startswith("MSG: ")]
    assert heads == ["MSG: diagnostic_msgs/DiagnosticStatus", "MSG: diagnostic_msgs/KeyValue",
                     "MSG: std_msgs/Header", "MSG: builtin_interfaces/Time"]


def test_bad_calls_give_clear_errors(tmp_path):
    with pytest.raises(RecordingInputError, match="compression"):
        BagWriter(tmp_path / "x", compression="gzip")
    w = BagWriter(tmp_path / "ok")
    with pytest.raises(SchemaError, match="no_such_msgs"):
        w.add_topic("/t", "no_such_msgs/msg/Nope")
    w.add_topic("/t", "std_msgs/msg/Float64")
    w.add_topic("/t", "std_msgs/Float64")  # idempotent
    with pytest.raises(RecordingInputError, match="type of topic /t"):
        w.add_topic("/t", "std_msgs/msg/Float32")
    with pytest.raises(RecordingInputError, match="topic"):
        w.write("/other", float64_cdr(1.0), T0, T0)
    with pytest.raises(RecordingInputError, match="log_time_ns"):
        w.write("/t", float64_cdr(1.0), 0, 0)
    with pytest.raises(RecordingInputError, match="qos reliability"):
        parse_qos([{"reliability": "sometimes"}])
    assert parse_qos({"reliability": "best_effort"})[0].reliability is Reliability.BEST_EFFORT
    assert parse_qos("- durability: transient_local\n  depth: 1")[0].durability is Durability.TRANSIENT_LOCAL
    w.write("/t", float64_cdr(1.0), T0 + 5, T0)
    w.write("/t", float64_cdr(2.0), T0 + 1, T0)  # out of order: clamped so log times stay monotonic
    w.close()
    assert w.stats().log_times_clamped == 1
    with pytest.raises(RecordingError, match="closed"):
        w.write("/t", float64_cdr(1.0), T0, T0)
    times = [m.log_time for m in BagReader(tmp_path / "ok").messages()]
    assert times == [T0 + 5, T0 + 5]


def test_unwritable_or_existing_path_raises(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        if not os.access(ro, os.W_OK):  # as root permissions are not enforced
            with pytest.raises(RecordingError, match="cannot create bag directory"):
                BagWriter(ro / "bag")
    finally:
        ro.chmod(0o700)
    with pytest.raises(RecordingError, match="cannot create bag directory /proc/muscle_ros_bag"):
        BagWriter("/proc/muscle_ros_bag")  # unwritable for root too
    with pytest.raises(RecordingError, match="cannot create bag directory"):
        BagWriter("/dev/null/bag")
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("x")
    with pytest.raises(RecordingError, match="not empty"):
        BagWriter(tmp_path / "full")
    (tmp_path / "afile").write_text("x")
    with pytest.raises(RecordingError, match="not a directory"):
        BagWriter(tmp_path / "afile")


DISK_FULL_CHILD = textwrap.dedent("""
    import resource, signal, sys, time
    sys.path.insert(0, sys.argv[2])
    from recording_support import joint_state_cdr
    from muscle_ros.recording import BagWriter, RecordingError
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)       # get EFBIG instead of being killed
    resource.setrlimit(resource.RLIMIT_FSIZE, (150_000, 150_000))   # the "disk" holds 150 kB
    w = BagWriter(sys.argv[1], chunk_size=16 * 1024)
    w.add_topic("/sp", "sensor_msgs/msg/JointState")
    raised = None
    for i in range(20000):
        try:
            w.write("/sp", joint_state_cdr(i), 1_000 + i, 1_000 + i)
        except RecordingError as exc:
            raised = (i, str(exc))
            break
        if i % 500 == 0:
            time.sleep(0.01)
    assert raised is not None, "no error reported"
    assert w.error is not None
    try:
        w.close()
    except RecordingError:
        print("CLOSE-RAISED")
    print("CALLER-SURVIVED", raised[0], raised[1])
""")


def test_disk_full_stops_recording_not_the_caller(tmp_path):
    proc = subprocess.run([sys.executable, "-c", DISK_FULL_CHILD, str(tmp_path / "bag"), str(SUPPORT)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "CALLER-SURVIVED" in proc.stdout and "CLOSE-RAISED" in proc.stdout
    assert "File too large" in proc.stdout or "stopped" in proc.stdout
    # What was written up to the failure is recoverable
    from muscle_ros.recording import recover

    summary = recover(tmp_path / "bag")
    assert summary.messages > 100
    assert len(read_all_rosbags(tmp_path / "bag")) == summary.messages


def test_write_queues_for_the_background_thread(tmp_path, monkeypatch):
    """The node writes ~6 messages per 1 ms tick from its loop: write() only queues, and the
    chunking, compression and file I/O run on the writer's thread (not the caller's, whose tick
    they would delay); every queued message reaches the file.  What recording costs a tick (write()
    and the writer's thread) is a benchmark's: ``python -m muscle_ros.bench.tick_phases``, its
    recording phase; no time is measured here."""
    import threading

    from muscle_ros.recording.mcapfile import McapFile

    on: dict[str, list[str]] = {"add_message": [], "file write": []}

    def spy(what, real):
        def call(*args, **kwargs):
            on[what].append(threading.current_thread().name)
            return real(*args, **kwargs)
        return call

    w = BagWriter(tmp_path / "perf")
    monkeypatch.setattr(McapFile, "add_message", spy("add_message", McapFile.add_message))
    monkeypatch.setattr(McapFile, "_write", spy("file write", McapFile._write))
    w.add_topic("/sp", "sensor_msgs/msg/JointState")
    data = joint_state_cdr(3)
    for i in range(6000):
        w.write("/sp", data, T0 + i, T0 + i)
        if i % 6 == 5:
            time.sleep(0.0005)          # a tick's worth of messages, then the rest of the tick
    w.close()
    writer_thread = f"bag-writer:{w.path.name}"
    assert on["add_message"] == [writer_thread] * 6000
    assert on["file write"] and set(on["file write"]) == {writer_thread}
    assert w.stats().messages_written == 6000
    assert len(read_all_rosbags(tmp_path / "perf")) == 6000


def test_exit_without_close_still_finishes_the_bag(tmp_path):
    """An uncaught exception in the recording process: atexit closes the bag properly."""
    code = textwrap.dedent(f"""
        import sys
        sys.path.insert(0, {str(SUPPORT)!r})
        from recording_support import float64_cdr
        from muscle_ros.recording import BagWriter
        w = BagWriter({str(tmp_path / "bag")!r})
        w.add_topic("/a", "std_msgs/msg/Float64")
        for i in range(500):
            w.write("/a", float64_cdr(float(i)), 1000 + i, 1000 + i)
        raise SystemExit("crash without close()")
    """)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 1 and "crash without close" in proc.stderr
    assert len(read_all_rosbags(tmp_path / "bag")) == 500


def test_rosbag2_reader_port_rejects_a_wrapped_record(tmp_path):
    """The port of rosbag2_storage_mcap's read_metadata fails on the earlier, wrapped text."""
    from mcap.writer import Writer

    path = tmp_path / "wrapped.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile="ros2", library="test")
        w.add_metadata("rosbag2", {"serialized_metadata": "rosbag2_bagfile_information:\n  version: 9\n"})
        w.finish()
    with pytest.raises(KeyError, match="version"):
        rosbag2_mcap_metadata(path)
