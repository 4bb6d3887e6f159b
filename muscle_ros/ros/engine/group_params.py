"""The group node's parameters (ROS 2 nested-parameter convention).  Pure (no rclpy).

A params file for the group node ``/arm/muscles``::

    /arm/muscles:
      ros__parameters:
        rate_hz: 1000.0
        muscles: [biceps, triceps, brachialis]
        solver: des                      # group default of a per-muscle key
        biceps:  {form: M1_I_A1}         # arrives as the parameter biceps.form
        triceps: {form: M3_II_B2, solver: ide}
        brachialis: {drive: displacement, joint: elbow, moment_arm: 0.035}   # joint space

Group-level names are NodeParams' (one validation, ``params.parse_params``) plus
``muscles``, ``per_muscle_topics`` and ``surface_points_rate_hz``; ``<muscle>.<key>`` may set any of
PER_MUSCLE_KEYS and falls back to the group value.  A muscle with ``joint`` is a
joint-space muscle (``joint``/``moment_arm``/``joint_ref`` as the single node's, the
same validation: it must be in displacement drive; x_0 follows ``/joint_states``).  Anything else — an unknown
key, a muscle not in ``muscles``, a bad value — raises ParameterError naming
``<muscle>.<key>`` (or the group name) and what is allowed.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ...model import Chain
from ..errors import ParameterError, UnknownParameter
from .param_hints import ROS_STANDARD, closest, is_ros_standard
from .params import DEFAULTS, NodeParams, build_chain, parse_params

__all__ = [
    "GROUP_KEYS",
    "GROUP_NODE_KEYS",
    "PER_MUSCLE_KEYS",
    "ROS_STANDARD",
    "GroupParams",
    "MuscleSpec",
    "build_chains",
    "group_defaults",
    "muscles_without_section",
    "parse_group",
]

# what a single node has per muscle (everything else is a property of the loop / process)
PER_MUSCLE_KEYS = ("form", "solver", "drive", "max_internal_force", "force_limit", "displacement_limit",
                   "stale_timeout_s", "joint", "moment_arm", "joint_ref", "activation_dynamics",
                   "activation_time_constant", "deactivation_time_constant", "activation_shape_factor",
                   "emg_max")
GROUP_ONLY_KEYS = ("muscles", "per_muscle_topics", "surface_points_rate_hz")
GROUP_NODE_KEYS = tuple(k for k in DEFAULTS.as_ros() if k not in PER_MUSCLE_KEYS)   # one value per group
GROUP_KEYS = tuple(DEFAULTS.as_ros()) + GROUP_ONLY_KEYS
_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")


@dataclass(frozen=True)
class MuscleSpec:
    """One muscle of the group: its name and its effective (single-node) parameters."""

    name: str
    params: NodeParams


@dataclass(frozen=True)
class GroupParams:
    node: NodeParams                     # group-level values (rate_hz, loop, record, ...)
    muscles: tuple[MuscleSpec, ...]
    per_muscle_topics: bool = False
    surface_points_rate_hz: float = 0.0   # muscles/surface_points published (and recorded) at this rate; 0: every tick

    @property
    def surface_points_every(self) -> int:
        """Ticks per muscles/surface_points message (1: every tick)."""
        return 1 if self.surface_points_rate_hz <= 0.0 else round(self.node.rate_hz / self.surface_points_rate_hz)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.muscles)

    @property
    def m(self) -> int:
        return len(self.muscles)

    def as_ros(self) -> dict[str, Any]:
        """Flat ROS parameters (nested names) that parse back to this group."""
        out = self.node.as_ros()
        out["muscles"] = list(self.names)
        out["per_muscle_topics"] = self.per_muscle_topics
        out["surface_points_rate_hz"] = self.surface_points_rate_hz
        for s in self.muscles:
            ros = s.params.as_ros()
            for k in PER_MUSCLE_KEYS:
                out[f"{s.name}.{k}"] = ros[k]
        return out


def group_defaults() -> dict[str, Any]:
    """Group-level names and their defaults (what the node declares before reading ``muscles``)."""
    return {**DEFAULTS.as_ros(), "muscles": [], "per_muscle_topics": False, "surface_points_rate_hz": 0.0}


def _muscle_names(value: Any) -> tuple[str, ...]:
    allowed = "a non-empty list of unique muscle names (letters, digits, underscores; not a group parameter name)"
    if isinstance(value, str) or not isinstance(value, Sequence) or not value:
        raise ParameterError("muscles", value, allowed)
    names = tuple(value)
    for n in names:
        if not isinstance(n, str) or not _NAME.match(n) or n in GROUP_KEYS:
            raise ParameterError("muscles", value, allowed)
    if len(set(names)) != len(names):
        raise ParameterError("muscles", value, allowed)
    return names


def _prefixed(exc: ParameterError, prefix: str) -> ParameterError:
    return ParameterError(f"{prefix}.{exc.name}", exc.value, exc.allowed)


def parse_group(raw: Mapping[str, Any]) -> GroupParams:
    """Validate the flat parameters ``raw`` (``biceps.form`` style names) of a group node."""
    if "muscles" not in raw:
        raise ParameterError("muscles", None, "a non-empty list of muscle names (parameter 'muscles' is required)")
    names = _muscle_names(raw["muscles"])
    group_raw: dict[str, Any] = {}
    per: dict[str, dict[str, Any]] = {n: {} for n in names}
    per_muscle_topics = False
    sp_rate: Any = 0.0
    for key, value in raw.items():
        if is_ros_standard(key) or key == "muscles":
            continue
        if key == "per_muscle_topics":
            if not isinstance(value, bool):
                raise ParameterError(key, value, "true or false")
            per_muscle_topics = value
        elif key == "surface_points_rate_hz":
            sp_rate = value
        elif "." in key:
            muscle, sub = key.split(".", 1)
            if muscle not in per:
                raise UnknownParameter(key, value, f"a muscle of 'muscles' ({', '.join(names)}) "
                                                   f"followed by .{'|.'.join(PER_MUSCLE_KEYS)}",
                                       tuple(f"{m}.{sub}" for m in closest(muscle, names)))
            if sub not in PER_MUSCLE_KEYS:
                group_key = " (a group-level key: one value for the whole group)" if sub in GROUP_KEYS else ""
                raise UnknownParameter(key, value, f"per-muscle keys {', '.join(PER_MUSCLE_KEYS)}{group_key}",
                                       tuple(f"{muscle}.{k}" for k in closest(sub, PER_MUSCLE_KEYS)))
            per[muscle][sub] = value
        elif key in DEFAULTS.as_ros():
            group_raw[key] = value
        else:
            raise UnknownParameter(key, value, "a group parameter (" + ", ".join(GROUP_KEYS)
                                   + ") or <muscle>.<key> with a muscle of 'muscles'", closest(key, GROUP_KEYS))
    node = parse_params(group_raw)
    muscles = []
    for n in names:
        try:
            p = parse_params(per[n], node)
        except ParameterError as exc:
            raise _prefixed(exc, n) from None
        muscles.append(MuscleSpec(n, p))
    return GroupParams(node, tuple(muscles), per_muscle_topics, _surface_points_rate(sp_rate, node.rate_hz))


def _surface_points_rate(value: Any, rate_hz: float) -> float:
    """surface_points_rate_hz: 0 (every tick) or a rate that is rate_hz over a whole number of ticks."""
    allowed = (f"0 (every tick) or rate_hz / N for a whole N >= 1 (rate_hz {rate_hz:g}: e.g. {rate_hz / 10:g}, "
               f"{rate_hz / 2:g} or {rate_hz:g})")
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
        raise ParameterError("surface_points_rate_hz", value, allowed)
    v = float(value)
    if v == 0.0:
        return 0.0
    n = rate_hz / v
    if v > rate_hz or abs(n - round(n)) > 1e-9 * n:
        raise ParameterError("surface_points_rate_hz", value, allowed)
    return v


def muscles_without_section(raw: Mapping[str, Any], names: Sequence[str]) -> tuple[str, ...]:
    """The muscles of ``names`` for which ``raw`` has no ``<muscle>.<key>`` entry (they run on the group values)."""
    have = {key.split(".", 1)[0] for key in raw if "." in key}
    return tuple(n for n in names if n not in have)


def build_chains(g: GroupParams) -> tuple[Chain, ...]:
    """Each muscle's chain; a bad form raises ParameterError naming ``<muscle>.form``."""
    chains = []
    for s in g.muscles:
        try:
            chains.append(build_chain(s.params))
        except ParameterError as exc:
            raise _prefixed(exc, s.name) from None
    return tuple(chains)
