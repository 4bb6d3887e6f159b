"""``muscle-ros soak``: run one muscle node for a long time and report its memory slope.

The node is started as a user would (``python -m muscle_ros.node``, by default M3_II_B2,
IDE, 1 kHz, recording to a bag) and driven with activation messages at ``input_rate_hz``
by a client in this process.  Every ``sample_s`` the node's resident set size
(``VmRSS`` of /proc/<pid>/status) is sampled; after ``warmup_s`` the samples are fitted
with a straight line and the slope is reported in MB/h (1 MB = 10^6 bytes), together
with the slope of the second half alone (a leak keeps its slope, a start-up transient
does not).  RSS is what the kernel charges the process: it includes allocator slack and
pages the allocator has not yet returned, so short runs are noisy; run >= 10 min.
"""

from __future__ import annotations

import json
import math
import shutil
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from ..clients.process import NodeProcess

__all__ = ["SoakConfig", "SoakResult", "run_soak", "rss_kb", "slope_mb_per_h", "format_soak"]


@dataclass(frozen=True)
class SoakConfig:
    duration_s: float = 3600.0
    warmup_s: float = 60.0
    sample_s: float = 5.0
    form: str = "M3_II_B2"
    solver: str = "ide"
    rate_hz: float = 1000.0
    input_rate_hz: float = 100.0
    record: bool = True
    bag: str = ""                      # bag directory ("" = a temporary one, deleted afterwards)
    record_max_duration_s: float | None = None   # node parameters (None = the node's default)
    record_max_size_mb: float | None = None
    domain_id: int = 0
    extra_params: tuple[tuple[str, str], ...] = ()

    def __post_init__(self) -> None:
        for name in ("duration_s", "sample_s", "rate_hz", "input_rate_hz"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name}={v!r} is invalid: expected a finite number > 0")
        if not (0 <= self.warmup_s < self.duration_s):
            raise ValueError(f"warmup_s={self.warmup_s!r} is invalid: expected 0 <= warm-up < duration "
                             f"({self.duration_s} s)")


@dataclass(frozen=True)
class SoakResult:
    config: SoakConfig
    samples: tuple[tuple[float, int], ...]   # (s since the node started, VmRSS kB)
    slope_mb_per_h: float                    # over all samples after the warm-up
    slope_second_half_mb_per_h: float
    rss_after_warmup_mb: float
    rss_end_mb: float
    node_exit_code: int
    bag_files: tuple[str, ...] = ()
    bag_bytes: int = 0
    inputs_sent: int = 0
    notes: tuple[str, ...] = field(default_factory=tuple)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["samples"] = [list(s) for s in self.samples]
        return d


def rss_kb(pid: int) -> int:
    """VmRSS of ``pid`` in kB (from /proc/<pid>/status)."""
    with open(f"/proc/{pid}/status", encoding="ascii") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    raise OSError(f"/proc/{pid}/status has no VmRSS line")


def slope_mb_per_h(samples: Sequence[tuple[float, int]]) -> float:
    """Least-squares slope of (seconds, kB) samples in MB/h (NaN with fewer than 3 samples)."""
    if len(samples) < 3:
        return float("nan")
    t = np.array([s[0] for s in samples], float)
    kb = np.array([s[1] for s in samples], float)
    if np.ptp(t) <= 0:
        return float("nan")
    k, _ = np.polyfit(t, kb, 1)
    return float(k * 1024 * 3600 / 1e6)


def _node_args(cfg: SoakConfig, bag: Path | None) -> list[str]:
    params = [("form", cfg.form), ("solver", cfg.solver), ("rate_hz", repr(float(cfg.rate_hz))),
              ("topic_scope", "private"), ("stale_timeout_s", "1.0")]
    if bag is not None:
        params.append(("record", str(bag)))
        if cfg.record_max_duration_s is not None:
            params.append(("record_max_duration_s", repr(float(cfg.record_max_duration_s))))
        if cfg.record_max_size_mb is not None:
            params.append(("record_max_size_mb", repr(float(cfg.record_max_size_mb))))
    params.extend(cfg.extra_params)
    args = ["-r", "__node:=soak", "-r", "__ns:=/"]
    for k, v in params:
        args += ["-p", f"{k}:={v}"]
    return args


def run_soak(cfg: SoakConfig, progress: Callable[[str], None] | None = None) -> SoakResult:
    """Start the node, drive it for ``cfg.duration_s`` (after its start-up), sample its RSS."""
    from ..clients.probe import Probe

    say = progress or (lambda s: None)
    tmp = Path(tempfile.mkdtemp(prefix="muscle_soak_"))
    bag: Path | None = None
    if cfg.record:
        bag = Path(cfg.bag) if cfg.bag else tmp / "bag"
    proc = NodeProcess(cfg.domain_id, _node_args(cfg, bag), log_path=tmp / "node.log")
    samples: list[tuple[float, int]] = []
    notes: list[str] = []
    sent = 0
    probe = None
    try:
        probe = Probe(cfg.domain_id, bases=["/soak"], listen=(), diagnostics=False, name="muscle_soak")
        probe.wait_connected(timeout=60.0)
        t0 = time.monotonic()
        next_in = next_sample = t0
        end = t0 + cfg.duration_s
        next_report = t0 + 60.0
        while True:
            now = time.monotonic()
            if now >= end or not proc.alive():
                break
            if now >= next_sample:
                samples.append((now - t0, rss_kb(proc.pid)))
                next_sample += cfg.sample_s
            if now >= next_report:
                fit = [s for s in samples if s[0] >= cfg.warmup_s]
                say(f"{now - t0:7.0f} s  RSS {samples[-1][1] / 1024:8.1f} MiB  slope after warm-up "
                    f"{slope_mb_per_h(fit):+.2f} MB/h ({len(fit)} samples)")
                next_report += 60.0
            probe.publish("/soak/activation", 0.5 + 0.4 * math.sin(2 * math.pi * 0.5 * sent / cfg.input_rate_hz))
            sent += 1
            next_in += 1.0 / cfg.input_rate_hz
            time.sleep(max(0.0, min(next_in, next_sample) - time.monotonic()))
        if not proc.alive():
            notes.append(f"the node exited early (code {proc.returncode}) after {time.monotonic() - t0:.0f} s")
    finally:
        if probe is not None:
            probe.close()
        code = proc.stop(timeout=60)
        if proc.killed:
            notes.append("the node did not stop within 60 s of SIGINT; killed")
    if code != 0:
        notes.append("node log tail: " + " | ".join(proc.output.strip().splitlines()[-5:]))
    files: tuple[str, ...] = ()
    size = 0
    if bag is not None and bag.is_dir():
        found = sorted(bag.iterdir())
        files = tuple(p.name for p in found)
        size = sum(p.stat().st_size for p in found if p.is_file())
    if not cfg.bag:
        shutil.rmtree(tmp, ignore_errors=True)
    fit = [s for s in samples if s[0] >= cfg.warmup_s]
    half = [s for s in fit if s[0] >= (fit[0][0] + fit[-1][0]) / 2] if fit else []
    return SoakResult(cfg, tuple(samples), slope_mb_per_h(fit), slope_mb_per_h(half),
                      fit[0][1] / 1024 if fit else float("nan"), samples[-1][1] / 1024 if samples else float("nan"),
                      code, files, size, sent, tuple(notes))


def format_soak(r: SoakResult) -> str:
    c = r.config
    what = f"{c.form} {c.solver.upper()} at {c.rate_hz:g} Hz, inputs {c.input_rate_hz:g} Hz, " + \
        ("recording" if c.record else "not recording")
    lines = [f"soak: {what}, {r.samples[-1][0] if r.samples else 0:.0f} s, {len(r.samples)} RSS samples",
             f"  RSS after {c.warmup_s:g} s warm-up {r.rss_after_warmup_mb:.1f} MiB, at the end {r.rss_end_mb:.1f} MiB",
             f"  RSS slope {r.slope_mb_per_h:+.2f} MB/h (second half {r.slope_second_half_mb_per_h:+.2f} MB/h)",
             f"  node exit code {r.node_exit_code}, {r.inputs_sent} inputs sent"]
    if r.bag_files:
        lines.append(f"  bag: {len(r.bag_files)} files, {r.bag_bytes / 1e6:.1f} MB: {', '.join(r.bag_files)}")
    lines += [f"  note: {n}" for n in r.notes]
    return "\n".join(lines)


def write_json(r: SoakResult, path: str) -> None:
    Path(path).write_text(json.dumps(r.to_dict(), indent=2, default=str))
