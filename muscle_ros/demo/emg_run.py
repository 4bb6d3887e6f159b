"""``muscle-ros demo --emg``: a synthetic EMG burst pattern drives a muscle node over DDS.

A recording node (first_order activation dynamics, ``excitation_source: emg``, displacement drive
with the insertion held at x_0 = 0: an isometric muscle) in its own process; this process streams
the seeded burst pattern of ``signals.emg_synth.EmgBursts`` in blocks of ``block`` samples at
``emg_rate_hz`` on ``emg``, in real time, as an EMG amplifier's driver would.  Then the bag is
compared (``compare``: activation from excitation and the muscle from activation, re-simulated)
and one figure shows the raw EMG, its envelope (scipy's offline filtering of the recorded EMG,
which the node's streamed envelope equals), the excitation and the activation the node applied,
the contractile force and the belly length (``lengths``).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..signals.emg_synth import EmgBursts
from .scenario_run import DemoDir, demo_session, node_exit_ok

__all__ = ["EMG_NAMESPACE", "EmgDemoConfig", "EmgDemoRun", "emg_demo_command", "plot_emg_run", "run_emg_demo"]

EMG_NAMESPACE = "/emg_demo"
EMG_NODE = "muscle"


@dataclass(frozen=True)
class EmgDemoConfig(DemoDir):
    form: str = "M1_I_A1"
    rate_hz: float = 1000.0
    block: int = 20                     # samples per message (20 ms at 1 kHz)
    emg_max: float = 0.8                # ~ the envelope of a full-level burst (emg_synth: sqrt(2/pi))
    emg_delay_s: float = 0.03           # > the block period, so every sample is applied at its own time
    bursts: EmgBursts = field(default_factory=EmgBursts)

    def node_args(self) -> list[str]:
        return ["-r", f"__ns:={EMG_NAMESPACE}", "-r", f"__node:={EMG_NODE}", "-p", f"form:={self.form}",
                "-p", f"rate_hz:={self.rate_hz}", "-p", "drive:=displacement", "-p", f"record:={self.bag}",
                "-p", "activation_dynamics:=first_order", "-p", "excitation_source:=emg",
                "-p", f"emg_rate_hz:={self.bursts.rate_hz}", "-p", f"emg_max:={self.emg_max}",
                "-p", f"emg_delay_s:={self.emg_delay_s}"]


@dataclass(frozen=True)
class EmgDemoRun:
    blocks_sent: int                    # -1: the controller failed (``error``)
    node_exit_code: int
    error: str = ""

    @property
    def ok(self) -> bool:
        return self.blocks_sent >= 0 and node_exit_ok(self.node_exit_code)


def run_emg_demo(cfg: EmgDemoConfig, stop: Callable[[], bool], ros_args: tuple[str, ...] = ()) -> EmgDemoRun:
    """Start the node, stream the EMG blocks in real time (x_0 = 0 held), stop the node."""
    from std_msgs.msg import Float64MultiArray

    sent = 0
    with demo_session(cfg.node_args(), cfg.log) as session:
        probe = session.probe(bases=(EMG_NAMESPACE,), listen=(), diagnostics=False, name="emg_demo_amplifier",
                              ros_args=ros_args)
        try:
            probe.wait_connected(timeout=30.0)
        except TimeoutError:
            raise RuntimeError("the muscle node's input subscriptions did not appear within 30 s") from None
        probe.call_reset(f"{EMG_NAMESPACE}/{EMG_NODE}")
        pub = probe.pubs[f"{EMG_NAMESPACE}/emg"]
        period = cfg.block / cfg.bursts.rate_hz
        t0 = time.monotonic()
        for k, block in enumerate(cfg.bursts.blocks(cfg.block)):
            if stop():
                break
            pub.publish(Float64MultiArray(data=block.tolist()))
            probe.publish("insertion_displacement", 0.0)
            sent = k + 1
            time.sleep(max(0.0, t0 + (k + 1) * period - time.monotonic()))
        time.sleep(cfg.emg_delay_s + 0.2)          # the last samples' delay, then a few ticks
    return EmgDemoRun(-1 if session.error else sent, session.node_exit_code, session.error)


def _series(bag: Path, suffix: str) -> list[tuple[int, dict[str, Any]]]:
    from ..recording import BagReader
    from ..recording.cdr_decode import decode_cdr

    r = BagReader(bag)
    found = [t for t in r.topics if t.endswith("/" + suffix)]
    if not found:
        return []
    return [(m.log_time, decode_cdr(m.data, r.topics[found[0]].msgtype)) for m in r.messages([found[0]])]


def _stamp(d: dict[str, Any]) -> int:
    return int(d["header"]["stamp"]["sec"]) * 1_000_000_000 + int(d["header"]["stamp"]["nanosec"])


def plot_emg_run(bag: Path, cfg: EmgDemoConfig, png: Path) -> Path:
    """EMG, envelope, excitation, activation, contractile force and belly length of the recorded run."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..signals.emg import EmgFilter, offline_envelope

    applied = sorted(((_stamp(d), np.asarray(d["position"], float)) for _t, d in _series(bag, "applied_input")),
                     key=lambda r: r[0])
    start = max(i for i, (_s, a) in enumerate(applied) if a[4] == 1.0)            # the demo's reset
    applied = applied[start:]
    t_tick = np.array([s for s, _a in applied], dtype=np.int64)
    a_rows = np.array([a for _s, a in applied])
    force = {_stamp(d): d["wrench"]["force"]["x"] for _t, d in _series(bag, "contractile_force")}
    lengths = {_stamp(d): d["position"][1] for _t, d in _series(bag, "lengths")}
    emg_msgs = _series(bag, "emg")
    rate = cfg.bursts.rate_hz
    raw = np.concatenate([np.asarray(d["data"], float) for _t, d in emg_msgs])
    t_emg = np.concatenate([t - (len(d["data"]) - 1 - np.arange(len(d["data"]))) * 1e9 / rate
                            for t, d in emg_msgs])
    env = offline_envelope(EmgFilter(rate), raw)
    t0 = t_tick[0]
    ts, te = (t_tick - t0) / 1e9, (t_emg - t0) / 1e9
    fig, ax = plt.subplots(6, 1, figsize=(12, 13), sharex=True, constrained_layout=True)
    ax[0].plot(te, raw, lw=0.4, color="0.3")
    ax[0].set_ylabel("raw EMG")
    ax[0].set_title(f"EMG-driven {cfg.form}, isometric (x_0 = 0): seeded bursts {cfg.bursts.bursts} "
                    f"(start s, length s, level), seed {cfg.bursts.seed}")
    ax[1].plot(te, env, color="tab:blue", label="envelope: 30 Hz high-pass, |.|, 6 Hz low-pass (recorded EMG)")
    ax[1].axhline(cfg.emg_max, color="k", ls=":", lw=0.8, label=f"emg_max = {cfg.emg_max:g}")
    ax[1].set_ylabel("envelope")
    ax[1].legend(loc="upper right", fontsize=8)
    ax[2].plot(ts, a_rows[:, 5], color="tab:orange", label=f"applied u (envelope / emg_max, clipped; "
                                                             f"+{cfg.emg_delay_s * 1e3:g} ms delay)")
    ax[2].set_ylabel("excitation u")
    ax[2].set_ylim(-0.05, 1.05)
    ax[2].legend(loc="upper right", fontsize=8)
    ax[3].plot(ts, a_rows[:, 1], color="tab:red", label="applied a (first order, 10 ms up / 40 ms down)")
    ax[3].set_ylabel("activation a")
    ax[3].set_ylim(-0.05, 1.05)
    ax[3].legend(loc="upper right", fontsize=8)
    ax[4].plot(ts, [force.get(int(s), np.nan) for s in t_tick], color="tab:green")
    ax[4].set_ylabel("P_kurcz [N]\n(< 0 = tension)")
    ax[5].plot(ts, [lengths.get(int(s), np.nan) * 1e3 for s in t_tick], color="tab:purple")
    ax[5].set_ylabel("belly length [mm]")
    ax[5].set_xlabel("time since the reset [s]")
    for a in ax:
        a.grid(alpha=0.3)
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=110)
    plt.close(fig)
    return png


def emg_demo_command(out: str | None, form: str, rate_hz: float, stop: Callable[[], bool],
                     ros_args: tuple[str, ...] = ()) -> int:
    """The CLI's ``demo --emg``: run, compare, plot; prints the paths; the exit code."""
    import json
    import sys

    from ..resim.single import load_comparison

    folder = Path(out or f"muscle_ros_emg_demo_{time.strftime('%Y%m%d_%H%M%S')}")
    cfg = EmgDemoConfig(out=folder, form=form, rate_hz=rate_hz)
    if cfg.bag.exists():
        print(f"muscle-ros demo: {cfg.bag} exists; choose another --out", file=sys.stderr)
        return 2
    folder.mkdir(parents=True, exist_ok=True)
    n = int(round(cfg.bursts.duration_s * cfg.bursts.rate_hz))
    print(f"starting the muscle node {EMG_NAMESPACE}/{EMG_NODE} ({form}, first_order activation, EMG in), "
          f"log {cfg.log}; streaming {n} EMG samples ({cfg.bursts.duration_s:g} s) in blocks of {cfg.block} ...",
          flush=True)
    run = run_emg_demo(cfg, stop, ros_args)
    if run.error:
        print(f"muscle-ros demo: {run.error}", file=sys.stderr)
    if not run.ok:
        print(f"muscle-ros demo: the node exited with {run.node_exit_code}; see {cfg.log}", file=sys.stderr)
        return 1
    result = load_comparison(cfg.bag).to_json()
    (folder / "comparison.json").write_text(json.dumps(result, indent=2))
    png = plot_emg_run(cfg.bag, cfg, folder / "emg_run.png")
    act = result.get("activation") or {}
    print(f"recorded {result['steps']} steps; activation re-run from the recorded excitation differs by "
          f"{act.get('activation_vs_excitation', {}).get('max_abs', float('nan')):.1e}, the muscle re-run by "
          f"{result['des_vs_recorded']['p_kurcz']['max_abs']:.1e} N")
    print(f"bag:        {cfg.bag}\nplot:       {png}\ncomparison: {folder / 'comparison.json'}")
    return 0
