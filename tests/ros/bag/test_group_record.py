"""A muscle group's recording over real DDS: `record:=` writes one bag,
`compare BAG` re-simulates every muscle exactly, `replay BAG` drives a fresh group again."""

from __future__ import annotations

import itertools
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from repo_paths import REPO

pytest.importorskip("rclpy")

pytestmark = [pytest.mark.ros, pytest.mark.slow]

GROUP = "muscle_ros.group"
MUSCLES = ["a", "b", "c", "d"]
FORMS = ["M3_II_B2", "M1_I_A1", "M2_I_C3", "M1_II_A1"]
SOLVERS = ["des", "ide", "des", "ide"]
DRIVES = ["force", "force", "displacement", "displacement"]


def _args(ns: str, record: Path) -> list[str]:
    args = ["-r", f"__ns:={ns}", "-r", "__node:=muscles", "-p", "muscles:=[a,b,c,d]",
            "-p", "force_limit:=100.0", "-p", "displacement_limit:=0.1", "-p", f"record:={record}"]
    for nm, f, s, d in zip(MUSCLES, FORMS, SOLVERS, DRIVES, strict=False):
        args += ["-p", f"{nm}.form:={f}", "-p", f"{nm}.solver:={s}", "-p", f"{nm}.drive:={d}"]
    return args


# the controller's commands: 8 stretches of 0.2 s, each muscle its own values
ACTS = [[round(0.1 + 0.1 * k, 2), round(0.9 - 0.1 * k, 2), round(0.05 * k, 2), 1.0 if k % 2 else 0.3]
        for k in range(8)]
FORCES = [[2.0 * k, -1.5 * k, 0.0, 0.0] for k in range(8)]
XCMD = [[0.0, 0.0, -0.0005 * k, 0.0004 * (k % 3)] for k in range(8)]


def _applied(bag: Path, topic_suffix: str = "muscles/applied_input") -> np.ndarray:
    from muscle_ros.recording import BagReader
    from muscle_ros.recording.cdr_decode import decode_cdr

    r = BagReader(bag)
    (topic,) = [t for t in r.topics if t.endswith(topic_suffix)]
    return np.array([decode_cdr(m.data, r.topics[topic].msgtype)["position"] for m in r.messages([topic])])


def _distinct(rows: list[tuple[float, ...]]) -> list[tuple[float, ...]]:
    out: list[tuple[float, ...]] = []
    for r in rows:
        if not out or out[-1] != r:
            out.append(r)
    return out


def _plateaus(rows: list[tuple[float, ...]], min_ticks: int = 10) -> list[tuple[float, ...]]:
    """The values held for at least ``min_ticks`` consecutive ticks, in order."""
    return [k for k, g in itertools.groupby(rows) if len(list(g)) >= min_ticks]


@pytest.fixture(scope="module")
def recorded(tmp_path_factory, module_ros, module_domain_id) -> Path:
    bag = tmp_path_factory.mktemp("group_rec") / "run"
    node = module_ros.node(module_domain_id, _args("/g", bag), module=GROUP)
    probe = module_ros.group_probe(module_domain_id, "/g", listen=("state",))
    probe.wait_connected(timeout=240.0)     # start-up may derive IDE coefficients (a fresh cache)
    for act, force, x in zip(ACTS, FORCES, XCMD, strict=False):
        end = time.monotonic() + 0.2
        while time.monotonic() < end:
            probe.publish("external_force", force)
            probe.publish("activation", act)
            probe.publish("insertion_displacement", x)
            time.sleep(0.02)
    time.sleep(0.2)
    assert module_ros.close() == [0], node.output
    return bag


def test_compare_group_bag_every_muscle_exact(recorded):
    from muscle_ros.resim import compare_bag

    s = compare_bag(recorded).to_json()
    assert s["kind"] == "group" and s["muscles"] == 4 and s["steps"] > 1000
    assert [mu["name"] for mu in s["per_muscle"]] == MUSCLES
    assert [mu["form"] for mu in s["per_muscle"]] == FORMS
    assert [mu["solver"] for mu in s["per_muscle"]] == SOLVERS
    assert [mu["drive"] for mu in s["per_muscle"]] == DRIVES
    for mu in s["per_muscle"]:
        assert mu["recorded_outputs"]["p_kurcz"] >= 0.95 * s["steps"], mu["recorded_outputs"]
        assert "lengths" in mu["recorded_vs_resim"]          # every preset has geometry
        for q, v in mu["recorded_vs_resim"].items():
            assert v["max_rel"] <= 1e-12, (mu["name"], q, v)
        for q in ("x0", "p_kurcz", "f_origin", "x", "element_force"):
            assert mu["des_vs_ide"][q]["max_rel"] <= 1e-6, (mu["name"], q, mu["des_vs_ide"][q])
        assert mu["static_states"], mu["name"]          # the 0.2 s stretches of constant inputs
    # the batched re-simulation (one BatchStepper per solver) is bitwise the per-muscle Steppers'
    from muscle_ros.resim.group import load_group_comparison

    batched, single = load_group_comparison(recorded), load_group_comparison(recorded, batched=False)
    for i in range(4):
        for solver in ("des", "ide"):
            for q, arr in batched.sim[i][solver].items():
                assert np.array_equal(arr, single.sim[i][solver][q]), (MUSCLES[i], solver, q)
    # re-simulated in blocks of muscles and its recording read from the bag per block (a whole
    # body over a minute), keeping two muscles' series: the same summary, bit for bit, the kept
    # series are the first muscles', every muscle's recorded series the same, in any order asked
    import muscle_ros.resim.group as rg

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(rg, "BLOCK_VALUES", 1)            # one muscle per block
        mp.setattr(rg, "RECORDED_VALUES", 1)         # one muscle per pass over the bag
        mp.setattr(rg, "KEPT_SIMS", 2)
        blocked = load_group_comparison(recorded)
    assert blocked.summary.to_json() == batched.summary.to_json()
    assert len(blocked.sim) == 2 and len(blocked.recorded) == 4
    assert batched.recorded.blocks == [(0, 4)] and blocked.recorded.blocks == [(0, 1), (1, 2), (2, 3), (3, 4)]
    for i in range(2):
        for q, arr in batched.sim[i]["des"].items():
            assert np.array_equal(arr, blocked.sim[i]["des"][q], equal_nan=True), (MUSCLES[i], q)
    for i in (3, 0, 2, 1, -1):
        got, want = blocked.recorded[i], batched.recorded[i]
        assert got.keys() == want.keys() and "lengths" in got
        for q, arr in want.items():
            assert np.array_equal(arr, got[q], equal_nan=True), (i, q)
    # the inputs the muscles applied are the controller's, in order
    ap = _applied(recorded).reshape(-1, 4, 6)
    seq = _distinct([tuple(r) for r in ap[:, :, 1]])
    assert [list(r) for r in seq if any(r)] == [list(map(float, a)) for a in ACTS]
    # a recording of mixed forces/displacements: the drives' columns are as configured
    assert np.all(ap[:, :, 3] == [0.0, 0.0, 1.0, 1.0])
    print(json.dumps({mu["name"]: {"recorded_vs_resim": max(v["max_rel"] for v in mu["recorded_vs_resim"].values()),
                                   "des_vs_ide": max(v["max_rel"] for v in mu["des_vs_ide"].values())}
                      for mu in s["per_muscle"]}))


def test_fit_one_muscle_of_the_group_bag(recorded, tmp_path, capsys):
    """`fit BAG --muscle c` from a start chain 0.8 x as stiff with F_max 15 N: back to M2_I_C3's values."""
    import yaml

    from muscle_ros.cli import main
    from muscle_ros.model import form

    base = form("M2_I_C3")
    start = tmp_path / "start.yaml"
    start.write_text(yaml.safe_dump({"masses": list(base.masses), "stiffness": [0.8 * k for k in base.stiffness],
                                     "max_internal_force": 15.0}))
    assert main(["fit", str(recorded), "--free", "max_internal_force,stiffness"]) == 2
    err = capsys.readouterr().err
    assert "--muscle: the group bag" in err and "a, b, c, d" in err
    assert main(["fit", str(recorded), "--muscle", "c", "--form", str(start), "--free",
                 "max_internal_force,stiffness", "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["data"]["kind"] == "group bag" and rep["data"]["muscle"] == "c"
    est = {p["name"]: p["value"] for p in rep["parameters"]}
    assert est["max_internal_force"] == pytest.approx(20.0, rel=1e-6)
    assert est["stiffness"] == pytest.approx(1.0 / 0.8, rel=1e-6)


def test_compare_cli_json_text_and_plot(recorded, tmp_path):
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    png = tmp_path / "group.png"
    proc = subprocess.run([sys.executable, "-m", "muscle_ros", "compare", str(recorded), "--json", "--plot", str(png)],
                          capture_output=True, text=True, timeout=120, env=env)
    assert proc.returncode == 0, proc.stderr
    s = json.loads(proc.stdout)
    assert [mu["name"] for mu in s["per_muscle"]] == MUSCLES
    assert s["max_rel_recorded_vs_resim"] <= 1e-12 and s["max_rel_des_vs_ide"] <= 1e-6
    assert png.stat().st_size > 10_000
    proc = subprocess.run([sys.executable, "-m", "muscle_ros", "compare", str(recorded)],
                          capture_output=True, text=True, timeout=120, env=env)
    assert proc.returncode == 0, proc.stderr
    rows = [ln.split() for ln in proc.stdout.splitlines() if ln.startswith("  ") and ln.split()[0] in MUSCLES]
    assert [r[0] for r in rows] == MUSCLES and [r[1] for r in rows] == FORMS
    assert all(float(r[6]) <= 1e-12 for r in rows)


def test_replay_group_bag_drives_a_fresh_group(ros, domain_id, recorded, tmp_path):
    """The group bag's array inputs, replayed into another namespace, drive a fresh group."""
    out = tmp_path / "again"
    node = ros.node(domain_id, _args("/h", out), module=GROUP)
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain_id)}
    proc = subprocess.run([sys.executable, "-m", "muscle_ros", "replay", str(recorded), "--wait", "120",
                           "--namespace", "/h"], capture_output=True, text=True, timeout=240, env=env)
    assert proc.returncode == 0, proc.stderr
    stats = json.loads(proc.stdout.strip().splitlines()[-1])
    assert set(stats["published"]) == {f"/g/muscles/{t}" for t in ("external_force", "activation",
                                                                    "insertion_displacement")}
    # the replay publishes every recorded input message (the recording itself may lose some of the
    # best-effort commands on a loaded machine: 71 of 80 seen in a CI dry run)
    from muscle_ros.recording import BagReader

    counts = {t: i.message_count for t, i in BagReader(recorded).topics.items() if t in stats["published"]}
    assert stats["published"] == counts, (stats["published"], counts)
    assert min(stats["published"].values()) >= 0.5 * 8 * 10
    time.sleep(0.3)
    (rc,) = ros.close()
    assert rc == 0, node.output
    src = _applied(recorded).reshape(-1, 4, 6)
    again = _applied(out).reshape(-1, 4, 6)
    # external_force, activation, insertion_displacement: the same sequence of held values (the
    # displacement is interpolated between commands - first-order hold - so compare the plateaus)
    for col in (0, 1, 2):
        want = [r for r in _plateaus([tuple(r) for r in src[:, :, col]]) if any(r)]
        got = [r for r in _plateaus([tuple(r) for r in again[:, :, col]]) if any(r)]
        assert got == want, (col, got, want)
    # each stretch held about as long as recorded (±30 ticks, ±25 % on a heavily loaded machine)
    runs_src = [len(list(g)) for _k, g in itertools.groupby(map(tuple, src[:, :, 1])) if any(_k)]
    runs_again = [len(list(g)) for _k, g in itertools.groupby(map(tuple, again[:, :, 1])) if any(_k)]
    assert len(runs_src) == len(runs_again)
    # (a stretch counts ticks: a node that skipped ticks under load shortens it, e.g. 159 recorded, 202 replayed;
    # the commands carry no stamp, so a replayer that was itself starved moves a change by its lateness:
    # 204 recorded vs 51 replayed was seen on a machine at load 10+; on an idle one they agree to 2 ticks)
    late = 2 * int(np.ceil(stats["max_lateness_ms"]))
    assert all(abs(a - b) <= max(50, 0.25 * max(a, b)) + late
               for a, b in zip(runs_src[:-1], runs_again[:-1], strict=False)), (runs_src, runs_again, stats)
    from muscle_ros.resim import compare_bag

    s = compare_bag(out).to_json()         # the replay-driven group is exact too
    assert s["node"] == "/h/muscles" and s["max_rel_recorded_vs_resim"] <= 1e-12


def test_replay_topic_selection_and_namespace_of_a_group_bag(recorded):
    from muscle_ros.recording import BagReader, RecordingError
    from muscle_ros.ros.bag.replay import ReplayOptions, default_topics, target_names

    r = BagReader(recorded)
    topics = default_topics(r)
    inputs = {f"/g/muscles/{t}" for t in ("external_force", "activation", "insertion_displacement")}
    assert {"/g/muscles/excitation", "/g/muscles/emg"} <= set(r.topics)      # recorded, never sent: not replayed
    assert set(topics) == inputs                           # no outputs, no /diagnostics
    assert all(r.topics[t].msgtype == "std_msgs/msg/Float64MultiArray" for t in topics)
    assert target_names(r, topics, None) == {t: t for t in topics}
    assert target_names(r, topics, "/arm2/") == {t: "/arm2" + t[2:] for t in topics}
    assert target_names(r, topics, "/") == {t: t[2:] for t in topics}
    with pytest.raises(RecordingError, match="not in the recorded node's namespace /g"):
        target_names(r, ["/diagnostics"], "/h")
    with pytest.raises(RecordingError, match="namespace='h' is invalid"):
        ReplayOptions(namespace="h")


def _stream(ros, domain_id, ns: str, bag: Path, param: str, seconds: float, commands: dict[str, list[float]]):
    """A recording group node with one more parameter, fed ``commands`` every 10 ms for ``seconds``,
    then stopped (exit 0 asserted); the node process."""
    node = ros.node(domain_id, [*_args(ns, bag), "-p", param], module=GROUP)
    probe = ros.group_probe(domain_id, ns, listen=("state",))
    probe.wait_connected(timeout=120.0)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        for topic, values in commands.items():
            probe.publish(topic, values)
        time.sleep(0.01)
    (rc,) = ros.close()
    assert rc == 0, node.output
    return node


def test_group_splits_its_recording_by_duration(ros, domain_id, tmp_path):
    """record_max_duration_s reaches the group's bag writer as the single node's: a 2 s limit over
    7 s leaves >= 3 complete MCAP files, read by rosbags, re-simulated exactly across the files."""
    from muscle_ros.recording import BagReader
    from muscle_ros.resim import compare_bag
    from recording_support import read_all_rosbags

    bag = tmp_path / "split"
    _stream(ros, domain_id, "/gs", bag, "record_max_duration_s:=2.0", 7.0, {"activation": [0.5, 0.5, 0.5, 0.5]})
    r = BagReader(bag)
    assert r.complete and len(r.mcap_paths) >= 3, r.mcap_paths
    assert len(read_all_rosbags(bag)) == r.message_count
    s = compare_bag(bag).to_json()
    assert s["max_rel_recorded_vs_resim"] <= 1e-12


def test_surface_points_at_their_own_rate_every_tenth_tick_recorded_and_compared(ros, domain_id, tmp_path):
    """surface_points_rate_hz: 100 at 1 kHz: muscles/surface_points is published and recorded on
    every 10th tick (stamps 10 ms apart, on the tick grid), every other output on every tick, and
    `compare` still re-simulates every muscle exactly (the points where the bag has them)."""
    from muscle_ros.recording import BagReader
    from muscle_ros.recording.cdr_decode import decode_cdr
    from muscle_ros.resim import compare_bag

    bag = tmp_path / "sparse"
    node = _stream(ros, domain_id, "/gp", bag, "surface_points_rate_hz:=100.0", 1.5,
                   {"activation": [0.5, 0.2, 0.7, 1.0], "insertion_displacement": [0.0, 0.0, -0.001, 0.0005]})
    assert "surface points at 100 Hz" in node.output
    r = BagReader(bag)

    def stamps(suffix: str) -> np.ndarray:
        (topic,) = [t for t in r.topics if t.endswith(suffix)]
        out = []
        for m in r.messages([topic]):
            st = decode_cdr(m.data, r.topics[topic].msgtype)["header"]["stamp"]
            out.append(int(st["sec"]) * 1_000_000_000 + int(st["nanosec"]))
        return np.array(out)

    pts, state = stamps("muscles/surface_points"), stamps("muscles/state")
    assert len(state) > 1000 and 0.08 <= len(pts) / len(state) <= 0.12, (len(pts), len(state))
    assert set(pts) <= set(state)                                   # on the tick grid
    gaps = np.diff(pts)
    assert np.median(gaps) == 10_000_000 and np.all(gaps % 1_000_000 == 0)
    s = compare_bag(bag).to_json()
    assert s["max_rel_recorded_vs_resim"] <= 1e-12
