"""Is the demo's live run physically the scenario?  The recorded run against the offline
simulation of the same scenario, part by part (no ROS: the bag and the model only).

A part of the recording starts at its reset (the step index restarts at 1); its first tick is
the first one after the reset whose applied inputs leave rest (the part's first sample has
arrived).  From there, the tick j periods later (by its stamp: ticks the node skipped are
gaps) should apply sample j of the scenario and give the offline P_kurcz of sample j.  Checked:

- the applied inputs: P_zew and a equal to the samples', x_0 within two ticks' increments of
  the sample's (a stamped stream is exact), except within ``CHANGE_WINDOW_S`` of a step or a
  kink of an input (where DDS timing shifts the change by a tick or two);
- |P_kurcz live - offline| <= ``FORCE_BOUND_N`` outside those windows;
- the part's length: it ends when the next part's release arrives (or the bag ends), within
  ``DURATION_TOLERANCE_S`` of the scenario's;
- every applied input inside the scenario's range (x_0: plus the bounded continuation of a
  steady ramp, ``ros.timed``), and the node's /diagnostics levels.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from ..model import Chain, Drive, ScenarioSamples, make_stepper
from ..model.simulate import run_samples
from ..recording import BagReader
from ..resim.single import Comparison
from ..resim.core import find_topic, stamp_values
from ..ros.engine.timed import EXTRAPOLATION_SEGMENTS, STEADY_SLOPE

__all__ = ["CHANGE_WINDOW_S", "DURATION_TOLERANCE_S", "FORCE_BOUND_N", "GAP_SETTLE_S", "DemoCheck", "PartCheck",
           "check_demo"]

FORCE_BOUND_N = 0.5            # live vs offline P_kurcz outside the change windows
CHANGE_WINDOW_S = 0.005        # +- this around an input step or kink
DURATION_TOLERANCE_S = 0.005
GAP_SETTLE_S = 0.05           # after a gap in what the sender sent (it fell behind) over an input change
MISMATCH_FRACTION = 0.01       # applied inputs other than the scenario's on at most this share of a part


@dataclass(frozen=True)
class PartCheck:
    name: str
    ticks_expected: int
    ticks_live: int             # from the part's first tick to the next part's release (or the bag's end)
    last: bool                  # the last part: the node holds its inputs until it stops
    compared: int               # ticks outside the change windows
    mismatched: int             # of those, ticks whose applied inputs are not the scenario's
    max_force_dev_n: float      # max |P_kurcz live - offline| over the compared ticks

    def problems(self, rate_hz: float) -> list[str]:
        out = []
        tol = int(round(DURATION_TOLERANCE_S * rate_hz))
        short = self.ticks_live < self.ticks_expected - tol
        if short or (not self.last and self.ticks_live > self.ticks_expected + tol):
            out.append(f"part {self.name!r} lasted {self.ticks_live} ticks, the scenario {self.ticks_expected}")
        if self.mismatched > MISMATCH_FRACTION * max(self.compared, 1):
            out.append(f"part {self.name!r}: {self.mismatched} of {self.compared} ticks applied other inputs "
                       "than the scenario")
        if not self.max_force_dev_n <= FORCE_BOUND_N:
            out.append(f"part {self.name!r}: P_kurcz left the offline simulation by {self.max_force_dev_n:.3g} N "
                       f"(bound {FORCE_BOUND_N} N)")
        return out


@dataclass(frozen=True)
class DemoCheck:
    rate_hz: float
    parts: tuple[PartCheck, ...]
    max_abs_p_kurcz_n: float
    inputs_in_range: bool
    diagnostics_reports: int
    diagnostics_not_ok: int          # reports of the muscle at WARN or worse
    diagnostics_message: str         # the last such report's message
    missing_parts: int = 0
    skipped_ticks: int = 0           # ticks the node's loop skipped (its last report)

    @property
    def problems(self) -> list[str]:
        """What makes the run not the scenario (the demo fails on any)."""
        out = [p for part in self.parts for p in part.problems(self.rate_hz)]
        if self.missing_parts:
            out.append(f"{self.missing_parts} part(s) of the scenario not found in the recording")
        if not self.inputs_in_range:
            out.append("an applied input left the scenario's range")
        return out

    @property
    def warnings(self) -> list[str]:
        """What the user should know although the run is the scenario."""
        if not self.diagnostics_not_ok:
            return []
        said = (f"the node's diagnostics were not OK in {self.diagnostics_not_ok} of {self.diagnostics_reports} "
                f"reports ({self.diagnostics_message})")
        if self.skipped_ticks:
            return [f"{said}: the machine could not hold the node's rate throughout ({self.skipped_ticks} ticks "
                    "skipped)"]
        # overruns and period jitter alone: every tick ran, stamped on its grid time, some late
        return [f"{said}: some ticks ran late (the machine's timing jitter), none was skipped"]

    @property
    def ok(self) -> bool:
        return not self.problems

    def to_json(self) -> dict[str, Any]:
        return {"ok": self.ok, "problems": self.problems, "warnings": self.warnings,
                "max_abs_p_kurcz_n": self.max_abs_p_kurcz_n, "inputs_in_range": self.inputs_in_range,
                "force_bound_n": FORCE_BOUND_N, "change_window_s": CHANGE_WINDOW_S,
                "parts": [asdict(p) for p in self.parts]}


def _changes(ext: np.ndarray, act: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Sample indices where an input steps or (x_0) bends: P_zew or a differ from the previous
    sample, or the second difference of x_0 is not zero."""
    d2 = np.abs(np.diff(x, 2))
    kinks = np.flatnonzero(d2 > 1e-9 * max(float(np.abs(np.diff(x)).max(initial=0.0)), 1e-12)) + 1
    idx = {0, len(ext), *(int(i) for i in np.flatnonzero(np.diff(ext) != 0) + 1),
           *(int(i) for i in np.flatnonzero(np.diff(act) != 0) + 1), *(int(i) for i in kinks)}
    return np.array(sorted(idx), dtype=np.int64)


def _diagnostics(bag: str) -> tuple[int, int, str, int]:
    """(reports, reports at WARN or worse, the last such message, skipped ticks in the last report)."""
    reader = BagReader(bag)
    topic = find_topic(reader, "diagnostics")
    reports = [s for arr in stamp_values(reader, topic, lambda d: d["status"]).values() for s in arr
               if s["name"].endswith(": muscle")]
    bad = [s for s in reports if int(s["level"]) >= 1]
    skipped = 0
    if reports:
        values = {kv["key"]: kv["value"] for kv in reports[-1]["values"]}
        skipped = int(values.get("skipped_ticks", "0") or 0)
    return len(reports), len(bad), (str(bad[-1]["message"]) if bad else ""), skipped


def check_demo(cmp: Comparison, samples: ScenarioSamples, chain: Chain, solver: str,
               skipped: tuple[tuple[int, int], ...] = (), late_ends: tuple[int, ...] = ()) -> DemoCheck:
    """The recorded run ``cmp`` against ``samples`` simulated offline with ``solver``; ``skipped``:
    the [first, end) sample ranges the sender did not send.  A gap where the inputs are steady
    (P_zew and a constant, x_0 on a line) is bridged exactly by the node's holds; one over an input
    change delays the change, so it is compared only from ``GAP_SETTLE_S`` after the gap.
    ``late_ends``: per part, the ticks by which the sender released it late (a stall at its end)."""
    rate = samples.rate_hz
    ap, pk = cmp.applied, cmp.recorded["p_kurcz"]
    tick = np.round(cmp.t * rate).astype(np.int64)      # each row's tick on the wall-clock grid
    starts = [k for k in range(samples.steps) if k == 0 or samples.reset[k]]
    bounds = list(zip(starts, starts[1:] + [samples.steps], strict=True))
    resets = [int(i) for i in np.flatnonzero(ap[:, 4] == 1)]
    resets = resets[-len(bounds):] if len(resets) > len(bounds) else resets
    missing = len(bounds) - len(resets)
    win = int(round(CHANGE_WINDOW_S * rate))
    settle = int(round(GAP_SETTLE_S * rate))
    st = make_stepper(chain, solver, rate)
    parts = []
    for p, ((k0, k1), r) in enumerate(zip(bounds, resets, strict=False)):
        end = resets[p + 1] if p + 1 < len(resets) else len(ap)
        moving = np.flatnonzero((ap[r:end, 0] != 0) | (ap[r:end, 1] != 0) | (ap[r:end, 2] != 0))
        n = k1 - k0
        name = samples.phase_names[int(samples.phase[k0])]
        last = p + 1 == len(bounds)
        if moving.size == 0:
            parts.append(PartCheck(name, n, 0, last, 0, 0, float("inf")))
            continue
        s = r + int(moving[0])
        ext, act = samples.external_force[k0:k1], samples.activation[k0:k1]
        x = samples.insertion_displacement[k0:k1]
        drive = samples.drive[k0:k1]
        j = tick[s:end] - tick[s]                        # the sample each row of the part applies
        # the part ends where the next part's release (P_zew = a = 0; its drive change follows) begins
        # (a part that itself ends at rest cannot be told from its release: counted from its end)
        ends_at_rest = ext[-1] == 0 and act[-1] == 0
        rest = (ap[s:end, 0] == 0) & (ap[s:end, 1] == 0) & (j >= (n if ends_at_rest else n - 2 * win))
        live_len = int(j[np.argmax(rest)]) if not last and rest.any() else int(j[-1]) + 1
        live_len -= late_ends[p] if p < len(late_ends) else 0   # the sender's own lateness at the part's end
        st.reset()
        off = run_samples(st, drive, ext, act, x)["p_kurcz"][1:]
        keep = np.ones(n, dtype=bool)
        changes = _changes(ext, act, x)
        for c in changes:
            keep[max(0, c - win):c + win + 1] = False
        # a gap over a change (or just after it: the node continues a steady ramp for up to
        # EXTRAPOLATION_SEGMENTS samples past its newest one) delays it: compared from GAP_SETTLE_S after
        for a, b in skipped:
            if np.any((changes + k0 >= a - EXTRAPOLATION_SEGMENTS - 1) & (changes + k0 <= b)):
                keep[max(0, a - k0 - win):max(0, b - k0 + settle)] = False
        sel = j < n
        rows, jj = np.arange(s, end)[sel], j[sel]
        rows, jj = rows[keep[jj]], jj[keep[jj]]
        live = ap[rows]
        dx = float(np.abs(np.diff(x)).max(initial=0.0))
        disp = np.array([d is Drive.DISPLACEMENT for d in drive])[jj]
        same = ((live[:, 3] == disp) & (live[:, 0] == np.where(disp, 0.0, ext[jj])) & (live[:, 1] == act[jj])
                & (np.abs(live[:, 2] - np.where(disp, x[jj], 0.0)) <= 2 * dx + 1e-12))
        dev = np.abs(pk[rows] - off[jj])
        parts.append(PartCheck(name, n, live_len, last, int(rows.size), int((~same).sum()),
                               float(np.nanmax(dev)) if dev.size else 0.0))
    lo = np.array([min(0.0, float(a.min())) for a in (samples.external_force, samples.activation,
                                                     samples.insertion_displacement)])
    hi = np.array([max(0.0, float(a.max())) for a in (samples.external_force, samples.activation,
                                                     samples.insertion_displacement)])
    # x_0 may continue a steady ramp past its newest sample by up to EXTRAPOLATION_SEGMENTS increments
    slack = np.array([0.0, 0.0, (1 + STEADY_SLOPE) * EXTRAPOLATION_SEGMENTS
                      * float(np.abs(np.diff(samples.insertion_displacement)).max(initial=0.0))]) + 1e-12
    in_range = bool(np.all((ap[:, :3] >= lo - slack) & (ap[:, :3] <= hi + slack)))
    reports, bad, msg, skipped_ticks = _diagnostics(cmp.summary.bag)
    return DemoCheck(rate, tuple(parts), float(np.nanmax(np.abs(pk))), in_range, reports, bad, msg, missing,
                     skipped_ticks)
