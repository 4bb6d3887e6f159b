"""The node's parameters: names, defaults, validation.  Pure (no rclpy).

Every invalid value raises ParameterError naming the parameter and what is
allowed, so start-up stops with a clear message.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from enum import Enum
from typing import Any, Mapping

from ...model import Chain, ConfigError, Drive, Solver, load_chain
from ...model.joints import JointMuscle, MomentArm
from ...signals.activation import ActivationKind, ActivationParams
from ...signals.emg import EmgFilter
from .clocks import StampLimits
from ..errors import ParameterError
from .timed import Hold

__all__ = ["LoopKind", "GcMode", "TopicScope", "RtAuto", "ExcitationSource", "NodeParams", "DEFAULTS",
           "RUNTIME_SETTABLE", "AUTO_RT_PRIORITY", "AUTO_INPUT_DELAY_PERIODS", "STAMP_SKEW_INPUT_DELAYS",
           "STAMP_SKEW_MIN_S", "STAMP_AGE_AUTO_S", "Hold", "parse_params", "build_chain"]

AUTO_RT_PRIORITY = 20        # SCHED_FIFO priority that realtime_priority 'auto' asks for
AUTO_INPUT_DELAY_PERIODS = 2  # input_delay 'auto' = this many tick periods (chosen by measurement)
STAMP_SKEW_INPUT_DELAYS = 5   # max_stamp_skew_s 'auto' = this many input delays ...
STAMP_SKEW_MIN_S = 0.05       # ... but at least 50 ms
STAMP_AGE_AUTO_S = 1.0        # max_stamp_age_s 'auto'


class LoopKind(str, Enum):
    """How ticks are timed.  THREAD: a dedicated thread sleeping to absolute
    deadlines (default, chosen by measurement); TIMER: an rclpy timer under a
    SingleThreadedExecutor; EVENTS: an rclpy timer under the EventsExecutor."""

    THREAD = "thread"
    TIMER = "timer"
    EVENTS = "events"


class GcMode(str, Enum):
    """FREEZE: gc.freeze() after start-up (full collections only scan objects
    made afterwards); DISABLE: no automatic collection during the run;
    DEFAULT: Python's defaults."""

    FREEZE = "freeze"
    DISABLE = "disable"
    DEFAULT = "default"


class TopicScope(str, Enum):
    """RELATIVE: topics resolve in the node's namespace (docs/contract.md); PRIVATE: under
    the node name (~/topic), so muscles can share a namespace."""

    RELATIVE = "relative"
    PRIVATE = "private"


class RtAuto(str, Enum):
    """``realtime_priority: auto``: SCHED_FIFO at AUTO_RT_PRIORITY when the process may
    (root / CAP_SYS_NICE / an RLIMIT_RTPRIO allowance), else normal scheduling (one log line).
    ``cpu_dma_latency_us: auto``: a 0 us request while the loop runs SCHED_FIFO, else none.
    ``input_delay: auto``: AUTO_INPUT_DELAY_PERIODS tick periods.
    ``max_internal_force: auto``: the chain's own F_max (20 N for the forms; a custom chain's YAML value)."""

    AUTO = "auto"


class ExcitationSource(str, Enum):
    """Where a first_order muscle's excitation comes from: the ``excitation`` topic, or the ``emg``
    topic's raw EMG through the envelope (signals.emg).  The other one is refused and counted."""

    EXCITATION = "excitation"
    EMG = "emg"


@dataclass(frozen=True)
class NodeParams:
    form: str = "M1_I_A1"
    solver: Solver = Solver.DES
    drive: Drive = Drive.FORCE
    rate_hz: float = 1000.0
    # F_max [N]; auto = the chain's own (20 N for every preset form, a custom chain's
    # max_internal_force as its YAML gives it)
    max_internal_force: float | RtAuto = RtAuto.AUTO
    record: str = ""
    # split the recording into <record>_0.mcap, _1.mcap, ... (as rosbag2 --max-bag-duration /
    # --max-bag-size); 0 = no split.  Splitting bounds the recorder's memory (one index entry
    # per chunk until a file is finished) and what a crash can leave unfinished.
    record_max_duration_s: float = 600.0
    record_max_size_mb: float = 256.0   # 1 MB = 10^6 bytes
    loop: LoopKind = LoopKind.THREAD
    gc_mode: GcMode = GcMode.FREEZE
    # SCHED_FIFO priority of the loop thread (the executor and DDS threads run one below);
    # 0 = normal scheduling; auto = AUTO_RT_PRIORITY if permitted, else 0
    realtime_priority: int | RtAuto = RtAuto.AUTO
    # hold a /dev/cpu_dma_latency request of this many us while running (-1 = leave the system
    # alone); auto = 0 us (idle CPUs poll) while the loop thread runs SCHED_FIFO, else -1
    cpu_dma_latency_us: int | RtAuto = RtAuto.AUTO
    max_catch_up: int = 50              # ticks run back-to-back after a late wake-up; beyond: skipped
    stale_timeout_s: float = 0.1        # an input not refreshed for this long is stale (0 = never)
    force_limit: float = 1.0e4          # |P_zew| above this is rejected [N]
    displacement_limit: float = 1.0     # |x_0| above this is rejected [m]
    diagnostics_rate_hz: float = 1.0
    frame_id: str = ""                  # header.frame_id of the outputs; empty = the node name
    topic_scope: TopicScope = TopicScope.RELATIVE
    # timed inputs: a sample is applied at its time (header stamp, else receive time) plus
    # input_delay [s] (a jitter buffer); 0 = immediate (the latest sample, at the next tick);
    # auto = AUTO_INPUT_DELAY_PERIODS tick periods
    input_delay: float | RtAuto = RtAuto.AUTO
    hold_external_force: Hold = Hold.ZOH
    hold_activation: Hold = Hold.ZOH
    hold_insertion_displacement: Hold = Hold.FOH
    hold_excitation: Hold = Hold.ZOH
    dejitter: bool = True               # unstamped inputs: place samples on the sender's estimated grid
    # stamped inputs: a stamp more than max_stamp_skew_s ahead of the node's clock or more than
    # max_stamp_age_s behind it is from another clock and rejected (counted <input>.skewed);
    # auto = STAMP_SKEW_INPUT_DELAYS input delays, at least STAMP_SKEW_MIN_S / STAMP_AGE_AUTO_S
    max_stamp_skew_s: float | RtAuto = RtAuto.AUTO
    max_stamp_age_s: float | RtAuto = RtAuto.AUTO
    # joint space: the muscle's joint in /joint_states (empty = none), its moment arm r(q) [m]
    # (coefficients c_0, c_1, ... of r = sum c_i q^i; one value = constant) and the angle
    # where x_0 = 0 [rad].  With a joint the node runs in displacement drive from /joint_states.
    joint: str = ""
    moment_arm: tuple[float, ...] = (0.0,)
    joint_ref: float = 0.0
    # the node FQNs allowed to publish on the command inputs (empty = anyone); while another
    # node publishes on an input, that input is not taken (ros/nodes/command_guard.py)
    command_publishers: tuple[str, ...] = ()
    # activation dynamics (signals.activation): none = the activation input is a; first_order =
    # the excitation input drives a (OpenSim's first-order dynamics, CEINMS's shape factor A)
    activation_dynamics: ActivationKind = ActivationKind.NONE
    activation_time_constant: float = 0.010
    deactivation_time_constant: float = 0.040
    activation_shape_factor: float = 0.0
    # EMG in (excitation_source emg): raw samples at emg_rate_hz -> high-pass -> |.| -> low-pass
    # envelope / emg_max, clipped to [0, 1] -> excitation, applied emg_delay_s after the sample
    excitation_source: ExcitationSource = ExcitationSource.EXCITATION
    emg_rate_hz: float = 1000.0
    emg_highpass_hz: float = 30.0
    emg_lowpass_hz: float = 6.0
    emg_max: float = 1.0
    emg_delay_s: float = 0.02

    def emg_filter(self) -> EmgFilter:
        return EmgFilter(self.emg_rate_hz, self.emg_highpass_hz, self.emg_lowpass_hz)

    @property
    def takes_emg(self) -> bool:
        """A first_order muscle whose excitation is the EMG envelope."""
        return self.activation_params().dynamic and self.excitation_source is ExcitationSource.EMG

    def activation_params(self) -> ActivationParams:
        return ActivationParams(self.activation_dynamics, self.activation_time_constant,
                                self.deactivation_time_constant, self.activation_shape_factor)

    def joint_muscle(self) -> JointMuscle | None:
        """The joint-space mapping, or None without a joint."""
        if not self.joint:
            return None
        return JointMuscle(self.joint, MomentArm(self.moment_arm), self.joint_ref)

    def input_delay_s(self) -> float:
        """input_delay in seconds (auto resolved)."""
        if isinstance(self.input_delay, RtAuto):
            return AUTO_INPUT_DELAY_PERIODS / self.rate_hz
        return self.input_delay

    def stamp_limits(self) -> StampLimits:
        """max_stamp_skew_s / max_stamp_age_s in ns (auto resolved; inf: no limit)."""
        ahead = (max(STAMP_SKEW_INPUT_DELAYS * self.input_delay_s(), STAMP_SKEW_MIN_S)
                 if isinstance(self.max_stamp_skew_s, RtAuto) else self.max_stamp_skew_s)
        behind = STAMP_AGE_AUTO_S if isinstance(self.max_stamp_age_s, RtAuto) else self.max_stamp_age_s
        big = 2**62
        return StampLimits(min(int(ahead * 1e9), big) if math.isfinite(ahead) else big,
                           min(int(behind * 1e9), big) if math.isfinite(behind) else big)

    def hold_of(self, channel: str) -> Hold:
        """The hold mode of input ``channel`` (external_force, activation, insertion_displacement)."""
        return getattr(self, f"hold_{channel}")

    def as_ros(self) -> dict[str, Any]:
        """Plain values (str/float/int) as ROS parameters carry them."""
        out: dict[str, Any] = {}
        for f in fields(self):
            v = getattr(self, f.name)
            out[f.name] = v.value if isinstance(v, Enum) else (list(v) if isinstance(v, tuple) else v)
        return out


DEFAULTS = NodeParams()
RUNTIME_SETTABLE = frozenset({"drive", "stale_timeout_s", "force_limit", "displacement_limit"})


def _enum(cls: type[Enum], name: str, value: Any) -> Any:
    try:
        return cls(str(value).lower())
    except ValueError:
        raise ParameterError(name, value, ", ".join(str(m.value) for m in cls)) from None


def _number(name: str, value: Any, *, positive: bool = False, non_negative: bool = False,
            integer: bool = False, allowed: str) -> Any:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(name, value, allowed)
    if integer and (not isinstance(value, int)):
        if not float(value).is_integer():
            raise ParameterError(name, value, allowed)
        value = int(value)
    if not math.isfinite(value) or (positive and value <= 0) or (non_negative and value < 0):
        raise ParameterError(name, value, allowed)
    return int(value) if integer else float(value)


def _auto_or_number(name: str, value: Any, allowed: str, lo: float, hi: float, *, integer: bool = False,
                    too_high: str = "") -> Any:
    """``auto`` (RtAuto.AUTO) or a number in [lo, hi]; the error names ``allowed`` (+ ``too_high`` above hi)."""
    if isinstance(value, str) and value.strip().lower() == RtAuto.AUTO.value:
        return RtAuto.AUTO
    v = _number(name, value, integer=integer, allowed=allowed)
    if v < lo:
        raise ParameterError(name, value, allowed)
    if v > hi:
        raise ParameterError(name, value, allowed + too_high)
    return v


def _node_names(name: str, value: Any) -> tuple[str, ...]:
    """A list of node FQNs (``/ns/node``); an empty list (ROS gives [] or an empty byte array) = ()."""
    allowed = "a list of fully qualified node names, e.g. [/bar_ctl, /arm/controller] (empty = anyone)"
    if isinstance(value, str) or not isinstance(value, (list, tuple)):
        raise ParameterError(name, value, allowed)
    out = []
    for v in value:
        if not isinstance(v, str) or not v.startswith("/") or v.endswith("/") or "//" in v or " " in v:
            raise ParameterError(name, value, allowed)
        out.append(v)
    return tuple(out)


def parse_params(raw: Mapping[str, Any], base: NodeParams = DEFAULTS, drive_given: bool | None = None) -> NodeParams:
    """Validate ``raw`` (name -> value) over ``base``; unknown names are ignored by the caller.

    A muscle with a joint takes displacement drive (x_0 follows /joint_states) unless a drive
    was given (``drive_given``; None: ``"drive" in raw``): a given force drive is an error."""
    kw: dict[str, Any] = {}
    for name, value in raw.items():
        if name == "form":
            if not isinstance(value, str) or not value:
                raise ParameterError(name, value, "a form name M{1,2,3}_{I,II}_{A,B,C}{1,2,3} or a chain YAML path")
            kw[name] = value
        elif name == "solver":
            try:
                kw[name] = Solver.parse(str(value))
            except ConfigError:
                raise ParameterError(name, value, ", ".join(s.value for s in Solver)) from None
        elif name == "drive":
            try:
                kw[name] = Drive.parse(str(value))
            except ConfigError:
                raise ParameterError(name, value, ", ".join(d.value for d in Drive)) from None
        elif name == "rate_hz":
            kw[name] = _number(name, value, positive=True, allowed="a finite rate > 0 Hz")
        elif name == "max_internal_force":
            kw[name] = _auto_or_number(name, value, "auto (the chain's own) or a finite force >= 0 N", 0.0, math.inf)
        elif name in ("record", "frame_id"):
            if not isinstance(value, str):
                raise ParameterError(name, value,
                                     "a string" + (" (MCAP bag path, empty = off)" if name == "record" else ""))
            kw[name] = value
        elif name == "record_max_duration_s":
            kw[name] = _number(name, value, non_negative=True,
                               allowed="a finite time >= 0 s (0 = no split by duration)")
        elif name == "record_max_size_mb":
            v = _number(name, value, non_negative=True, allowed="a finite size >= 1 MB, or 0 (no split by size)")
            if 0 < v < 1:
                raise ParameterError(name, value, "a finite size >= 1 MB, or 0 (no split by size)")
            kw[name] = v
        elif name == "loop":
            kw[name] = _enum(LoopKind, name, value)
        elif name == "topic_scope":
            kw[name] = _enum(TopicScope, name, value)
        elif name == "gc_mode":
            kw[name] = _enum(GcMode, name, value)
        elif name == "realtime_priority":
            kw[name] = _auto_or_number(name, value, "auto or an integer 0 (off) .. 99", 0, 99, integer=True)
        elif name == "cpu_dma_latency_us":
            kw[name] = _auto_or_number(name, value, "auto, an integer -1 (leave the system alone) or >= 0 (us)",
                                       -1, math.inf, integer=True)
        elif name == "max_catch_up":
            kw[name] = _number(name, value, non_negative=True, integer=True, allowed="an integer >= 0 (ticks)")
        elif name == "stale_timeout_s":
            kw[name] = _number(name, value, non_negative=True, allowed="a finite time >= 0 s (0 = never stale)")
        elif name in ("force_limit", "displacement_limit"):
            kw[name] = _number(name, value, positive=True, allowed="a finite limit > 0")
        elif name == "input_delay":
            kw[name] = _auto_or_number(name, value, "auto or a delay >= 0 s (0 = apply each input at the next tick)",
                                       0.0, 10.0, too_high=", at most 10 s")
        elif name in ("max_stamp_skew_s", "max_stamp_age_s"):
            allowed = "auto or a time > 0 s (.inf = no limit)"
            if isinstance(value, (int, float)) and not isinstance(value, bool) and value == math.inf:
                kw[name] = math.inf
            else:
                kw[name] = _auto_or_number(name, value, allowed, 1e-9, math.inf)
        elif name == "activation_dynamics":
            kw[name] = _enum(ActivationKind, name, value)
        elif name in ("activation_time_constant", "deactivation_time_constant"):
            kw[name] = _number(name, value, positive=True, allowed="a finite time constant > 0 s")
            if kw[name] > 10.0:
                raise ParameterError(name, value, "a finite time constant > 0 s, at most 10 s")
        elif name == "excitation_source":
            kw[name] = _enum(ExcitationSource, name, value)
        elif name in ("emg_rate_hz", "emg_highpass_hz", "emg_lowpass_hz"):
            kw[name] = _number(name, value, positive=True, allowed="a finite frequency > 0 Hz")
        elif name == "emg_max":
            kw[name] = _number(name, value, positive=True, allowed="the channel's maximum envelope > 0 (its unit)")
        elif name == "emg_delay_s":
            v = _number(name, value, non_negative=True, allowed="an electromechanical delay >= 0 s, at most 1 s")
            if v > 1.0:
                raise ParameterError(name, value, "an electromechanical delay >= 0 s, at most 1 s")
            kw[name] = v
        elif name == "activation_shape_factor":
            v = _number(name, value, allowed="a finite shape factor A in [-20, 20] (0 = linear)")
            if abs(v) > 20.0:
                raise ParameterError(name, value, "a finite shape factor A in [-20, 20] (0 = linear)")
            kw[name] = v
        elif name in ("hold_external_force", "hold_activation", "hold_insertion_displacement", "hold_excitation"):
            kw[name] = _enum(Hold, name, value)
        elif name == "dejitter":
            if isinstance(value, bool):
                kw[name] = value
            elif isinstance(value, str) and value.strip().lower() in ("true", "false"):
                kw[name] = value.strip().lower() == "true"
            else:
                raise ParameterError(name, value, "true or false")
        elif name == "joint":
            if not isinstance(value, str):
                raise ParameterError(name, value, "a joint name as in /joint_states (empty = no joint)")
            kw[name] = value
        elif name == "moment_arm":
            try:
                kw[name] = MomentArm.parse(value).coefficients
            except ConfigError:
                raise ParameterError(name, value, "a finite moment arm [m] or a list of polynomial "
                                                  "coefficients c_0, c_1, ... (r = sum c_i q^i)") from None
        elif name == "joint_ref":
            kw[name] = _number(name, value, allowed="a finite angle [rad]")
        elif name == "command_publishers":
            kw[name] = _node_names(name, value)
        elif name == "diagnostics_rate_hz":
            kw[name] = _number(name, value, positive=True, allowed="a finite rate > 0 Hz")
    out = replace(base, **kw)
    try:
        out.emg_filter()
    except ValueError as exc:
        bad = next((k for k in ("emg_highpass_hz", "emg_lowpass_hz", "emg_rate_hz") if k in str(exc)), "emg_rate_hz")
        raise ParameterError(bad, getattr(out, bad), str(exc).split(", not ")[0]) from None
    if out.joint and out.drive is not Drive.DISPLACEMENT:
        if not ("drive" in raw if drive_given is None else drive_given):
            return replace(out, drive=Drive.DISPLACEMENT)
        raise ParameterError("drive", out.drive.value, "displacement for a muscle with a joint "
                                                      f"({out.joint!r}: x_0 follows /joint_states)")
    return out


def build_chain(p: NodeParams) -> Chain:
    """The chain of ``p.form`` (preset name or chain YAML) with ``max_internal_force`` applied (auto: the chain's)."""
    try:
        chain = load_chain(p.form)
    except ConfigError as exc:
        allowed = exc.allowed if exc.field == "form" and exc.allowed else f"a form name or a valid chain YAML ({exc})"
        raise ParameterError("form", p.form, allowed) from None
    except (OSError, ValueError) as exc:
        raise ParameterError("form", p.form, f"a form name or a readable chain YAML ({exc})") from None
    if isinstance(p.max_internal_force, RtAuto):
        return chain
    return chain.with_max_internal_force(p.max_internal_force)
