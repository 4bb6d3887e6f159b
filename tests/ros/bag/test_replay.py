"""muscle-ros replay over real DDS: a replay process, this process subscribes."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
from pathlib import Path
from types import SimpleNamespace

import pytest

rclpy = pytest.importorskip("rclpy")
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402

from muscle_ros.recording import BagWriter  # noqa: E402
from recording_support import float64_cdr, joint_state_cdr  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.slow]

T0 = 1_700_000_000_000_000_000
# Irregular gaps (ms) between the recorded activation messages.
GAPS_MS = [0, 50, 150, 20, 200, 80, 100, 30, 170, 100]
OFFSETS_MS = [sum(GAPS_MS[: i + 1]) for i in range(len(GAPS_MS))]


@pytest.fixture(scope="module")
def listener(module_domain_id):
    rclpy.init(domain_id=module_domain_id)
    node = rclpy.create_node("replay_test_listener")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    stop = threading.Event()

    def spin():
        while not stop.is_set():
            executor.spin_once(timeout_sec=0.01)

    th = threading.Thread(target=spin, daemon=True)
    th.start()
    yield node
    stop.set()
    th.join(2)
    node.destroy_node()
    rclpy.shutdown()


@pytest.fixture(scope="module")
def bag(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("replay") / "muscle_run"
    w = BagWriter(path)
    w.add_topic("/m1/activation", "std_msgs/msg/Float64")
    w.add_topic("/m1/surface_points", "sensor_msgs/msg/JointState")
    w.add_metadata("muscle_ros", {"form": "M1_I_A1"})
    for i, off in enumerate(OFFSETS_MS):
        t = T0 + off * 1_000_000
        w.write("/m1/activation", float64_cdr(float(i)), t, t)
        w.write("/m1/surface_points", joint_state_cdr(i), t + 1000, t)  # an output: not replayed by default
    w.close()
    return path


def run_replay(domain: int, bag: Path, *args: str) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    # --wait 10: start as soon as this process's subscriptions are matched (slow discovery under load)
    return subprocess.run([sys.executable, "-m", "muscle_ros", "replay", str(bag), "--wait", "10", *args],
                          capture_output=True, text=True, timeout=60, env=env)


def listen(node, topic, msg_type, qos=10):
    got: list[tuple[float, object]] = []
    sub = node.create_subscription(msg_type, topic, lambda m: got.append((time.monotonic(), m)), qos)
    return sub, got


def check_timing(got, rate):
    assert [m.data for _, m in got] == [float(i) for i in range(len(GAPS_MS))]
    t = [g[0] for g in got]
    rel = [(x - t[0]) * 1e3 for x in t]
    expected = [(o - OFFSETS_MS[0]) / rate for o in OFFSETS_MS]
    errors = [abs(a - b) for a, b in zip(rel, expected, strict=False)]
    assert max(errors) < 25.0, (rel, expected)  # ms; loaded 2-core machine
    return errors


def test_replay_original_timing_and_rate(listener, module_domain_id, bag):
    sub, got = listen(listener, "/m1/activation", Float64)
    sub_out, got_out = listen(listener, "/m1/surface_points", JointState)  # an output: must not be replayed
    try:
        proc = run_replay(module_domain_id, bag)
        assert proc.returncode == 0, proc.stderr
        time.sleep(0.2)
        err1 = check_timing(got, 1.0)
        assert got_out == []
        assert '"/m1/activation": 10' in proc.stdout
        got.clear()
        proc = run_replay(module_domain_id, bag, "--rate", "2")
        assert proc.returncode == 0, proc.stderr
        time.sleep(0.2)
        err2 = check_timing(got, 2.0)
        total1 = OFFSETS_MS[-1] - OFFSETS_MS[0]
        span2 = (got[-1][0] - got[0][0]) * 1e3
        assert span2 == pytest.approx(total1 / 2, abs=25)
        print(f"max timing error: rate 1 {max(err1):.2f} ms, rate 2 {max(err2):.2f} ms")
    finally:
        listener.destroy_subscription(sub)
        listener.destroy_subscription(sub_out)


def test_replay_clock_and_topics(listener, module_domain_id, bag):
    sub, got = listen(listener, "/clock", Clock, QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    sub2, got_sp = listen(listener, "/m1/surface_points", JointState)
    try:
        proc = run_replay(module_domain_id, bag, "--clock", "50", "--topics", "/m1/surface_points")
        assert proc.returncode == 0, proc.stderr
        time.sleep(0.2)
        assert len(got_sp) == len(GAPS_MS) and got_sp[3][1].name[0] == "x0"
        stamps = [m.clock.sec * 1_000_000_000 + m.clock.nanosec for _, m in got]
        assert len(stamps) >= 30  # ~0.9 s at 50 Hz
        assert stamps == sorted(stamps)
        assert T0 <= stamps[0] <= T0 + 60_000_000 and stamps[-1] <= T0 + (OFFSETS_MS[-1] + 60) * 1_000_000
        # bag time advances with wall time
        wall = got[-1][0] - got[0][0]
        assert (stamps[-1] - stamps[0]) / 1e9 == pytest.approx(wall, abs=0.03)
    finally:
        listener.destroy_subscription(sub)
        listener.destroy_subscription(sub2)


def test_replay_loop_until_sigint(listener, module_domain_id, bag):
    import json
    import signal

    sub, got = listen(listener, "/m1/activation", Float64)
    try:
        env = dict(os.environ, ROS_DOMAIN_ID=str(module_domain_id))
        proc = subprocess.Popen([sys.executable, "-m", "muscle_ros", "replay", str(bag), "--loop", "--rate", "4",
                                 "--wait", "10"],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
        deadline = time.monotonic() + 20
        while len(got) < 25 and time.monotonic() < deadline:
            time.sleep(0.05)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=10)
        assert proc.returncode == 0, err
        stats = json.loads(out.strip().splitlines()[-1])
        assert stats["loops"] >= 2
        values = [m.data for _, m in got]
        values = values[values.index(0.0):]  # a late message of an earlier replay may come first
        assert values[:20] == [float(i % 10) for i in range(20)]
    finally:
        listener.destroy_subscription(sub)


def test_replay_bad_arguments(module_domain_id, bag):
    env = dict(os.environ, ROS_DOMAIN_ID=str(module_domain_id))
    procs = [subprocess.Popen([sys.executable, "-m", "muscle_ros", "replay", str(bag), *args],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
             for args in (["--rate", "0"], ["--topics", "/nope"])]      # both at once: each only parses
    (_o, err_rate), (_p, err_topics) = [p.communicate(timeout=60) for p in procs]
    assert procs[0].returncode == 2 and "rate=0.0 is invalid" in err_rate
    assert procs[1].returncode == 2 and "/nope" in err_topics


def test_replay_drives_a_live_muscle_node(ros, domain_id, tmp_path):
    """A muscle recording's inputs, replayed, drive a fresh node (which records what it applied)."""
    import signal

    src = tmp_path / "inputs"
    w = BagWriter(src)
    w.add_topic("/rm/external_force", "std_msgs/msg/Float64")
    w.add_topic("/rm/activation", "std_msgs/msg/Float64")
    w.add_metadata("muscle_ros", {"form": "M2_I_A1"})
    acts = [round(0.05 * k, 2) for k in range(1, 21)]
    for k, a in enumerate(acts):  # 20 values, 30 ms apart
        t = T0 + k * 30_000_000
        w.write("/rm/external_force", float64_cdr(5.0), t, t)
        w.write("/rm/activation", float64_cdr(a), t + 1000, t)
    w.close()
    out = tmp_path / "node_run"
    node = ros.node(domain_id, ["-r", "__ns:=/rm", "-r", "__node:=muscle", "-p", "form:=M2_I_A1",
                                "-p", f"record:={out}"])
    # replay once the node ticks: inputs that reach a node before its first tick are superseded
    # by the newest one at that tick (the subscriptions match before the loop starts)
    probe = ros.probe(domain_id, bases=("/rm",), listen=("applied_input",), diagnostics=False, name="replay_wait")
    end = time.monotonic() + 60.0
    while probe.count("/rm/applied_input") == 0:
        assert time.monotonic() < end and node.alive(), node.output
        time.sleep(0.02)
    proc = run_replay(domain_id, src)
    assert proc.returncode == 0, proc.stderr
    time.sleep(0.3)
    (rc,) = ros.close(timeout=30.0)
    assert rc in (0, -signal.SIGINT), node.output
    from muscle_ros.recording import BagReader
    from muscle_ros.recording.cdr_decode import decode_cdr

    r = BagReader(out)
    received = [decode_cdr(m.data, "std_msgs/msg/Float64")["data"] for m in r.messages(["/rm/activation"])]
    assert received == acts  # the node recorded its inputs as received
    applied = [decode_cdr(m.data, "sensor_msgs/msg/JointState")["position"] for m in r.messages(["/rm/applied_input"])]
    seq = []
    for p in applied:
        if p[1] != 0.0 and (not seq or seq[-1] != p[1]):
            seq.append(float(p[1]))
    # the replayed activations were applied in order, each held for ~30 ticks; on a loaded
    # machine two of them can reach the node within one tick (the later one wins that tick), so
    # an ordered subsequence that misses at most two, and ends at the last
    it = iter(acts)
    assert all(any(a == v for a in it) for v in seq), (seq, acts)
    assert len(seq) >= len(acts) - 2 and seq[-1] == acts[-1], (seq, acts)
    assert all(p[0] == 5.0 for p in applied if p[1] != 0.0)
    # the replay-driven node's recorded outputs are exactly the offline re-simulation of what it
    # applied: same applied inputs, same DES outputs, bit for bit
    from muscle_ros.resim import compare_bag

    summary = compare_bag(out).to_json()
    for signal_name in ("p_kurcz", "f_origin", "x"):
        assert summary["des_vs_recorded"][signal_name]["max_abs"] == 0.0, summary["des_vs_recorded"]
    assert summary["des_vs_ide"]["x"]["max_rel"] < 1e-6


class _StallingNode:
    """Just enough of an rclpy node for ``replay_bag``: publishers that record what they send
    (and when, in bag time) and that stall the replay once, as a descheduled process would."""

    class _Pub:
        def __init__(self, node, topic):
            self.node, self.topic = node, topic

        def publish(self, msg):
            # the replay reuses one Clock message: keep its time as it is now
            self.node.sent.append((self.topic, msg.clock.sec * 1_000_000_000 + msg.clock.nanosec
                                   if self.topic == "/clock" else msg))
            if self.topic != "/clock" and self.node.stall_s > 0:
                time.sleep(self.node.stall_s)         # the first input's publish holds the replay up
                self.node.stall_s = 0.0

        def get_subscription_count(self):
            return 1

    def __init__(self, stall_s):
        self.stall_s = stall_s
        self.sent: list[tuple[str, object]] = []

    def create_publisher(self, cls, topic, qos):
        return self._Pub(self, topic)

    def get_clock(self):
        return SimpleNamespace(now=lambda: SimpleNamespace(nanoseconds=time.time_ns()))

    def get_logger(self):
        return SimpleNamespace(info=lambda s: None, warning=lambda s: None)


def test_a_held_up_replay_never_lets_clock_pass_an_input_or_the_bag_end(bag):
    """The first input's publish stalls the replay for 0.4 s (its next input was due 50 ms later):
    /clock waits at each input's time until that input is out, and its last value is the bag's end."""
    from muscle_ros.ros.bag.replay import ReplayOptions, replay_bag

    node = _StallingNode(stall_s=0.4)
    stats = replay_bag(node, bag, ReplayOptions(clock_hz=200.0, wait_s=0.0))
    assert stats.published == {"/m1/activation": len(OFFSETS_MS)} and stats.clock_messages > 10
    pending = 0                                        # the inputs already out when each /clock was sent
    for topic, t in node.sent:
        if topic == "/clock":
            if pending < len(OFFSETS_MS):              # never past the next input still to go out
                assert t <= T0 + OFFSETS_MS[pending] * 1_000_000, (pending, t - T0)
        else:
            pending += 1
    clocks = [t for tp, t in node.sent if tp == "/clock"]
    assert clocks == sorted(clocks) and clocks[-1] <= T0 + OFFSETS_MS[-1] * 1_000_000
    # the stall is real: wall-derived bag time ran ahead of the second input, and /clock sat at it
    assert T0 + OFFSETS_MS[1] * 1_000_000 in clocks
