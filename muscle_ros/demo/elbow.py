"""``muscle-ros demo --closed-loop``: an elbow plant driven by an antagonist muscle pair over DDS.

One muscle group node process ``/elbow/muscles`` with two joint-space muscles (biceps r > 0,
triceps r < 0, config/elbow_closed_loop.yaml) subscribes to ``/joint_states`` and publishes
``joint_torques`` (their sum on the elbow), ``muscles/moment`` and ``muscles/state``.  This
process is the plant node and the controller: at 1 kHz (absolute deadlines) it integrates
I·q̈ = τ − m·g·l·cos(q) − b·q̇ (muscle_ros.model.plant) with the latest joint torque
received, publishes the angle (header.stamp = the plant tick's time); at 100 Hz a PID
controller with co-contraction sets both activations (biceps a0 + u, triceps a0 − u, clipped;
one ``muscles/activation`` array).  Everything it publishes and receives
goes to one rosbag2 MCAP bag; ``plot_closed_loop`` draws angle and target, activations,
muscle tensions and joint torque.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from .. import CONFIG_DIR
from ..model.plant import ElbowPlant, PlantState
from ..ros.runtime.timing import Scheduler

from ..clients.rt import fifo

__all__ = ["CONFIG_FILE", "ClosedLoopConfig", "load_config", "plot_closed_loop", "run_closed_loop"]

CONFIG_FILE = CONFIG_DIR / "elbow_closed_loop.yaml"
_NS = "/elbow"
_GROUP_NODE = "muscles"
_JOINT = "elbow"


@dataclass(frozen=True)
class MuscleSpec:
    name: str
    form: str
    moment_arm: float
    joint_ref: float


@dataclass(frozen=True)
class ClosedLoopConfig:
    plant: ElbowPlant
    initial_angle: float
    rate_hz: float
    controller_rate_hz: float
    muscles: tuple[MuscleSpec, ...]
    cocontraction: float
    kp: float
    kd: float
    ki: float
    targets: tuple[tuple[float, float], ...]
    duration_s: float
    torque_max_age_ms: float = 10.0

    def target(self, t: float) -> float:
        q = self.targets[0][1]
        for t0, v in self.targets:
            if t >= t0:
                q = v
        return q


def load_config(path: str | os.PathLike[str] = CONFIG_FILE) -> ClosedLoopConfig:
    d: Mapping[str, Any] = yaml.safe_load(Path(path).read_text())
    c = d["controller"]
    muscles = tuple(MuscleSpec(n, str(m.get("form", "M1_I_A1")), float(m["moment_arm"]), float(m.get("joint_ref", 0.0)))
                    for n, m in d["muscles"].items())
    return ClosedLoopConfig(
        plant=ElbowPlant.from_dict(d.get("plant", {})), initial_angle=float(d.get("initial_angle", 0.0)),
        rate_hz=float(d.get("rate_hz", 1000.0)), controller_rate_hz=float(d.get("controller_rate_hz", 100.0)),
        muscles=muscles, cocontraction=float(c["cocontraction"]), kp=float(c["kp"]), kd=float(c["kd"]),
        ki=float(c.get("ki", 0.0)),
        targets=tuple((float(t), float(v)) for t, v in c["targets"]), duration_s=float(d.get("duration_s", 6.0)),
        torque_max_age_ms=float(d.get("torque_max_age_ms", 10.0)))


def _start_group(cfg: ClosedLoopConfig, out: Path, env: Mapping[str, str]) -> subprocess.Popen[bytes]:
    """One group node with every muscle of the config as a joint-space muscle on the elbow."""
    argv = [sys.executable, "-m", "muscle_ros.group", "--ros-args", "-r", f"__ns:={_NS}",
            "-r", f"__node:={_GROUP_NODE}", "-p", f"muscles:=[{','.join(m.name for m in cfg.muscles)}]",
            "-p", f"rate_hz:={cfg.rate_hz}", "-p", "stale_timeout_s:=0.5"]
    for m in cfg.muscles:
        argv += ["-p", f"{m.name}.form:={m.form}", "-p", f"{m.name}.drive:=displacement",
                 "-p", f"{m.name}.joint:={_JOINT}",
                 "-p", f"{m.name}.moment_arm:={m.moment_arm}", "-p", f"{m.name}.joint_ref:={m.joint_ref}"]
    log = open(out / f"{_GROUP_NODE}.log", "w")  # noqa: SIM115 - the child keeps it open
    return subprocess.Popen(argv, env=dict(env), stdout=log, stderr=subprocess.STDOUT)


def run_closed_loop(out: Path, cfg: ClosedLoopConfig | None = None, domain_id: int | None = None,
                    log: Any = sys.stdout) -> Path:
    """Run the loop for cfg.duration_s; returns the bag directory."""
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64, Float64MultiArray

    from ..recording import BagWriter, serialize_cdr
    from ..clients.group_probe import GroupProbe

    cfg = cfg or load_config()
    out.mkdir(parents=True, exist_ok=True)
    bag = out / "bag"
    domain = domain_id if domain_id is not None else int(os.environ.get("ROS_DOMAIN_ID", "0"))
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain), "PYTHONUNBUFFERED": "1"}
    procs = [_start_group(cfg, out, env)]
    outputs = ("joint_torques", "moment", "state")          # roles of the group topics recorded
    try:
        with fifo():       # this thread (and the DDS threads the probe starts) below the nodes' 20
            probe = GroupProbe(domain, _NS, listen=outputs, name="elbow_plant")
            topic_of = {t.name.rsplit("/", 1)[-1]: f"{_NS}/{t.name}" for t in probe.contract.outputs() if t.relative}
            try:
                js_pub = probe.node.create_publisher(JointState, "/joint_states", 10)
                end = time.monotonic() + 90
                state = PlantState(cfg.initial_angle, 0.0)
                msg = JointState()
                msg.name = [_JOINT]
                period_ns = int(round(1e9 / cfg.rate_hz))
                print(f"waiting for the muscle group {_NS}/{_GROUP_NODE} ...", file=log, flush=True)
                while js_pub.get_subscription_count() < 1 or probe.pubs["activation"].get_subscription_count() < 1 \
                        or not all(probe.received[r] for r in outputs):
                    if time.monotonic() > end:
                        raise RuntimeError("the muscle group node did not come up within 90 s")
                    msg.position, msg.velocity = [state.q], [0.0]
                    js_pub.publish(msg)
                    time.sleep(0.01)
                sent_js: list[tuple[int, float, float]] = []
                sent_a: list[tuple[int, list[float]]] = []
                torques = probe.received["joint_torques"]
                targets: list[tuple[int, float]] = []
                ctrl_every = max(1, int(round(cfg.rate_hz / cfg.controller_rate_hz)))
                n_ticks = int(round(cfg.duration_s * cfg.rate_hz))
                sys_off = time.time_ns() - time.monotonic_ns()
                t0 = time.monotonic_ns() + 20_000_000
                late_max = 0
                integral = 0.0
                h = 1.0 / cfg.rate_hz
                print(f"closed loop for {cfg.duration_s:g} s at {cfg.rate_hz:g} Hz ...", file=log, flush=True)
                sched = Scheduler(cfg.rate_hz, t0, max_catch_up=10)
                max_age_ns, stale_pauses = int(cfg.torque_max_age_ms * 1e6), 0
                while sched.next_index < n_ticks:
                    wait = sched.next_deadline() - time.monotonic_ns()
                    if wait > 0:
                        time.sleep(wait * 1e-9)
                    d = sched.due(time.monotonic_ns())
                    for k in range(d.first_index, min(d.first_index + d.run, n_ticks)):
                        due = sched.deadline(k)
                        torque = deserialize_message(torques[-1].data, JointState)
                        if _stamp_ns(torque) < due + sys_off - max_age_ns:
                            # The muscles' torque is older than the plant's time by more than the loop
                            # tolerates (a delay of ~20-30 ms in this loop makes it unstable): a loaded
                            # machine starved the group node or this receiver.  A simulated plant waits
                            # (as a lockstep simulator would) instead of integrating a stale torque.
                            _wait_fresh(torques, due + sys_off - max_age_ns)
                            stale_pauses += 1
                            sched.next_index = k
                            sched.resume_at(time.monotonic_ns())
                            break
                        late_max = max(late_max, time.monotonic_ns() - due)
                        tau = torque.effort[0]                                           # Σ τ on the elbow
                        state = cfg.plant.step(state, tau, h)
                        stamp = due + period_ns + sys_off        # the plant state is for the end of the step
                        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
                        msg.position, msg.velocity = [state.q], [state.q_dot]
                        js_pub.publish(msg)
                        sent_js.append((stamp, state.q, state.q_dot))
                        if k % ctrl_every == 0:
                            t = k * h
                            q_t = cfg.target(t)
                            integral += (q_t - state.q) / cfg.controller_rate_hz
                            u = cfg.kp * (q_t - state.q) + cfg.ki * integral - cfg.kd * state.q_dot
                            now = time.time_ns()
                            targets.append((now, q_t))
                            acts = [min(1.0, max(0.0, cfg.cocontraction + (u if m.moment_arm > 0 else -u)))
                                    for m in cfg.muscles]
                            probe.publish("activation", acts)
                            sent_a.append((now, acts))
                time.sleep(0.3)
                probe.stop_receiving()
                w = BagWriter(bag)
                w.add_topic("/joint_states", "sensor_msgs/msg/JointState")
                w.add_topic(f"{_NS}/target_angle", "std_msgs/msg/Float64")
                act_topic = f"{_NS}/muscles/activation"
                w.add_topic(act_topic, "std_msgs/msg/Float64MultiArray")
                for r in outputs:
                    w.add_topic(topic_of[r], "sensor_msgs/msg/JointState")
                w.add_metadata("muscle_ros_closed_loop", {"config": json.dumps(yaml.safe_load(CONFIG_FILE.read_text())),
                                                          "plant_late_max_ms": f"{late_max / 1e6:.3f}",
                                                          "stale_torque_pauses": str(stale_pauses)})
                rows: list[tuple[int, str, bytes]] = []    # the writer wants log times in order
                for stamp, q, qd in sent_js:
                    m = JointState()
                    m.header.stamp.sec, m.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
                    m.name, m.position, m.velocity = [_JOINT], [q], [qd]
                    rows.append((stamp, "/joint_states", serialize_cdr(m)))
                rows += [(t, f"{_NS}/target_angle", serialize_cdr(Float64(data=q_t))) for t, q_t in targets]
                rows += [(t, act_topic, serialize_cdr(Float64MultiArray(data=a))) for t, a in sent_a]
                for r in outputs:
                    rows += [(x.recv_ns, topic_of[r], x.data) for x in probe.received[r] if x.recv_ns >= sys_off + t0]
                rows.sort(key=lambda row: row[0])
                for t, topic, data in rows:
                    w.write(topic, data, t, t)
                w.close()
                print(f"plant ticks {len(sent_js)} of {n_ticks} ({sched.skipped} skipped: the plant paused), "
                      f"plant late max {late_max / 1e6:.2f} ms, {stale_pauses} pauses for a stale torque; bag {bag}",
                      file=log, flush=True)
            finally:
                probe.close()
    finally:
        for p in procs:
            p.send_signal(signal.SIGINT)
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
    return bag


def _stamp_ns(msg: Any) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def _wait_fresh(received: Any, newer_than_ns: int, timeout_s: float = 10.0) -> None:
    """Until the latest received joint torque is stamped after ``newer_than_ns`` (ROS time)."""
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    end = time.monotonic() + timeout_s
    while _stamp_ns(deserialize_message(received[-1].data, JointState)) < newer_than_ns:
        if time.monotonic() > end:
            raise RuntimeError(f"no joint torque newer than the plant's time within {timeout_s:g} s")
        time.sleep(0.0005)


def _tick_time_ns(d: Any, log_time: float) -> float:
    """A decoded message's header stamp in ns, or ``log_time`` if it has none (or it is unset)."""
    st = d.get("header", {}).get("stamp") if isinstance(d, dict) else None
    ns = int(st["sec"]) * 1_000_000_000 + int(st["nanosec"]) if st else 0
    return ns or log_time


def plot_closed_loop(bag: Path, png: Path) -> Path:
    """Angle and target, activations, muscle tensions (−P_kurcz) and joint torques from the bag."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from ..plots import Gaps
    from ..recording import BagReader
    from ..recording.cdr_decode import decode_cdr

    r = BagReader(bag)
    series: dict[str, list[tuple[float, Any]]] = {}
    for m in r.messages():
        d = decode_cdr(m.data, r.topics[m.topic].msgtype)
        series.setdefault(m.topic, []).append((m.log_time, d))
    t0 = min(v[0][0] for v in series.values())

    def ts(topic: str, f: Any, gaps: bool = True) -> tuple[Any, Any]:
        """Time and values of ``topic``; ``gaps``: NaN where samples are missing (Gaps: > 1.5 median spacings)."""
        rows = series.get(topic, [])
        # the header stamp where there is one (the tick's time on the node's grid), else the log time
        t, y = np.array([(_tick_time_ns(d, t) - t0) / 1e9 for t, d in rows]), np.array([f(d) for _, d in rows])
        if not gaps or len(t) < 2:
            return t, y
        g = Gaps(t)
        return g.t, g(y)

    fig, ax = plt.subplots(4, 1, figsize=(9, 10), sharex=True)
    t, q = ts("/joint_states", lambda d: d["position"][0])
    ax[0].plot(t, q, label="elbow angle q")
    t, qt = ts(f"{_NS}/target_angle", lambda d: d["data"], gaps=False)      # commands: a step plot
    ax[0].step(t, qt, where="post", label="target", ls="--")
    ax[0].set_ylabel("angle [rad]")
    ax[0].legend()
    state = series.get(f"{_NS}/muscles/state")
    names = [str(n) for n in (state[0][1]["name"] if state else [])]
    for i, name in enumerate(names):
        colour = f"C{(0, 3, 2, 4)[i % 4]}"
        t, a = ts(f"{_NS}/muscles/activation", lambda d, i=i: d["data"][i], gaps=False)
        ax[1].step(t, a, where="post", color=colour, label=name)
        t, f = ts(f"{_NS}/muscles/state", lambda d, i=i: -d["effort"][i])
        ax[2].plot(t, f, color=colour, label=f"{name} tension F_t = −P_kurcz")
        t, tau = ts(f"{_NS}/muscles/moment", lambda d, i=i: d["effort"][i])
        ax[3].plot(t, tau, color=colour, lw=0.8, label=f"{name} moment")
    t, tau = ts(f"{_NS}/joint_torques", lambda d: d["effort"][0])
    ax[3].plot(t, tau, color="k", label="joint torque (group sum)")
    ax[1].set_ylabel("activation")
    ax[2].set_ylabel("tension [N]")
    ax[3].set_ylabel("torque [N·m]")
    ax[3].set_xlabel("time [s]")
    for a_ in ax[1:]:
        a_.legend(fontsize=8)
    fig.suptitle("closed loop: elbow plant + one biceps/triceps muscle group node over DDS")
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)
    return png
