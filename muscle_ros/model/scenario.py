"""Exertions: sequences of phases with force, activation and displacement profiles.

A phase holds its inputs for ``duration`` seconds.  Force drive: P_zew and a
are held over each step (zero-order hold).  Displacement drive: x_0 ramps
from ``displacement`` (or where the previous displacement phase ended) at
``velocity``; the command is given at each step's end, piecewise linear in
between.  ``reset: true`` returns the muscle to rest at the phase start.
``profile`` gives time profiles instead: ``{activation|external_force|
displacement: [[t, value], ...]}`` in phase time, linearly interpolated.
A scenario may list ``parts`` (other scenario names); each part starts from rest.
"""

from __future__ import annotations

import math
from itertools import pairwise
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import yaml
from numpy.typing import NDArray

from .. import CONFIG_DIR
from .errors import ConfigError
from .types import Drive

__all__ = ["Phase", "Scenario", "ScenarioSamples", "SCENARIO_DIR", "scenario_names"]

SCENARIO_DIR = CONFIG_DIR / "scenarios"
_PROFILE_KEYS = ("external_force", "activation", "displacement")
_PHASE_KEYS = {"name", "duration", "drive", "external_force", "activation", "velocity",
               "displacement", "reset", "profile"}


def _number(d: Mapping[str, Any], key: str, where: str, default: float | None) -> float | None:
    if key not in d or d[key] is None:
        return default
    value = d[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(f"{where}.{key}", f"{value!r}", "a finite number")
    return float(value)


@dataclass(frozen=True)
class Phase:
    name: str
    duration: float
    drive: Drive
    external_force: float = 0.0
    activation: float = 0.0
    velocity: float = 0.0
    displacement: float | None = None
    reset: bool = False
    profile: Mapping[str, tuple[tuple[float, float], ...]] = field(default_factory=dict)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], where: str = "phase") -> "Phase":
        if not isinstance(d, Mapping):
            raise ConfigError(where, f"{d!r}", "a mapping with name, duration, drive, ...")
        unknown = sorted(set(d) - _PHASE_KEYS)
        if unknown:
            raise ConfigError(f"{where}.{unknown[0]}", "unknown key", ", ".join(sorted(_PHASE_KEYS)))
        duration = _number(d, "duration", where, None)
        if duration is None or duration <= 0:
            raise ConfigError(f"{where}.duration", f"{d.get('duration')!r}", "a duration > 0 s")
        activation = _number(d, "activation", where, 0.0)
        assert activation is not None
        if not 0.0 <= activation <= 1.0:
            raise ConfigError(f"{where}.activation", f"{activation}", "0 <= a <= 1")
        profile: dict[str, tuple[tuple[float, float], ...]] = {}
        for key, pts in dict(d.get("profile") or {}).items():
            if key not in _PROFILE_KEYS:
                raise ConfigError(f"{where}.profile.{key}", "unknown profile", ", ".join(_PROFILE_KEYS))
            try:
                arr = tuple((float(t), float(v)) for t, v in pts)
            except (TypeError, ValueError):
                raise ConfigError(f"{where}.profile.{key}", f"{pts!r}", "a list of [t, value] pairs") from None
            times = [t for t, _ in arr]
            if not arr or any(b < a for a, b in pairwise(times)) or not all(map(math.isfinite, times)):
                raise ConfigError(f"{where}.profile.{key}", "times not increasing", "[t, value] pairs in time order")
            if key == "activation" and not all(0.0 <= v <= 1.0 for _, v in arr):
                raise ConfigError(f"{where}.profile.activation", "value outside [0, 1]", "0 <= a <= 1")
            profile[key] = arr
        return cls(
            name=str(d.get("name", where)),
            duration=duration,
            drive=Drive.parse(d.get("drive", "force"), field=f"{where}.drive"),
            external_force=_number(d, "external_force", where, 0.0) or 0.0,
            activation=activation,
            velocity=_number(d, "velocity", where, 0.0) or 0.0,
            displacement=_number(d, "displacement", where, None),
            reset=bool(d.get("reset", False)),
            profile=profile,
        )

    def value(self, key: str, t: NDArray[np.float64]) -> NDArray[np.float64]:
        pts = self.profile[key]
        return np.interp(t, [p[0] for p in pts], [p[1] for p in pts])


@dataclass(frozen=True)
class ScenarioSamples:
    """Per-step inputs at a rate: step k runs from t[k] to t[k] + 1/rate."""

    rate_hz: float
    t: NDArray[np.float64]
    drive: tuple[Drive, ...]
    external_force: NDArray[np.float64]
    activation: NDArray[np.float64]
    insertion_displacement: NDArray[np.float64]      # command at the step's end
    reset: NDArray[np.bool_]                         # return to rest before the step
    phase: NDArray[np.int64]
    phase_names: tuple[str, ...]

    @property
    def steps(self) -> int:
        return len(self.t)


@dataclass(frozen=True)
class Scenario:
    name: str
    phases: tuple[Phase, ...]
    description: str = ""

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "Scenario":
        if not isinstance(d, Mapping):
            raise ConfigError("scenario", f"{type(d).__name__}", "a mapping with name and phases")
        name = str(d.get("name", "scenario"))
        phases: list[Phase] = []
        if "parts" in d:
            for part in d["parts"]:
                sub = Scenario.load(str(part)) if not isinstance(part, Mapping) else Scenario.from_dict(part)
                for k, ph in enumerate(sub.phases):
                    phases.append(ph if k or not phases else _with_reset(ph))
        if "phases" in d:
            if not isinstance(d["phases"], list):
                raise ConfigError("phases", f"{d['phases']!r}", "a list of phases")
            phases += [Phase.from_dict(p, where=f"phases[{i}]") for i, p in enumerate(d["phases"])]
        if not phases:
            raise ConfigError("phases", "missing or empty", "a non-empty list of phases (or parts)")
        names = [p.name for p in phases]
        if len(set(names)) != len(names):
            raise ConfigError("phases", f"repeated phase names {names}", "distinct names")
        scenario = cls(name=name, phases=tuple(phases), description=str(d.get("description", "")))
        scenario._check_displacement_starts()
        return scenario

    @classmethod
    def from_yaml(cls, path: str | Path) -> "Scenario":
        path = Path(path)
        try:
            with path.open() as fh:
                data = yaml.safe_load(fh)
        except OSError as exc:
            raise ConfigError("scenario", f"cannot read {path}: {exc.strerror}", "an existing YAML file") from None
        if isinstance(data, dict):
            data.setdefault("name", path.stem)
        return cls.from_dict(data)

    @classmethod
    def load(cls, spec: str | Path) -> "Scenario":
        """A scenario name from config/scenarios/ or a YAML path."""
        path = Path(spec)
        if path.suffix in (".yaml", ".yml") or path.exists():
            return cls.from_yaml(path)
        candidate = SCENARIO_DIR / f"{spec}.yaml"
        if not candidate.is_file():
            raise ConfigError("scenario", f"unknown scenario {spec!r}",
                              ", ".join(scenario_names()) + ", or a YAML path")
        return cls.from_yaml(candidate)

    def _check_displacement_starts(self) -> None:
        previous: Phase | None = None
        for i, ph in enumerate(self.phases):
            if (ph.drive is Drive.DISPLACEMENT and ph.displacement is None and "displacement" not in ph.profile
                    and not ph.reset and previous is not None and previous.drive is not Drive.DISPLACEMENT):
                raise ConfigError(f"phases[{i}].displacement", "missing after a force-drive phase",
                                  "a start displacement [m], reset: true, or a displacement profile")
            previous = ph

    @property
    def duration(self) -> float:
        return sum(p.duration for p in self.phases)

    def sample(self, rate_hz: float) -> ScenarioSamples:
        if not (math.isfinite(rate_hz) and rate_hz > 0):
            raise ConfigError("rate_hz", f"{rate_hz!r}", "a finite rate > 0 Hz")
        h = 1.0 / rate_hz
        cols: dict[str, list[NDArray[Any]]] = {k: [] for k in ("f", "a", "x", "r", "p")}
        drives: list[Drive] = []
        x_end = 0.0
        for i, ph in enumerate(self.phases):
            steps = max(1, int(round(ph.duration * rate_hz)))
            t0 = np.arange(steps, dtype=np.float64) * h           # step starts, phase time
            t1 = t0 + h                         # step ends
            f = ph.value("external_force", t0) if "external_force" in ph.profile else np.full(steps, ph.external_force)
            a = ph.value("activation", t0) if "activation" in ph.profile else np.full(steps, ph.activation)
            if "displacement" in ph.profile:
                x = ph.value("displacement", t1)
            else:
                start = ph.displacement if ph.displacement is not None else (0.0 if ph.reset else x_end)
                x = start + ph.velocity * t1
            if ph.drive is Drive.DISPLACEMENT:
                x_end = float(x[-1])
            elif ph.reset or i == 0:
                x_end = 0.0
            r = np.zeros(steps, dtype=bool)
            r[0] = ph.reset
            cols["f"].append(f)
            cols["a"].append(a)
            cols["x"].append(x if ph.drive is Drive.DISPLACEMENT else np.zeros(steps))
            cols["r"].append(r)
            cols["p"].append(np.full(steps, i))
            drives += [ph.drive] * steps
        total = len(drives)
        return ScenarioSamples(
            rate_hz=float(rate_hz), t=np.arange(total, dtype=np.float64) * h, drive=tuple(drives),
            external_force=np.concatenate(cols["f"]), activation=np.concatenate(cols["a"]),
            insertion_displacement=np.concatenate(cols["x"]), reset=np.concatenate(cols["r"]),
            phase=np.concatenate(cols["p"]).astype(np.int64),
            phase_names=tuple(p.name for p in self.phases))


def _with_reset(ph: Phase) -> Phase:
    from dataclasses import replace

    return replace(ph, reset=True)


def scenario_names() -> tuple[str, ...]:
    return tuple(sorted(p.stem for p in SCENARIO_DIR.glob("*.yaml")))
