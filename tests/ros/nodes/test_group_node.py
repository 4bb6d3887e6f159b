"""The muscle group node as a real process over real DDS: statics of mixed muscles
against closed forms, exact re-simulation from applied_input, bad-input counters per muscle,
bad configuration, the one-process launch of config/arm_muscles.yaml, a 100-muscle group."""

from __future__ import annotations

import math
import signal
import subprocess
import time
from typing import Any

import numpy as np
import pytest

pytest.importorskip("rclpy")

from muscle_ros.model import Drive, form, form_names, make_stepper
from ros_support import assert_fields_exist, hold
from repo_paths import REPO

pytestmark = [pytest.mark.ros]

ROOT = REPO
GROUP = "muscle_ros.group"

# a: force/DES, b: force/IDE, c: displacement/DES, d: displacement/IDE (IDE on forms other tests derive)
MUSCLES = ["a", "b", "c", "d"]
ARGS = ["-r", "__ns:=/g", "-r", "__node:=muscles", "-p", "muscles:=[a,b,c,d]",
        "-p", "force_limit:=100.0", "-p", "displacement_limit:=0.1",
        "-p", "a.form:=M3_II_B2", "-p", "b.form:=M1_I_A1", "-p", "b.solver:=ide",
        "-p", "c.form:=M2_I_C3", "-p", "c.drive:=displacement",
        "-p", "d.form:=M1_II_A1", "-p", "d.solver:=ide", "-p", "d.drive:=displacement"]
FORMS = ["M3_II_B2", "M1_I_A1", "M2_I_C3", "M1_II_A1"]
SOLVERS = ["des", "ide", "des", "ide"]
DRIVES = [Drive.FORCE, Drive.FORCE, Drive.DISPLACEMENT, Drive.DISPLACEMENT]


def _stamp(m) -> int:
    return m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec


def _closed_form(chain, p_kurcz: float, a: float) -> np.ndarray:
    """Series chain at rest: element j carries T_j = P_kurcz + a w_j; x_j = Σ_{k>=j} T_k / K_k."""
    k = np.array(chain.stiffness)
    t = p_kurcz + a * np.array(chain.internal_force_weights())
    return np.cumsum((t / k)[::-1])[::-1]


@pytest.mark.parametrize("m", [1, 3, 7])
def test_preserialized_messages_equal_rclpy_serialization(m):
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import JointState

    from muscle_ros.recording import fix_cdr, serialize_cdr
    from muscle_ros.ros.nodes.preserialized import PreSerialized

    msg = JointState()
    msg.header.frame_id = "muscles"
    msg.name = [f"m{i}/x{j}" for i in range(m) for j in range(2)]
    msg.position, msg.velocity, msg.effort = [0.0] * 2 * m, [0.0] * 2 * m, [0.0] * 2 * m
    ps = PreSerialized(msg, ("position", "velocity", "effort"))
    rng = np.random.default_rng(m)
    for _ in range(3):
        vals = {f: rng.normal(size=2 * m) for f in ("position", "velocity", "effort")}
        for f, v in vals.items():
            ps.views[f][:] = memoryview(v)
        ps.set_stamp(1_700_000_123, 999_999_999)
        got = deserialize_message(ps.data(), JointState)
        for f, v in vals.items():
            setattr(msg, f, v.tolist())
        msg.header.stamp.sec, msg.header.stamp.nanosec = 1_700_000_123, 999_999_999
        ref = serialize_message(msg)
        assert ps.data() == serialize_cdr(msg)      # the exact CDR bytes (no trailing garbage)
        assert ps.data() == fix_cdr(ref, "sensor_msgs/msg/JointState")
        assert got == deserialize_message(ref, JointState)
        # rosbags (strict about the CDR length) decodes what the group publishes and records
        from rosbags.typesys import Stores, get_typestore
        decoded = get_typestore(Stores.ROS2_JAZZY).deserialize_cdr(ps.data(), "sensor_msgs/msg/JointState")
        assert decoded.effort.tolist() == vals["effort"].tolist()
        assert list(got.name) == list(msg.name) and list(got.effort) == vals["effort"].tolist()


@pytest.fixture(scope="module")
def group(module_ros, module_domain_id):
    node = module_ros.node(module_domain_id, ARGS, module=GROUP)
    probe = module_ros.group_probe(module_domain_id, "/g",
                                   listen=("state", "applied_input", "surface_points", "origin_force"))
    probe.wait_connected(timeout=240.0)     # start-up derives IDE coefficients (a fresh cache)
    yield node, probe
    module_ros.close()                      # (the module's other nodes are the bad configurations')
    assert node.stop() == 0, node.output


@pytest.mark.slow
def test_statics_of_mixed_muscles_and_exact_resimulation(group):
    _node, probe = group
    assert probe.probe.call_reset("/g/muscles").success
    p_zew = [7.5, -3.0, 0.0, 0.0]
    act = [0.6, 0.2, 0.8, 1.0]
    x_cmd = [0.0, 0.0, -0.004, 0.0]
    hold(probe, {"external_force": p_zew, "activation": act, "insertion_displacement": x_cmd}, 3.0)
    state = {_stamp(m): m for _t, m in probe.messages("state")}
    applied = sorted(((_stamp(m), np.array(m.position).reshape(4, 6)) for _t, m in probe.messages("applied_input")),
                     key=lambda r: r[0])
    first = max(i for i, (_s, a) in enumerate(applied) if np.all(a[:, 4] == 1.0))      # the reset
    rows = applied[first:]
    stamps = np.array([s for s, _ in rows])
    assert np.all(np.diff(stamps) % 1_000_000 == 0) and np.all(np.diff(stamps) > 0)   # on the tick grid
    # re-simulate the ticks received without a gap (a loaded machine may lose or skip one)
    steps = np.array([a[0, 4] for _s, a in rows])
    gap = np.flatnonzero(np.diff(steps) != 1.0)
    contiguous = rows[: gap[0] + 1] if gap.size else rows
    assert len(contiguous) >= 200, (len(contiguous), len(rows))
    assert all(np.all(a[:, 4] == a[0, 4]) for _s, a in rows)          # one step index for all muscles
    last = state[max(set(state) & set(stamps.tolist()))]
    assert list(last.name) == MUSCLES
    chains = [form(f) for f in FORMS]
    for i, ch in enumerate(chains):
        if DRIVES[i] is Drive.FORCE:        # P_kurcz = -P_zew, x_0 from the series chain
            assert last.effort[i] == pytest.approx(-p_zew[i], rel=1e-3)
            x0 = _closed_form(ch, -p_zew[i], act[i])[0]
            assert last.position[i] == pytest.approx(x0, rel=1e-3)
        else:                               # isometric force at the imposed x_0
            k = np.array(ch.stiffness)
            pk = (x_cmd[i] - np.sum(act[i] * np.array(ch.internal_force_weights()) / k)) / np.sum(1 / k)
            assert last.effort[i] == pytest.approx(pk, rel=1e-3)
            assert last.position[i] == x_cmd[i]
    # every published tick again, offline, from applied_input with the single-muscle Stepper
    steppers = [make_stepper(ch, s, 1000.0) for ch, s in zip(chains, SOLVERS, strict=False)]
    points = {_stamp(m): m for _t, m in probe.messages("surface_points")}
    compared = 0
    for stamp, a in contiguous:
        for i, st in enumerate(steppers):
            if a[i, 4] == 1.0:
                st.reset()
            st.step(a[i, 0], a[i, 1], a[i, 2], Drive.FORCE if a[i, 3] == 0.0 else Drive.DISPLACEMENT)
        if stamp in state and stamp in points:
            m, pts = state[stamp], points[stamp]
            want = np.concatenate([st.out for st in steppers])
            got = np.concatenate([np.concatenate([np.array(pts.position)[lo:hi], np.array(pts.velocity)[lo:hi],
                                                  np.array(pts.effort)[lo:hi]]) for lo, hi in _spans(chains)])
            want_pts = np.concatenate([st.out[:3 * st.n] for st in steppers])
            np.testing.assert_allclose(got, want_pts, rtol=1e-12, atol=1e-12 * np.abs(want).max())
            np.testing.assert_allclose(m.effort, [st.p_kurcz for st in steppers], rtol=1e-12, atol=1e-9)
            compared += 1
    assert compared >= 0.5 * len(contiguous)           # (a loaded client may miss some of the 4 streams)


def _spans(chains):
    lo = 0
    for ch in chains:
        yield lo, lo + ch.n
        lo += ch.n


@pytest.mark.slow
def test_bad_inputs_are_counted_per_muscle_and_the_node_keeps_running(group):
    node, probe = group
    probe.publish("activation", [0.1, 0.2, 0.3])                        # wrong length: all muscles
    probe.publish("external_force", [1.0, math.nan, 2.0, 3.0])          # b: NaN
    probe.publish("insertion_displacement", [0.0, 0.0, 0.5, -0.001])    # c: beyond 0.1 m
    probe.publish("activation", [0.5, 0.5, 0.5, 7.0])                   # d: clamped
    end = time.monotonic() + 10.0
    want = None
    while time.monotonic() < end:
        st = {m: probe.statuses(f"/g/{m}: muscle") for m in MUSCLES}
        if all(st.values()) and all(int(st[m][-1]["activation.rejected_length"]) >= 1 for m in MUSCLES) \
                and int(st["c"][-1]["insertion_displacement.rejected_range"]) >= 1 \
                and int(st["d"][-1]["activation.clamped"]) >= 1:
            want = {m: st[m][-1] for m in MUSCLES}
            break
        time.sleep(0.2)
    assert want is not None, "per-muscle diagnostics did not show the rejections"
    assert [int(want[m]["external_force.rejected_nonfinite"]) for m in MUSCLES] == [0, 1, 0, 0]
    assert [int(want[m]["insertion_displacement.rejected_range"]) for m in MUSCLES] == [0, 0, 1, 0]
    assert [int(want[m]["activation.rejected_length"]) for m in MUSCLES] == [1, 1, 1, 1]
    assert [int(want[m]["activation.clamped"]) for m in MUSCLES] == [0, 0, 0, 1]
    assert [want[m]["_hardware_id"] for m in MUSCLES] == FORMS
    assert [want[m]["solver"] for m in MUSCLES] == SOLVERS
    g = probe.statuses("/g/muscles: muscle group")[-1]
    assert int(g["muscles"]) == 4 and int(g["activation.wrong_length"]) >= 1
    assert int(g["rejected_inputs"]) >= 4 + 1 + 1
    n0 = len(probe.received["state"])
    time.sleep(0.5)
    assert node.alive() and len(probe.received["state"]) > n0 + 100


@pytest.mark.slow
def test_graph_matches_the_group_contract_and_drive_is_settable_per_muscle(group):
    from muscle_ros.ros.contract import Direction, load_group_contract

    _node, probe = group
    g = probe.node
    end = time.monotonic() + 10
    while ("muscles", "/g") not in g.get_node_names_and_namespaces():
        assert time.monotonic() < end
        time.sleep(0.05)
    pubs = dict(g.get_publisher_names_and_types_by_node("muscles", "/g"))
    subs = dict(g.get_subscriber_names_and_types_by_node("muscles", "/g"))
    contract = load_group_contract().for_node(joint_space=False)
    for t in contract.topics:
        table = subs if t.direction is Direction.IN else pubs
        assert table.get(t.resolved("/g", "muscles")) == [t.type], (t.name, table)
        assert_fields_exist(t)
    extra = set(pubs) - {t.resolved("/g", "muscles") for t in contract.outputs()} - {"/rosout", "/parameter_events"}
    assert not extra, extra                                  # per_muscle_topics is off by default
    services = dict(g.get_service_names_and_types_by_node("muscles", "/g"))
    assert services.get("/g/muscles/reset") == ["std_srvs/srv/Trigger"]
    # run-time: <muscle>.drive (state carries over); everything else read-only
    res = probe.probe.set_parameters({"a.drive": "displacement"}, "/g/muscles")
    assert res.results[0].successful, res.results[0].reason
    bad = probe.probe.set_parameters({"a.drive": "sideways"}, "/g/muscles")
    assert not bad.results[0].successful and "force, displacement" in bad.results[0].reason
    ro = probe.probe.set_parameters({"rate_hz": 10.0}, "/g/muscles")
    assert not ro.results[0].successful and "read-only" in ro.results[0].reason
    end = time.monotonic() + 5
    while time.monotonic() < end:
        rows = [np.array(m.position).reshape(4, 6) for _t, m in probe.messages("applied_input")[-20:]]
        if rows and rows[-1][0, 3] == 1.0 and rows[-1][1, 3] == 0.0:
            break
        time.sleep(0.05)
    else:
        raise AssertionError("a.drive did not switch to displacement")
    assert probe.probe.set_parameters({"a.drive": "force"}, "/g/muscles").results[0].successful


BAD_CONFIGURATIONS = {
    "b.solver": ["-p", "muscles:=[a,b]", "-p", "b.solver:=rk4"],
    "a.colour": ["-p", "muscles:=[a,b]", "-p", "a.colour:=red"],
    "c.form": ["-p", "muscles:=[a,b]", "-p", "c.form:=M1_I_A1"],
    "a.form": ["-p", "muscles:=[a]", "-p", "a.form:=M9_X_Z9"],
}


@pytest.fixture(scope="module")
def badly_configured(module_ros, module_domain_id):
    """Every bad configuration's group node, started together (each only parses and exits)."""
    nodes = {key: module_ros.node(module_domain_id, args, module=GROUP) for key, args in BAD_CONFIGURATIONS.items()}
    for node in nodes.values():
        node.proc.wait(timeout=120)
    return {key: node.stop() for key, node in nodes.items()}, nodes


@pytest.mark.parametrize("needle", list(BAD_CONFIGURATIONS))
def test_bad_configuration_exits_2_naming_the_muscle_key(badly_configured, needle):
    codes, nodes = badly_configured
    node = nodes[needle]
    assert codes[needle] == 2, node.output
    assert f"parameter '{needle}'" in node.output and "allowed:" in node.output, node.output
    assert "Traceback" not in node.output


@pytest.mark.slow
def test_one_process_launch_of_the_arm_config(ros, domain_id):
    launch = ros.node(domain_id, module="muscle_ros",
                      extra_args=["launch", str(ROOT / "config" / "arm_muscles.yaml"), "--one-process"])
    proc = launch.proc
    names = ("biceps", "triceps", "brachialis", "deltoid")
    probe = ros.probe(domain_id, bases=tuple(f"/arm/{n}" for n in names), listen=("applied_input",),
                      name="onep_probe")
    probe.wait_connected(timeout=120.0)
    kids = subprocess.run(["pgrep", "-P", str(proc.pid)], capture_output=True, text=True,
                          check=False).stdout.split()
    assert len(kids) == 1                                        # one process for all four muscles
    end = time.monotonic() + 10
    seen = None
    while time.monotonic() < end and seen is None:
        probe.publish("/arm/brachialis/activation", 0.25)
        time.sleep(0.05)
        for _t, m in probe.messages("/arm/brachialis/applied_input")[-50:]:
            if m.position[1] == 0.25:
                seen = m
    assert seen is not None and seen.position[3] == 1.0            # brachialis: displacement drive
    end = time.monotonic() + 20
    while not all(probe.diagnostics(f"/arm/{n}") for n in names) and time.monotonic() < end:
        time.sleep(0.2)                      # 1 Hz, and late on a loaded machine
    assert {d["form"] for d in probe.diagnostics("/arm/biceps")} == {"M1_I_A1"}
    assert {d["solver"] for d in probe.diagnostics("/arm/brachialis")} == {"ide"}
    assert {d["form"] for d in probe.diagnostics("/arm/triceps")} == {"M3_I_B2"}
    (rc,) = ros.close(timeout=30.0)
    text = launch.output
    assert rc == 0, text
    assert "[/arm/muscles] " in text and "started 1 node(s): /arm/muscles" in text


@pytest.mark.slow
def test_a_hundred_muscle_group_keeps_ticking(ros, domain_id):
    """Loose functional check only (timing targets belong to ``muscle-ros bench-node --group``)."""
    m = 100
    forms = form_names()
    args = ["-r", "__ns:=/h", "-r", "__node:=muscles", "-p", f"muscles:=[{','.join(f'm{i}' for i in range(m))}]"]
    for i in range(m):
        args += ["-p", f"m{i}.form:={forms[i % len(forms)]}"]
        if i % 3 == 1:
            args += ["-p", f"m{i}.drive:=displacement"]
        if i % 10 == 5:
            args += ["-p", f"m{i}.solver:=ide", "-p", f"m{i}.form:={'M1_I_A1' if i % 20 == 5 else 'M1_II_A1'}"]
    node = ros.node(domain_id, args, module=GROUP)
    probe = ros.group_probe(domain_id, "/h", listen=("state",), name="hundred_probe")
    probe.wait_connected(timeout=180.0)
    t0 = time.monotonic()
    probe.received["state"].clear()
    while time.monotonic() - t0 < 3.0:
        probe.publish("activation", np.full(m, 0.5))
        time.sleep(0.01)
    probe.stop_receiving()
    msgs = probe.messages("state")
    stamps = np.array(sorted({_stamp(x) for _t, x in msgs}))
    grid = (stamps[-1] - stamps[0]) // 1_000_000 + 1
    assert len(msgs[-1][1].name) == m
    assert len(stamps) >= 0.5 * grid and grid >= 1500, (len(stamps), grid)
    assert np.all(np.diff(stamps) % 1_000_000 == 0)
    assert node.alive()
    (rc,) = ros.close()
    assert rc == 0, node.output


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_saturated_recording_group_stops_cleanly_with_a_complete_bag(ros, domain_id, tmp_path, sig):
    """As the single node (test_ros_shutdown): an unreachable rate, recording; an ordered stop,
    the overload said on the terminal, and a bag whose every topic re-reads with rosbags."""
    pytest.importorskip("rosbags")
    from rosbags.rosbag2 import Reader

    bag = tmp_path / f"group_{sig.name}"
    log = tmp_path / "group.log"
    node = ros.node(domain_id, ["-p", "muscles:=[a,b,c]", "-p", "c.form:=M3_II_C3", "-p", "rate_hz:=200000.0",
                                "-p", "diagnostics_rate_hz:=20.0", "-p", f"record:={bag}"],
                    module=GROUP, log_path=str(log))
    end = time.monotonic() + 120
    while "loop overloaded" not in log.read_text():
        assert time.monotonic() < end and node.alive(), log.read_text()
        time.sleep(0.05)
    time.sleep(0.3)
    rc = node.stop(sig, timeout=15.0)
    assert rc == 0, node.output
    assert "Traceback" not in node.output and "is unreachable here" in node.output
    with Reader(bag) as reader:
        counts = dict.fromkeys((c.topic for c in reader.connections), 0)
        for conn, _t, _raw in reader.messages():
            counts[conn.topic] += 1
    # (no count of /diagnostics: at a saturated rate the writer's queue may drop them, by design)
    assert counts["/muscles/state"] > 100 and counts["/muscles/applied_input"] > 100
    import yaml

    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["message_count"] == sum(counts.values())
    raw = b"".join(p.read_bytes() for p in bag.glob("*.mcap"))      # MCAP metadata records are not compressed
    assert b"M3_II_C3" in raw and b"applied_input_layout" in raw and b'"solver": "des"' in raw


def test_preserialized_origin_force_layout_is_exact_cdr():
    """An effort-only JointState (muscles/origin_force): this build's serialize_message appends
    8 bytes of uninitialised memory to it, which rosbags rejects; the group publishes exact CDR."""
    from rosbags.typesys import Stores, get_typestore
    from sensor_msgs.msg import JointState

    from muscle_ros.ros.nodes.preserialized import PreSerialized

    msg = JointState()
    msg.header.frame_id = "muscles"
    msg.name = [f"m{i}" for i in range(4)]
    msg.effort = [0.0] * 4
    ps = PreSerialized(msg, ("effort",))
    ps.views["effort"][:] = memoryview(np.array([-1.0, -2.0, -3.0, -4.0]))
    decoded = get_typestore(Stores.ROS2_JAZZY).deserialize_cdr(ps.data(), "sensor_msgs/msg/JointState")
    assert decoded.effort.tolist() == [-1.0, -2.0, -3.0, -4.0] and list(decoded.name) == msg.name


@pytest.mark.parametrize("typ, field, stamped", [("geometry_msgs/msg/WrenchStamped", "wrench.force.x", True),
                                                 ("geometry_msgs/msg/PointStamped", "point.x", True),
                                                 ("std_msgs/msg/Float64", "data", False)])
def test_preserialized_scalar_fields_single_node_and_sender_messages(typ, field, stamped):
    """The single node's WrenchStamped outputs and a sender's Float64 / PointStamped inputs: a
    scalar field by its dotted path, the stamp (if any) patched, every other field as serialized."""
    from rclpy.serialization import deserialize_message
    from rosbags.typesys import Stores, get_typestore

    from muscle_ros.recording import serialize_cdr
    from muscle_ros.ros.contract import message_class
    from muscle_ros.ros.nodes.preserialized import PreSerialized

    cls = message_class(typ)
    msg = cls()
    if stamped:
        msg.header.frame_id = "arm"
    ps = PreSerialized(msg, (field,))
    store = get_typestore(Stores.ROS2_JAZZY)
    for value, (sec, ns) in ((-12.5, (1_700_000_000, 1)), (3.0e-9, (5, 999_999_999))):
        ps.views[field][0] = value
        if stamped:
            ps.set_stamp(sec, ns)
        ref = cls()
        obj: object = ref
        *head, last = field.split(".")
        for part in head:
            obj = getattr(obj, part)
        setattr(obj, last, value)
        if stamped:
            ref.header.frame_id = "arm"
            ref.header.stamp.sec, ref.header.stamp.nanosec = sec, ns
        assert ps.data() == serialize_cdr(ref)
        assert deserialize_message(ps.data(), cls) == ref
        store.deserialize_cdr(ps.data(), typ)            # exact length: rosbags accepts it


class _Pub:
    """A publisher stand-in: what it was sent, and a settable matched-subscription count."""

    def __init__(self, sent: list[bytes], readers: int = 1) -> None:
        self.sent, self.readers = sent, readers

    def get_subscription_count(self) -> int:
        return self.readers

    def publish(self, data: bytes) -> None:
        self.sent.append(bytes(data))


class _Rec:
    def __init__(self) -> None:
        self.written: list[tuple[str, int, bytes]] = []

    def write_raw(self, name: str, data: bytes, t: int, stamp: int) -> None:
        self.written.append((name, stamp, bytes(data)))


def _one_value_state() -> Any:
    from sensor_msgs.msg import JointState

    from muscle_ros.ros.nodes.preserialized import PreSerialized

    m = JointState()
    m.name, m.position = ["x"], [0.0]
    return PreSerialized(m, ("position",))


def test_tick_outputs_publish_an_output_every_nth_write_on_the_tick_grid():
    """TickOutputs' ``every`` (surface_points_rate_hz): that output goes out (published and recorded)
    on the first write and every N-th after it, with that tick's stamp; the others on every write."""
    from muscle_ros.ros.nodes.preserialized import TickOutputs

    sent: dict[str, list[bytes]] = {"a": [], "b": []}
    rec = _Rec()
    out = TickOutputs([(_Pub(sent["a"]), _one_value_state(), "ta"), (_Pub(sent["b"]), _one_value_state(), "tb")],
                      [], {"tb": 3})
    for i in range(7):
        out.write(i * 1_000_000, rec)
    assert len(sent["a"]) == 7 and len(sent["b"]) == 3
    assert [s for n, s, _d in rec.written if n == "tb"] == [0, 3_000_000, 6_000_000]
    with pytest.raises(ValueError):
        TickOutputs([(_Pub([]), _one_value_state(), "ta")], [], {"ta": 0})


def test_tick_outputs_send_only_to_subscribers_and_record_regardless():
    """An output nobody subscribes to is not published (nor filled) unless the node records;
    it is published from the tick its first reader is matched, with that tick's values, and
    recorded on every tick while recording whoever reads.  ``wants`` says so before the tick's
    work, for the work only that output needs (the parts' lengths)."""
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    from muscle_ros.ros.engine.buffers import float_view
    from muscle_ros.ros.nodes.preserialized import RECORD, SEND, TickOutputs

    sent: list[bytes] = []
    pub = _Pub(sent, readers=0)
    ps = _one_value_state()
    src = np.zeros(1)
    out = TickOutputs([(pub, ps, "ta")], [(ps.views["position"], float_view(src))])
    for k in range(3):                                 # no reader, not recording: nothing goes out
        src[0] = k
        assert out.plan(False) == (0,) and not out.wants("ta")
        out.write(k * 1_000_000, None)
    assert sent == [] and ps.views["position"][0] == 0.0       # not even copied into its message
    with pytest.raises(ValueError, match="into no output"):
        TickOutputs([(pub, ps, "ta")], [(_one_value_state().views["position"], float_view(src))])
    pub.readers = 1                                    # a reader matched: from this tick on
    src[0] = 3.0
    assert out.plan(False) == (SEND,) and out.wants("ta") and not out.wants("other")
    out.write(3_000_000, None)
    assert len(sent) == 1 and list(deserialize_message(sent[0], JointState).position) == [3.0]
    rec = _Rec()
    pub.readers = 0                                    # recording without a reader: recorded only
    out.write(4_000_000, rec)                          # (planned by write itself)
    assert len(sent) == 1 and [(n, s) for n, s, _d in rec.written] == [("ta", 4_000_000)]
    pub.readers = 2
    assert out.plan(True) == (SEND | RECORD,)
    out.write(5_000_000, rec)
    assert len(sent) == 2 and rec.written[-1][2] == sent[-1]


def test_tick_outputs_count_readers_of_every_output_first_then_one_output_a_tick():
    """The first tick counts every output's readers; then one output's a tick, in turn, so a
    reader that comes or goes is seen within as many ticks as there are outputs."""
    from muscle_ros.ros.nodes.preserialized import SEND, TickOutputs

    calls: list[str] = []

    class Counted(_Pub):
        def __init__(self, key: str, readers: int) -> None:
            super().__init__([], readers)
            self.key = key

        def get_subscription_count(self) -> int:
            calls.append(self.key)
            return self.readers

    a, b, c = Counted("a", 1), Counted("b", 0), Counted("c", 0)
    out = TickOutputs([(p, _one_value_state(), p.key) for p in (a, b, c)], [])
    assert out.plan(False) == (SEND, 0, 0) and calls == ["a", "b", "c"]
    out.write(0, None)
    c.readers, a.readers = 1, 0
    seen = []
    for k in range(1, 4):
        seen.append(out.plan(False))
        out.write(k, None)
    assert calls[3:] == ["b", "c", "a"]                  # ticks 1, 2, 3: one count each
    assert seen == [(SEND, 0, 0), (SEND, 0, SEND), (0, 0, SEND)]
    assert len(a.sent) == 3 and len(b.sent) == 0 and len(c.sent) == 2
