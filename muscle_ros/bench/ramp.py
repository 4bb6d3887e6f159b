"""``muscle-ros bench-ramp``: the isokinetic ramp streamed to a live node, against the ideal.

A muscle node (displacement drive, recording) runs in its own process; this process is the
controller: it resets the node, streams a = 0, x_0 = 0 for ``lead_s`` on its own fixed grid
(sender_hz), then a = 1 and the ramp x_0 = v·(t − t_ramp) for ``ramp_s``, then holds.  With
``stamped`` the ramp goes to ``insertion_displacement_stamped`` (header.stamp = the grid time
the value is for), else to the Float64 ``insertion_displacement``.

Analysis (from the node's bag): the applied x_0 of the ramp ticks gives the ramp's start on
the tick clock (median of t − x_0/v); the reference is the same node step sequence fed with
the recorded activation and the ideal ramp at those tick times (the stepper's exact FOH
between ticks).  Reported: max |P_kurcz(node) − P_kurcz(reference)| from ``skip_s`` after
the ramp start to its end (and to the end of the hold), late and underrun counts.
"""

from __future__ import annotations

import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..clients.process import NodeProcess

from ..clients.rt import fifo, fine_timer_slack

__all__ = ["RampConfig", "RampResult", "analyse_bag", "format_result", "run_ramp"]

_NS, _NODE = "/ramp", "muscle"


@dataclass(frozen=True)
class RampConfig:
    sender_hz: float = 1000.0
    stamped: bool = False
    input_delay: str = "auto"          # the node's parameter (seconds or auto)
    dejitter: bool = True
    rate_hz: float = 1000.0
    form: str = "M1_I_A1"
    velocity: float = -0.01            # m/s
    ramp_s: float = 1.0
    lead_s: float = 0.5
    hold_s: float = 0.3
    skip_s: float = 0.02
    domain_id: int = 0
    client_rt_priority: int = 10       # SCHED_FIFO of the controller when permitted (0 = normal)


@dataclass(frozen=True)
class RampResult:
    sender_hz: float
    stamped: bool
    input_delay_s: float
    dejitter: bool
    max_abs_error_ramp_n: float        # from skip_s after the ramp start to its end
    max_abs_error_n: float             # ... to the end of the recording (ramp and hold)
    rms_error_ramp_n: float
    p_kurcz_end_of_ramp_n: float
    ticks: int
    missing_steps: int
    late: int
    underruns: int
    sent: int
    sender_late_max_ms: float          # how late the controller itself sent (its own jitter)
    bag: str


def run_ramp(cfg: RampConfig, out_dir: Path | None = None, log: Any = sys.stderr) -> RampResult:
    """Start the node, stream the ramp from this process, stop the node, analyse its bag."""
    work = Path(out_dir) if out_dir else Path(tempfile.mkdtemp(prefix="muscle_ramp_"))
    work.mkdir(parents=True, exist_ok=True)
    bag = work / f"bag_{int(cfg.sender_hz)}hz_{'stamped' if cfg.stamped else 'float64'}_{time.time_ns()}"
    ros_args = ["-r", f"__ns:={_NS}", "-r", f"__node:={_NODE}", "-p", f"form:={cfg.form}", "-p", "drive:=displacement",
                "-p", f"rate_hz:={cfg.rate_hz}", "-p", f"record:={bag}", "-p", f"input_delay:={cfg.input_delay}",
                "-p", f"dejitter:={'true' if cfg.dejitter else 'false'}", "-p", "stale_timeout_s:=0.0"]
    proc = NodeProcess(cfg.domain_id, ros_args, log_path=work / "node.log", append_log=True)
    try:
        sent, late_ms = _stream(cfg)
    finally:
        proc.stop(timeout=30)
    return analyse_bag(bag, cfg, sent, late_ms)


def _stream(cfg: RampConfig) -> tuple[int, float]:
    with fifo(cfg.client_rt_priority):
        return _stream_lifted(cfg)


def _stream_lifted(cfg: RampConfig) -> tuple[int, float]:
    from ..clients.probe import Probe

    fine_timer_slack()
    probe = Probe(cfg.domain_id, bases=(_NS,), listen=(), diagnostics=False, name="ramp_controller",
                  fast_receive=False)
    try:
        probe.wait_connected(timeout=30.0)
        time.sleep(0.5)
        if not probe.call_reset(f"{_NS}/{_NODE}", timeout=30.0).success:
            raise RuntimeError("reset refused")
        x_topic = f"{_NS}/insertion_displacement" + ("_stamped" if cfg.stamped else "")
        a_topic = f"{_NS}/activation"
        period = 1.0 / cfg.sender_hz
        n_lead = int(round(cfg.lead_s * cfg.sender_hz))
        n_ramp = int(round(cfg.ramp_s * cfg.sender_hz))
        n_total = n_lead + n_ramp + int(round(cfg.hold_s * cfg.sender_hz))
        v = cfg.velocity
        mono0 = time.monotonic_ns()
        sys_off = time.time_ns() - mono0
        t0 = mono0 + 50_000_000
        worst = 0
        for k in range(n_total):
            due = t0 + int(round(k * period * 1e9))
            while True:
                rem = due - time.monotonic_ns()
                if rem <= 0:
                    break
                time.sleep(rem * 1e-9 - 0.0002 if rem > 400_000 else 0)
            worst = max(worst, time.monotonic_ns() - due)
            j = k - n_lead                           # sample index in the ramp
            a = 0.0 if j < 0 else 1.0
            x = v * period * min(max(j, 0), n_ramp)
            probe.publish(a_topic, a)
            if cfg.stamped:
                probe.publish_stamped(x_topic, x, due + sys_off)
            else:
                probe.publish(x_topic, x)
        time.sleep(0.2)
        return n_total, worst / 1e6
    finally:
        probe.close()


def _diag_counts(bag: Path) -> tuple[int, int]:
    from ..recording.cdr_decode import decode_cdr
    from ..recording.reader import BagReader

    reader = BagReader(bag)
    last: dict[str, str] = {}
    for m in reader.messages(["/diagnostics"]):
        d = decode_cdr(m.data, reader.topics["/diagnostics"].msgtype)
        for st in d["status"]:
            last = {kv["key"]: kv["value"] for kv in st["values"]}
    late = int(last.get("insertion_displacement.late", -1)) if last else -1
    under = int(last.get("insertion_displacement.underruns", -1)) if last else -1
    return late, under


def analyse_bag(bag: Path, cfg: RampConfig, sent: int = 0, sender_late_ms: float = float("nan")) -> RampResult:
    from ..model import Drive, make_stepper
    from ..resim.single import load_comparison

    c = load_comparison(bag)
    steps = c.applied[:, 4]
    starts = np.nonzero(steps == 1.0)[0]
    k0 = int(starts[-1])                     # the controller's reset
    ap = c.applied[k0:]
    t = c.t[k0:]
    pk = c.recorded["p_kurcz"][k0:]
    missing = int(np.sum(np.diff(ap[:, 4]) != 1.0))
    v = cfg.velocity
    x = ap[:, 2]
    x_end = v * cfg.ramp_s
    inside = (x < v * 0.005) & (x > x_end - v * 0.005)        # 5 mm/s·s = 5 ms from either end
    t_s = float(np.median(t[inside] - x[inside] / v))
    x_ref = v * np.clip(t - t_s, 0.0, cfg.ramp_s)
    import json

    from ..model import chain_from_dict
    from ..recording.reader import BagReader

    meta = BagReader(bag).metadata["muscle_ros"]
    chain = chain_from_dict(json.loads(meta["chain"]))
    params = json.loads(meta["parameters"])
    st = make_stepper(chain, "des", float(params["rate_hz"]))
    ref = np.empty(len(t))
    for k in range(len(t)):
        st.step(0.0, float(ap[k, 1]), float(x_ref[k]), Drive.DISPLACEMENT)
        ref[k] = st.p_kurcz
    err = pk - ref
    ramp = (t >= t_s + cfg.skip_s) & (t <= t_s + cfg.ramp_s)
    after = t >= t_s + cfg.skip_s
    late, under = _diag_counts(bag)
    delay = float(params["input_delay"]) if params["input_delay"] != "auto" else 2.0 / float(params["rate_hz"])
    return RampResult(
        sender_hz=cfg.sender_hz, stamped=cfg.stamped, input_delay_s=delay, dejitter=cfg.dejitter,
        max_abs_error_ramp_n=float(np.nanmax(np.abs(err[ramp]))), max_abs_error_n=float(np.nanmax(np.abs(err[after]))),
        rms_error_ramp_n=float(np.sqrt(np.nanmean(err[ramp] ** 2))),
        p_kurcz_end_of_ramp_n=float(ref[ramp][-1]) if ramp.any() else float("nan"),
        ticks=len(t), missing_steps=missing, late=late, underruns=under, sent=sent,
        sender_late_max_ms=sender_late_ms, bag=str(bag))


def format_result(r: RampResult) -> str:
    if r.input_delay_s == 0:
        kind = "stamped (immediate)" if r.stamped else "float64 (immediate)"
    else:
        kind = "stamped" if r.stamped else ("float64 de-jittered" if r.dejitter else "float64 receive time")
    return (f"{r.sender_hz:6g} Hz {kind:22s} delay {r.input_delay_s * 1e3:5.1f} ms: max |dP_kurcz| "
            f"ramp {r.max_abs_error_ramp_n:.4f} N (rms {r.rms_error_ramp_n:.4f}), ramp+hold {r.max_abs_error_n:.4f} N; "
            f"late {r.late}, underruns {r.underruns}, missing ticks {r.missing_steps}, sender late max "
            f"{r.sender_late_max_ms:.2f} ms")


def result_dict(r: RampResult) -> dict[str, Any]:
    return asdict(r)
