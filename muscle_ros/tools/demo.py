"""The scenario controller of ``muscle-ros demo``: a recording muscle node in its own process,
driven through a sampled scenario over DDS by a ``Probe`` in this one, as a controller would."""

from __future__ import annotations

import os
import signal
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from ..model import Drive, ScenarioSamples
from .process import NodeProcess
from .probe import Probe

__all__ = ["DEMO_NAMESPACE", "DEMO_NODE", "DemoConfig", "DemoRun", "drive_scenario", "run_demo"]

DEMO_NAMESPACE = "/muscle_demo"
DEMO_NODE = "muscle"
_SETTLE_S = 0.02        # between a part's release, reset and drive switch (each applied at a later tick)


@dataclass(frozen=True)
class DemoConfig:
    out: Path                  # node.log and the bag directory go here
    form: str = "M1_I_A1"
    solver: str = "des"
    rate_hz: float = 1000.0

    @property
    def bag(self) -> Path:
        return self.out / "bag"

    @property
    def log(self) -> Path:
        return self.out / "node.log"


@dataclass(frozen=True)
class DemoRun:
    steps_sent: int            # -1: the controller failed (``error``)
    node_exit_code: int
    error: str = ""

    @property
    def ok(self) -> bool:
        return self.steps_sent >= 0 and self.node_exit_code in (0, -signal.SIGINT)


def _domain() -> int:
    return int(os.environ.get("ROS_DOMAIN_ID", "0"))


def run_demo(cfg: DemoConfig, samples: ScenarioSamples, stop: Callable[[], bool],
             ros_args: tuple[str, ...] = ()) -> DemoRun:
    """Start the node (recording to ``cfg.bag``), drive it through ``samples``, stop it."""
    node_args = ["-r", f"__ns:={DEMO_NAMESPACE}", "-r", f"__node:={DEMO_NODE}", "-p", f"form:={cfg.form}",
                 "-p", f"solver:={cfg.solver}", "-p", f"rate_hz:={cfg.rate_hz}",
                 "-p", f"drive:={samples.drive[0].value}", "-p", f"record:={cfg.bag}"]
    proc = NodeProcess(_domain(), node_args, log_path=cfg.log)
    error = ""
    try:
        probe = Probe(_domain(), bases=(DEMO_NAMESPACE,), listen=(), diagnostics=False,
                      name="muscle_demo_controller", ros_args=ros_args)
        try:
            sent = drive_scenario(probe, samples, cfg.rate_hz, stop)
            time.sleep(0.1)
        finally:
            probe.close()
    except (RuntimeError, TimeoutError) as exc:
        error, sent = str(exc), -1
    finally:
        code = proc.stop(timeout=30)
    return DemoRun(sent, code, error)


def drive_scenario(probe: Probe, samples: ScenarioSamples, rate_hz: float, stop: Callable[[], bool],
                   node_fqn: str = f"{DEMO_NAMESPACE}/{DEMO_NODE}") -> int:
    """Stream the scenario's inputs on the probe's (first) node's topics at ``rate_hz``; reset and
    switch drive at part starts.  Returns the steps sent (fewer when ``stop()`` turned true)."""
    try:
        probe.wait_connected(timeout=15.0)
    except TimeoutError:
        raise RuntimeError("the muscle node's input subscriptions did not appear within 15 s") from None
    names = ("external_force", "activation", "insertion_displacement")
    drive: Drive | None = None
    last_x = 0.0
    period = 1.0 / rate_hz
    t0 = time.monotonic()

    def publish(values: tuple[float, float, float]) -> None:
        for name, v in zip(names, values, strict=True):
            probe.publish(name, v)

    def set_drive(d: Drive) -> None:
        res = probe.set_parameters({"drive": d.value}, node_fqn)
        if not res.results[0].successful:
            raise RuntimeError(f"the node refused drive={d.value}: {res.results[0].reason}")

    for k in range(samples.steps):
        if stop():
            return k
        values = (float(samples.external_force[k]), float(samples.activation[k]),
                  float(samples.insertion_displacement[k]))
        if k == 0 or samples.reset[k]:
            # A part starting from rest.  Reset and drive are separate calls applied at later
            # ticks, so go through states where their timing does not matter: release (zero
            # forces, the imposed x_0 kept, force drive: no displacement jump), reset to rest,
            # x_0 command 0, then the part's drive at rest.
            publish((0.0, 0.0, last_x))
            if drive is not Drive.FORCE:
                drive = Drive.FORCE
                set_drive(drive)
            time.sleep(_SETTLE_S)
            probe.call_reset(node_fqn)
            publish((0.0, 0.0, 0.0))
            time.sleep(_SETTLE_S)
            if samples.drive[k] is not drive:
                drive = samples.drive[k]
                set_drive(drive)
                time.sleep(_SETTLE_S)
            t0 = time.monotonic() - k * period   # keep the part's own timing
        elif samples.drive[k] is not drive:      # a drive change within a part: the state carries over
            publish(values)
            drive = samples.drive[k]
            set_drive(drive)
            t0 = time.monotonic() - k * period
        publish(values)
        last_x = values[2]
        due = t0 + (k + 1) * period
        while True:
            now = time.monotonic()
            if now >= due:
                break
            time.sleep(min(due - now, 0.0005) if due - now > 0.0002 else 0)
    return samples.steps
