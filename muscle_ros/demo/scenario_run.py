"""The scenario controller of ``muscle-ros demo``: a recording muscle node in its own process,
driven through a sampled scenario over DDS by a ``Probe`` in this one, as a controller would."""

from __future__ import annotations

import bisect
import os
import signal
import time
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..model import Drive, ScenarioSamples
from ..clients.process import NodeProcess
from ..clients.probe import Probe
from ..clients.rt import fifo, fine_timer_slack

__all__ = ["DEMO_NAMESPACE", "DEMO_NODE", "DemoConfig", "DemoDir", "DemoRun", "DemoSession", "demo_domain",
           "demo_session", "drive_scenario", "node_exit_ok", "run_demo"]

DEMO_NAMESPACE = "/muscle_demo"
DEMO_NODE = "muscle"
_SETTLE_S = 0.02        # between a part's release, reset and drive switch (a rest of 20 ticks each)


@dataclass(frozen=True)
class DemoDir:
    out: Path                  # node.log and the bag directory go here

    @property
    def bag(self) -> Path:
        return self.out / "bag"

    @property
    def log(self) -> Path:
        return self.out / "node.log"


def node_exit_ok(code: int) -> bool:
    """A demo node's exit: 0, or stopped by the demo's SIGINT."""
    return code in (0, -signal.SIGINT)


def demo_domain() -> int:
    return int(os.environ.get("ROS_DOMAIN_ID", "0"))


@dataclass
class DemoSession:
    """A demo's node process and the probes of its client, for one ``with demo_session(...)``."""
    proc: NodeProcess
    probes: list[Probe] = field(default_factory=list)
    error: str = ""                # what stopped the client (a RuntimeError or TimeoutError), if anything
    node_exit_code: int = 0        # once the node is stopped

    def probe(self, **kwargs: Any) -> Probe:
        """A ``Probe`` on the demo's domain (``Probe``'s keyword arguments), closed at the end."""
        probe = Probe(demo_domain(), **kwargs)
        self.probes.append(probe)
        return probe


@contextmanager
def demo_session(node_args: Iterable[str], log: Path) -> Iterator[DemoSession]:
    """Start the demo's node; at the end close the client's probes, then stop the node.  A
    RuntimeError or TimeoutError of the client (no subscriptions, no answer) ends the block and
    is kept as the session's ``error``; anything else propagates (the node stopped all the same)."""
    session = DemoSession(NodeProcess(demo_domain(), node_args, log_path=log))
    try:
        try:
            yield session
        finally:
            while session.probes:
                session.probes.pop().close()
    except (RuntimeError, TimeoutError) as exc:
        session.error = str(exc)
    finally:
        session.node_exit_code = session.proc.stop(timeout=30)


@dataclass(frozen=True)
class DemoConfig(DemoDir):
    form: str = "M1_I_A1"
    solver: str = "des"
    rate_hz: float = 1000.0
    # the node's jitter buffer: an open-loop scenario needs no low latency, and 20 ms absorb the
    # delivery stalls of a loaded machine (the default 2 ticks is for controllers in the loop).
    # x_0 goes stamped; force and activation (held, Float64) are taken at their receive time
    # without de-jittering: a sender that skips samples to keep up is not a periodic stream,
    # and the de-jitter would place the first sample after a gap on the old grid (up to the
    # delay early), out of step with the stamped x_0
    input_delay_s: float = 0.02


@dataclass(frozen=True)
class DemoRun:
    steps_sent: int            # -1: the controller failed (``error``)
    node_exit_code: int
    error: str = ""
    skipped: tuple[tuple[int, int], ...] = ()   # [first, end) sample ranges the sender skipped (late)
    late_ends: tuple[int, ...] = ()             # per part: ticks by which the sender released it late

    @property
    def ok(self) -> bool:
        return self.steps_sent >= 0 and node_exit_ok(self.node_exit_code)


def run_demo(cfg: DemoConfig, samples: ScenarioSamples, stop: Callable[[], bool],
             ros_args: tuple[str, ...] = ()) -> DemoRun:
    """Start the node (recording to ``cfg.bag``), drive it through ``samples``, stop it."""
    node_args = ["-r", f"__ns:={DEMO_NAMESPACE}", "-r", f"__node:={DEMO_NODE}", "-p", f"form:={cfg.form}",
                 "-p", f"solver:={cfg.solver}", "-p", f"rate_hz:={cfg.rate_hz}",
                 "-p", f"drive:={samples.drive[0].value}", "-p", f"record:={cfg.bag}",
                 "-p", f"input_delay:={cfg.input_delay_s}", "-p", "dejitter:=false"]
    skipped: list[tuple[int, int]] = []
    late_ends: list[int] = []
    sent = 0
    with demo_session(node_args, cfg.log) as session:
        # the controller at SCHED_FIFO below the node (where permitted) with a fine timer slack, as a
        # real-time controller runs: its 1 ms sleeps then overshoot far less (its probe's threads,
        # started inside, inherit the priority); the scheduling is restored afterwards
        with fifo():
            fine_timer_slack()
            probe = session.probe(bases=(DEMO_NAMESPACE,), listen=(), diagnostics=False,
                                  name="muscle_demo_controller", ros_args=ros_args)
            sent = drive_scenario(probe, samples, cfg.rate_hz, stop, skipped=skipped, late_ends=late_ends)
            time.sleep(0.1)
    return DemoRun(-1 if session.error else sent, session.node_exit_code, session.error, tuple(skipped),
                   tuple(late_ends))


def drive_scenario(probe: Probe, samples: ScenarioSamples, rate_hz: float, stop: Callable[[], bool],
                   node_fqn: str = f"{DEMO_NAMESPACE}/{DEMO_NODE}",
                   skipped: list[tuple[int, int]] | None = None, late_ends: list[int] | None = None) -> int:
    """Stream the scenario's inputs on the probe's (first) node's topics at ``rate_hz``; reset and
    switch drive at part starts.  Returns the samples sent (fewer than the steps when the sender
    fell behind and skipped some, or ``stop()`` turned true)."""
    try:
        probe.wait_connected(timeout=60.0)
    except TimeoutError:
        raise RuntimeError("the muscle node's input subscriptions did not appear within 60 s") from None
    drive: Drive | None = None
    last_x = 0.0
    period = 1.0 / rate_hz
    period_ns = int(round(1e9 / rate_hz))
    t0 = time.monotonic()
    t0_ns = time.time_ns()          # the same instant on the ROS (system) clock, for the stamps

    def publish(values: tuple[float, float, float], stamp_ns: int | None = None) -> None:
        # force and activation as Float64 (held from their arrival); x_0 stamped with the time it is
        # for, so the node follows the ramp exactly whatever the sender's jitter
        probe.publish("external_force", values[0])
        probe.publish("activation", values[1])
        probe.publish_stamped("insertion_displacement_stamped", values[2],
                              time.time_ns() if stamp_ns is None else stamp_ns)

    def hold(values: tuple[float, float, float], seconds: float) -> None:
        # keep streaming (no pause: an unstamped stream that pauses and resumes is ambiguous to
        # the node's de-jitter, which would place the first sample after the pause on the old grid)
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            publish(values)
            time.sleep(period)

    def set_drive(d: Drive) -> None:
        res = probe.set_parameters({"drive": d.value}, node_fqn)
        if not res.results[0].successful:
            raise RuntimeError(f"the node refused drive={d.value}: {res.results[0].reason}")

    # a part start or a drive change is never skipped (see below)
    events = [k for k in range(1, samples.steps) if samples.reset[k] or samples.drive[k] is not samples.drive[k - 1]]
    sent = 0
    k = 0
    while k < samples.steps:
        if stop():
            return sent
        values = (float(samples.external_force[k]), float(samples.activation[k]),
                  float(samples.insertion_displacement[k]))
        if k == 0 or samples.reset[k]:
            if k and late_ends is not None:          # how late the previous part ends (a stall at its end)
                late_ends.append(max(0, int((time.monotonic() - t0) / period) - k))
            # A part starting from rest: release (zero forces, the imposed x_0 kept, force drive:
            # no displacement jump), reset to rest, x_0 command 0, then the part's drive at rest.
            # Reset and drive changes land on the commands' timeline, in this order.
            publish((0.0, 0.0, last_x))
            if drive is not Drive.FORCE:
                drive = Drive.FORCE
                set_drive(drive)
            hold((0.0, 0.0, last_x), _SETTLE_S)
            probe.call_reset(node_fqn)
            hold((0.0, 0.0, 0.0), _SETTLE_S)
            if samples.drive[k] is not drive:
                drive = samples.drive[k]
                set_drive(drive)
                hold((0.0, 0.0, 0.0), _SETTLE_S)
            t0 = time.monotonic() - k * period   # keep the part's own timing
            t0_ns = time.time_ns() - k * period_ns
        elif samples.drive[k] is not drive:      # a drive change within a part: the state carries over
            publish(values)
            drive = samples.drive[k]
            set_drive(drive)
            t0 = time.monotonic() - k * period
            t0_ns = time.time_ns() - k * period_ns
        publish(values, t0_ns + k * period_ns)
        sent += 1
        last_x = values[2]
        # the next sample is the one due now: a sender that fell behind (a loaded machine) skips
        # samples, as a real-time controller does, rather than falling behind the scenario's clock
        # (up to the next part start or drive change, which is always sent)
        nxt = k + 1
        late = int((time.monotonic() - t0) / period)
        if late > nxt:
            i = bisect.bisect_right(events, k)
            nxt = min(late, events[i] if i < len(events) else samples.steps)
            if skipped is not None and nxt > k + 1:
                skipped.append((k + 1, nxt))
        due = t0 + nxt * period
        while True:
            now = time.monotonic()
            if now >= due:
                break
            time.sleep(min(due - now, 0.0005) if due - now > 0.0002 else 0)
        k = nxt
    return sent
