"""Muscle chains: the 54 named forms of config/forms.yaml and custom chains.

A chain of n points (point 0 = insertion) joined by n elements; element j joins
point j to j+1, element n-1 joins point n-1 to the fixed origin.  Each element
is a spring K_j in parallel with a damper L_j = damping_factor * K_j; elements
in ``contractile`` also carry an internal force P_j = a * F_max * w_j.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field, replace
from fractions import Fraction
from functools import cached_property, lru_cache
from pathlib import Path
from typing import Any, Mapping, Sequence

import yaml

from .. import CONFIG_DIR
from .errors import ConfigError

__all__ = ["Chain", "form", "form_names", "chain_from_dict", "load_chain", "FORMS_FILE"]

FORMS_FILE = CONFIG_DIR / "forms.yaml"
_NAME = re.compile(r"^(M\d+)_(I{1,2})_([A-Z])(\d)$")


def _exact(value: Any, field_name: str) -> Fraction:
    """The exact rational a config number stands for (its decimal text)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, str, Fraction)):
        raise ConfigError(field_name, f"{value!r} is not a number", "a finite real number")
    try:
        exact = Fraction(str(value)) if not isinstance(value, Fraction) else value
    except (ValueError, ZeroDivisionError):
        raise ConfigError(field_name, f"{value!r} is not a number", "a finite real number") from None
    return exact


@dataclass(frozen=True)
class Chain:
    """One muscle model: masses, element stiffnesses, damping and contractile set.

    ``masses_exact``/``stiffness_exact``/``damping_exact`` keep the exact
    rationals the IDE derivation needs; the float tuples are for numerics.
    ``weights`` are the fractions w_j (sum 1) of F_max carried by each
    contractile element j (same order as ``contractile``).
    """

    name: str
    masses_exact: tuple[Fraction, ...]
    stiffness_exact: tuple[Fraction, ...]
    damping_exact: Fraction
    contractile: tuple[int, ...]
    weights_exact: tuple[Fraction, ...]
    max_internal_force: float = 20.0
    metadata: Mapping[str, Any] = field(default_factory=dict, compare=False, hash=False)

    def __post_init__(self) -> None:
        n = len(self.masses_exact)
        if n < 2:
            raise ConfigError("masses", f"{n} point(s) given", "at least 2 points")
        if len(self.stiffness_exact) != n:
            raise ConfigError(
                "stiffness", f"{len(self.stiffness_exact)} values for {n} points",
                f"exactly {n} values, one per element (the last joins the origin)")
        for j, m in enumerate(self.masses_exact):
            if m <= 0:
                raise ConfigError(f"masses[{j}]", f"{float(m)} kg", "a positive mass")
        for j, k in enumerate(self.stiffness_exact):
            if k <= 0:
                raise ConfigError(f"stiffness[{j}]", f"{float(k)} N/m", "a positive stiffness")
        if self.damping_exact <= 0:
            raise ConfigError("damping", f"{float(self.damping_exact)} s", "a positive factor L_j/K_j")
        if len(set(self.contractile)) != len(self.contractile):
            raise ConfigError("contractile", "repeated element index", "distinct indices")
        for j in self.contractile:
            if not 0 <= j <= n - 2:
                raise ConfigError("contractile", f"element {j}", f"indices 0..{n - 2}")
        if len(self.weights_exact) != len(self.contractile):
            raise ConfigError("weights", f"{len(self.weights_exact)} weights for "
                              f"{len(self.contractile)} contractile elements", "one per contractile element")
        if any(w < 0 for w in self.weights_exact):
            raise ConfigError("weights", "negative weight", "non-negative weights")
        if self.contractile and sum(self.weights_exact) != 1:
            raise ConfigError("weights", f"sum {float(sum(self.weights_exact))}", "weights summing to 1")
        if not (math.isfinite(self.max_internal_force) and self.max_internal_force >= 0):
            raise ConfigError("max_internal_force", f"{self.max_internal_force}", "a finite force >= 0 N")

    # -- float views -------------------------------------------------------
    @property
    def n(self) -> int:
        return len(self.masses_exact)

    # float views are cached (Fraction arithmetic showed in stepper set-up profiles)
    @cached_property
    def masses(self) -> tuple[float, ...]:
        return tuple(float(m) for m in self.masses_exact)

    @cached_property
    def stiffness(self) -> tuple[float, ...]:
        return tuple(float(k) for k in self.stiffness_exact)

    @cached_property
    def damping(self) -> tuple[float, ...]:
        """L_j [N s/m] of every element."""
        return tuple(float(self.damping_exact * k) for k in self.stiffness_exact)

    @property
    def damping_factor(self) -> float:
        return float(self.damping_exact)

    def internal_force_weights(self) -> tuple[float, ...]:
        """P_j / a [N] for every element j = 0..n-1 (0 where not contractile)."""
        per = [0.0] * self.n
        for j, w in zip(self.contractile, self.weights_exact, strict=True):
            per[j] = float(w) * self.max_internal_force
        return tuple(per)

    def with_max_internal_force(self, value: float) -> "Chain":
        return replace(self, max_internal_force=float(value))

    def to_dict(self) -> dict[str, Any]:
        """A YAML/JSON-ready description that ``chain_from_dict`` reads back exactly."""
        return {
            "name": self.name,
            "masses": [str(m) for m in self.masses_exact],
            "stiffness": [str(k) for k in self.stiffness_exact],
            "damping_factor": str(self.damping_exact),
            "contractile": list(self.contractile),
            "weights": [str(w) for w in self.weights_exact],
            "max_internal_force": self.max_internal_force,
            **({"metadata": dict(self.metadata)} if self.metadata else {}),
        }


def _mass_weights(masses: Sequence[Fraction], contractile: Sequence[int]) -> tuple[Fraction, ...]:
    total = sum((masses[j] for j in contractile), Fraction(0))
    return tuple(masses[j] / total for j in contractile)


def chain_from_dict(d: Mapping[str, Any], name: str | None = None) -> Chain:
    """A custom chain from a mapping (e.g. a YAML file).

    Keys: ``masses`` (n values, kg), ``stiffness`` (n values, N/m),
    ``damping_factor`` (default 0.1 s), ``contractile`` (element indices, or
    ``belly`` = 1..n-2, ``all_but_origin`` = 0..n-2; default belly),
    ``weights`` (default: mass-proportional, as in the study),
    ``max_internal_force`` (default 20 N), ``name``, ``metadata`` (optional: the geometry
    ``belly_length``, ``musculotendon_length``, ``tendon_diameter`` [m] as the presets carry it,
    which gives the chain its ``lengths`` output; see model.lengths).
    A mapping with only ``form: NAME`` gives that preset.
    """
    if not isinstance(d, Mapping):
        raise ConfigError("chain", f"{type(d).__name__}", "a mapping with masses and stiffness, or form")
    known = {"name", "form", "masses", "stiffness", "damping_factor", "contractile", "weights",
             "max_internal_force", "metadata"}
    unknown = sorted(set(d) - known)
    if unknown:
        raise ConfigError(unknown[0], "unknown key", ", ".join(sorted(known)))
    if "form" in d:
        chain = form(str(d["form"]))
        if "max_internal_force" in d:
            chain = chain.with_max_internal_force(float(d["max_internal_force"]))
        return chain
    for key in ("masses", "stiffness"):
        if key not in d:
            raise ConfigError(key, "missing", "a list of numbers")
        if not isinstance(d[key], (list, tuple)):
            raise ConfigError(key, f"{d[key]!r}", "a list of numbers")
    masses = tuple(_exact(m, f"masses[{j}]") for j, m in enumerate(d["masses"]))
    stiffness = tuple(_exact(k, f"stiffness[{j}]") for j, k in enumerate(d["stiffness"]))
    n = len(masses)
    spec = d.get("contractile", "belly")
    if spec == "belly":
        contractile = tuple(range(1, n - 1))
    elif spec == "all_but_origin":
        contractile = tuple(range(0, n - 1))
    elif isinstance(spec, (list, tuple)) and all(isinstance(j, int) and not isinstance(j, bool) for j in spec):
        contractile = tuple(spec)
    else:
        raise ConfigError("contractile", f"{spec!r}", "belly, all_but_origin or a list of element indices")
    if "weights" in d:
        weights = tuple(_exact(w, f"weights[{j}]") for j, w in enumerate(d["weights"]))
        total = sum(weights, Fraction(0))
        if total <= 0 and weights:
            raise ConfigError("weights", "sum is not positive", "non-negative weights with a positive sum")
        weights = tuple(w / total for w in weights) if weights else ()
    else:
        if any(not 0 <= j < n for j in contractile):
            raise ConfigError("contractile", f"{list(contractile)}", f"indices 0..{n - 2}")
        weights = _mass_weights(masses, contractile) if contractile else ()
    return Chain(
        name=str(name or d.get("name", "custom")),
        masses_exact=masses,
        stiffness_exact=stiffness,
        damping_exact=_exact(d.get("damping_factor", "0.1"), "damping_factor"),
        contractile=contractile,
        weights_exact=weights,
        max_internal_force=float(d.get("max_internal_force", 20.0)),
        metadata=_metadata(d.get("metadata", {})),
    )


def _metadata(meta: Any) -> dict[str, Any]:
    """A custom chain's metadata: a mapping; its geometry (when given) is checked here."""
    if not isinstance(meta, Mapping):
        raise ConfigError("metadata", f"{meta!r}",
                          "a mapping (belly_length, musculotendon_length, tendon_diameter [m])")
    from .geometry import MuscleGeometry

    try:
        MuscleGeometry.from_metadata(meta)
    except (TypeError, ValueError):
        raise ConfigError("metadata", f"{dict(meta)!r}", "lengths in m as numbers") from None
    return dict(meta)


def load_chain(spec: str | Path) -> Chain:
    """A form name (``M1_I_A1``) or the path of a chain YAML file."""
    text = str(spec)
    if _NAME.match(text):
        return form(text)
    path = Path(text)
    if path.suffix in (".yaml", ".yml") or path.exists():
        if not path.is_file():
            raise ConfigError("chain", f"no file {path}", "a form name or an existing YAML file")
        with path.open() as fh:
            data = yaml.safe_load(fh)
        return chain_from_dict(data, name=(data or {}).get("name", path.stem) if isinstance(data, dict) else None)
    return form(text)


@lru_cache(maxsize=1)
def _forms_data() -> dict[str, Any]:
    with FORMS_FILE.open() as fh:
        data: dict[str, Any] = yaml.safe_load(fh)
    return data


@lru_cache(maxsize=1)
def form_names() -> tuple[str, ...]:
    """The 54 preset names, in model, type, origin letter, insertion digit order."""
    data = _forms_data()
    names = []
    for model in data["models"]:
        for typ in data["types"]:
            for letter in data["origin_letters"]:
                for digit in data["types"][typ]["insertion"]:
                    names.append(f"{model}_{typ}_{letter}{digit}")
    return tuple(names)


@lru_cache(maxsize=None)
def form(name: str) -> Chain:
    """The preset chain ``name`` (one of ``form_names()``)."""
    data = _forms_data()
    match = _NAME.match(name)
    if match is None or name not in form_names():
        raise ConfigError("form", f"unknown form {name!r}",
                          "M{1,2,3}_{I,II}_{A,B,C}{1,2,3}, e.g. M1_I_A1; custom chains from a YAML file")
    model, typ, letter, digit = match.group(1), match.group(2), match.group(3), int(match.group(4))
    lateral = data["lateral_stiffness"]
    masses = tuple(_exact(m, "masses") for m in data["models"][model]["masses"][typ])
    belly = [_exact(k, "belly_stiffness") for k in data["models"][model]["belly_stiffness"]]
    tdata = data["types"][typ]
    k_ins = _exact(lateral[tdata["insertion"][digit]], "lateral_stiffness")
    k_org = _exact(lateral[letter], "lateral_stiffness")
    n = len(masses)
    contractile = tuple(range(1, n - 1)) if tdata["contractile"] == "belly" else tuple(range(0, n - 1))
    return Chain(
        name=name,
        masses_exact=masses,
        stiffness_exact=(k_ins, *belly, k_org),
        damping_exact=_exact(data["damping_factor"], "damping_factor"),
        contractile=contractile,
        weights_exact=_mass_weights(masses, contractile),
        max_internal_force=float(data["max_internal_force"]),
        metadata=dict(data.get("metadata", {})),
    )
