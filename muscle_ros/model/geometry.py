"""Geometry of a muscle form and the deformation of a state: lengths, strains, tendon stress.

The study gives three lengths (README.md "The model", config/forms.yaml ``metadata``): belly length
L_b = 0.211986 m, musculotendon length L_mt = 0.328 m, tendon diameter d = 4 mm.
It does not say how they split over the elements, so this module makes the split
explicit and simple: the tendon length L_t = L_mt - L_b is shared equally by the
first and the last element (insertion and origin ends), the belly length equally by
the inner elements 1..n-2.  The geometry does not depend on the stiffness type or
modification (in type II the first element is "insertion tendon in series with the
upper belly part" in stiffness; its rest length stays L_t/2).

Tendons are the passive (non-contractile) end elements; their stress is the tensile
force over the cross-section π d²/4.  Signs follow the model: displacements x_j > 0
towards the origin, so element j lengthens by x_{j+1} - x_j (x_n = 0), and an element
force (docs/contract.md, ``effort``) < 0 is tension.

Also the isometric insertion force of a chain: F_max is the SUM OF THE INTERNAL FORCES
P_j, not the force at the insertion.  With x_0 held, the statics of the series chain
give  P_kurcz = (x_0 - Σ_j P_j/K_j) / Σ_j 1/K_j  (M1_I_A1, x_0 = 0, a = 1: -9.73 N).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Mapping

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import ConfigError

if TYPE_CHECKING:                      # chain.py checks a chain's geometry with this module
    from .chain import Chain

__all__ = ["MuscleGeometry", "Deformation", "geometry_of", "element_rest_lengths", "tendon_elements",
           "deformation", "isometric_force", "isometric_state"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class MuscleGeometry:
    belly_length: float            # L_b [m]
    musculotendon_length: float    # L_mt [m]
    tendon_diameter: float         # d [m]

    def __post_init__(self) -> None:
        for name in ("belly_length", "musculotendon_length", "tendon_diameter"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"metadata.{name}", f"{value!r}", "a length > 0 m")
        if self.belly_length >= self.musculotendon_length:
            raise ConfigError("metadata.belly_length", f"{self.belly_length} m >= musculotendon length "
                              f"{self.musculotendon_length} m", "a belly shorter than the musculotendon unit")

    @property
    def tendon_length(self) -> float:
        """L_t = L_mt - L_b [m], both tendon ends together."""
        return self.musculotendon_length - self.belly_length

    @property
    def tendon_area(self) -> float:
        """π d²/4 [m²]."""
        return math.pi * self.tendon_diameter ** 2 / 4.0

    @classmethod
    def from_metadata(cls, meta: Mapping[str, Any]) -> "MuscleGeometry | None":
        keys = ("belly_length", "musculotendon_length", "tendon_diameter")
        if not all(k in meta for k in keys):
            return None
        return cls(*(float(meta[k]) for k in keys))


def geometry_of(chain: Chain) -> MuscleGeometry | None:
    """The geometry in the chain's metadata (the presets carry the study's), else None."""
    return MuscleGeometry.from_metadata(chain.metadata)


def element_rest_lengths(chain: Chain, geometry: MuscleGeometry) -> tuple[float, ...]:
    """Rest length [m] of each element 0..n-1 (see the module docstring for the split)."""
    n = chain.n
    if n < 3:
        raise ConfigError("masses", f"{n} points", "at least 3 points to place two tendon ends and a belly")
    end = geometry.tendon_length / 2.0
    inner = geometry.belly_length / (n - 2)
    return (end, *([inner] * (n - 2)), end)


def tendon_elements(chain: Chain) -> tuple[int, ...]:
    """The passive end elements (0 and/or n-1 when not contractile)."""
    return tuple(j for j in (0, chain.n - 1) if j not in chain.contractile)


@dataclass(frozen=True)
class Deformation:
    """Lengths and strains of one state.  Strain > 0 = lengthening."""

    element_length: tuple[float, ...]      # [m]
    element_strain: tuple[float, ...]      # (l - l_rest)/l_rest
    muscle_length: float                   # insertion to origin [m] = L_mt - x_0
    muscle_strain: float                   # -x_0 / L_mt
    belly_length: float                    # [m], elements 1..n-2
    belly_strain: float
    tendon_stress: Mapping[int, float]     # element -> tensile stress [Pa] (force < 0 is tension)

    def to_json(self) -> dict[str, Any]:
        return {"element_length": list(self.element_length), "element_strain": list(self.element_strain),
                "muscle_length": self.muscle_length, "muscle_strain": self.muscle_strain,
                "belly_length": self.belly_length, "belly_strain": self.belly_strain,
                "tendon_stress": {str(k): v for k, v in self.tendon_stress.items()}}


def deformation(chain: Chain, geometry: MuscleGeometry, x: ArrayLike, element_force: ArrayLike) -> Deformation:
    """Deformation of the state with displacements ``x`` (n,) [m] and element forces (n,) [N]."""
    xs = np.asarray(x, dtype=float)
    fs = np.asarray(element_force, dtype=float)
    n = chain.n
    if xs.shape != (n,) or fs.shape != (n,):
        raise ConfigError("state", f"x {xs.shape}, element_force {fs.shape}", f"two arrays of {n} values")
    rest = np.asarray(element_rest_lengths(chain, geometry))
    lengthening = np.append(xs[1:], 0.0) - xs          # x_{j+1} - x_j, x_n = 0
    length = rest + lengthening
    belly_rest = float(rest[1:-1].sum())
    belly = float(length[1:-1].sum())
    stress = {j: float(-fs[j] / geometry.tendon_area) for j in tendon_elements(chain)}
    return Deformation(
        element_length=tuple(float(v) for v in length),
        element_strain=tuple(float(v) for v in lengthening / rest),
        muscle_length=float(rest.sum() - xs[0]), muscle_strain=float(-xs[0] / rest.sum()),
        belly_length=belly, belly_strain=(belly - belly_rest) / belly_rest, tendon_stress=stress)


def isometric_force(chain: Chain, activation: float = 1.0, x0: float = 0.0) -> float:
    """Static P_kurcz [N] with x_0 held at ``x0`` and activation a (exact series-chain statics).

    P_kurcz < 0 means tension: the insertion must be pulled away from the origin
    (as a load P_zew = -P_kurcz would) to stay at x0 against the muscle.
    """
    k = np.asarray(chain.stiffness)
    p = activation * np.asarray(chain.internal_force_weights())
    return float((x0 - np.sum(p / k)) / np.sum(1.0 / k))


def isometric_state(chain: Chain, activation: float = 1.0, x0: float = 0.0) -> tuple[Array, Array]:
    """The static state with x_0 held: (displacements x (n,), element forces (n,)).

    Every element force equals P_kurcz; element j's spring carries T_j = P_kurcz + P_j,
    and x_j = Σ_{k>=j} T_k / K_k (x_n = 0).
    """
    k = np.asarray(chain.stiffness)
    p_kurcz = isometric_force(chain, activation, x0)
    t = p_kurcz + activation * np.asarray(chain.internal_force_weights())
    x = np.cumsum((t / k)[::-1])[::-1]
    return x, np.full(chain.n, p_kurcz)
