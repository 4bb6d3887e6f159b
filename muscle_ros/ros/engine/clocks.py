"""Which clock the node ticks on, and stamps from another clock.  Pure (no rclpy).

The tick clock is the node's ROS clock: system (wall) time, or with ``use_sim_time: true``
the latest /clock message (rclpy's TimeSource: 0 until the first /clock arrives).

``StampGate`` refuses a stamped sample whose stamp is more than ``max_stamp_skew_s`` ahead
of the node's clock at reception, or more than ``max_stamp_age_s`` behind it: such a stamp
is almost always on another clock (sim time vs wall time, hosts not synchronised), and
taken as a knot of the timed input it would move the applied command seconds away from
where the controller meant it.  A zero stamp (an unset header) is not checked: it means
"the receive time", as everywhere in the node.  Under sim time the node's "now" moves in
/clock steps, so the ahead limit is widened by the largest recent /clock step.

``ClockWatch`` follows the sim clock for diagnostics: waiting for the first /clock, running,
paused (not advancing), and the recent /clock step.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from enum import Enum

__all__ = ["ClockJump", "ClockState", "ClockWatch", "StampGate", "StampLimits", "skew_cause", "skew_message",
           "SIM_CATCH_UP_S", "STEP_WINDOW"]

#: under sim time, the ticks of one /clock step are run back to back up to this much sim time;
#: a larger forward jump skips (and counts) the ticks beyond it and re-anchors the grid
SIM_CATCH_UP_S = 1.0
#: the ahead limit under sim time is widened by the largest of the last STEP_WINDOW /clock steps
STEP_WINDOW = 16
_DAY_NS = 86_400 * 10**9
_WALL_NEAR_NS = 60 * 10**9           # a stamp this close to the wall clock is on wall time


@dataclass(frozen=True)
class StampLimits:
    ahead_ns: int      # a stamp more than this ahead of the node's clock is refused
    behind_ns: int     # a stamp more than this behind it is refused


def skew_cause(offset_ns: int, stamp_ns: int, wall_ns: int, sim_time: bool) -> str:
    """The likely cause of a stamp ``offset_ns`` away from the node's clock (for the warning)."""
    if sim_time and stamp_ns == offset_ns:              # the node's clock reads 0
        return "no /clock has arrived yet (this node runs on sim time and its clock reads 0)"
    if sim_time and abs(stamp_ns - wall_ns) < _WALL_NEAR_NS:
        return ("the stamp is on wall (system) time but this node runs on sim time (use_sim_time: true): "
                "run the sender with use_sim_time: true too, or stamp with its ROS clock")
    if not sim_time and abs(offset_ns) > _DAY_NS:
        return ("the stamp looks like sim time or a bag's time, but this node runs on wall time: start the node "
                "with use_sim_time: true (and a /clock publisher), or stamp with the wall clock")
    if sim_time:
        return ("the sender is on another sim clock (a second /clock publisher, or a bag replayed without "
                "--clock?)")
    return ("the sender's clock is not synchronised with this host's (another host without NTP/chrony/PTP?), "
            "or it stamps a time other than the time the command is for")


def skew_message(topic: str, offset_ns: int, limits: StampLimits, cause: str) -> str:
    where = "ahead of" if offset_ns > 0 else "behind"
    return (f"{topic}: stamp {abs(offset_ns) / 1e9:.3f} s {where} the node's clock (limits: "
            f"{limits.ahead_ns / 1e9:g} s ahead, {limits.behind_ns / 1e9:g} s behind): sample rejected; "
            f"likely cause: {cause}")


class StampGate:
    """The stamp check of one node (shared by its stamped inputs).

    ``offset(stamp_ns, now_ns)``: None if the stamp is acceptable (or zero), else the offset
    stamp − now [ns].  ``now_ns`` is the node's clock at reception (the receive time)."""

    def __init__(self, limits: StampLimits, sim_time: bool, watch: "ClockWatch | None" = None) -> None:
        self.limits = limits
        self.sim_time = sim_time
        self.watch = watch

    def offset(self, stamp_ns: int, now_ns: int) -> int | None:
        if not stamp_ns:
            return None
        off = stamp_ns - now_ns
        ahead = self.limits.ahead_ns
        if self.watch is not None:
            ahead += self.watch.step_ns
        if off > ahead or off < -self.limits.behind_ns:
            return off
        return None

    def message(self, topic: str, offset_ns: int, stamp_ns: int, wall_ns: int) -> str:
        return skew_message(topic, offset_ns, self.limits, skew_cause(offset_ns, stamp_ns, wall_ns, self.sim_time))


class ClockState(str, Enum):
    WALL = "wall"                   # use_sim_time false: system time
    WAITING = "waiting for /clock"  # sim time, no /clock yet (the clock reads 0)
    RUNNING = "sim"                 # sim time advancing
    PAUSED = "paused"               # sim time not advancing since the previous look


@dataclass(frozen=True)
class ClockJump:
    before_ns: int
    after_ns: int

    @property
    def delta_ns(self) -> int:
        return self.after_ns - self.before_ns


class ClockWatch:
    """The sim clock as the node sees it: fed every /clock change (``changed``) and looked at
    once per diagnostics window (``look``)."""

    def __init__(self, sim_time: bool, catch_up_ns: int = int(SIM_CATCH_UP_S * 1e9)) -> None:
        self.sim_time = sim_time
        self.catch_up_ns = catch_up_ns
        self._steps: deque[int] = deque(maxlen=STEP_WINDOW)
        self.step_ns = 0                 # the largest recent forward /clock step (<= catch_up_ns)
        self.jumps_back = 0
        self.jumps_forward = 0           # forward steps beyond catch_up_ns (their ticks are partly skipped)
        self._last_look: int | None = None
        self._rate_prev: tuple[int, float] | None = None
        self.state = ClockState.WAITING if sim_time else ClockState.WALL
        self.sim_rate = float("nan")    # sim seconds per wall second over the last window

    def changed(self, before_ns: int, after_ns: int) -> ClockJump | None:
        """A /clock change from ``before_ns`` to ``after_ns``; returns the jump if it went back."""
        if after_ns < before_ns:
            self.jumps_back += 1
            return ClockJump(before_ns, after_ns)
        step = after_ns - before_ns
        if not before_ns:                                # the first /clock (from 0) is no step
            return None
        if step <= self.catch_up_ns:
            self._steps.append(step)
            self.step_ns = max(self._steps)
        else:                                            # beyond the catch-up limit: ticks will be skipped
            self.jumps_forward += 1
        return None

    def look(self, now_ns: int, wall_s: float) -> ClockState:
        """The clock's state at a diagnostics window (``now_ns``: the node clock, ``wall_s``: monotonic)."""
        if not self.sim_time:
            return self.state
        prev = self._last_look
        self._last_look = now_ns
        if now_ns == 0:
            self.state = ClockState.WAITING
        elif prev is not None and now_ns == prev:
            self.state = ClockState.PAUSED
        else:
            self.state = ClockState.RUNNING
        rate_prev = self._rate_prev
        self._rate_prev = (now_ns, wall_s)
        if rate_prev is not None and prev and now_ns >= rate_prev[0] and wall_s > rate_prev[1]:
            self.sim_rate = (now_ns - rate_prev[0]) / 1e9 / (wall_s - rate_prev[1])
        else:
            self.sim_rate = float("nan")
        return self.state
