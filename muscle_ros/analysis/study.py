"""The study's numbers and claims, as transcribed into config/study/ (read, never hard-coded)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import yaml
from numpy.typing import NDArray

from .. import CONFIG_DIR
from ..model.errors import ConfigError
from ..model.geometry import MuscleGeometry

__all__ = ["StudyData", "ModelOutcome", "load_study", "STUDY_FILE"]

STUDY_FILE = CONFIG_DIR / "study" / "wojnicz_wittbrodt_2012.yaml"


@dataclass(frozen=True)
class ModelOutcome:
    """What Section 3 says about the IDE of one model type (Figures 9-12)."""

    model: str                             # e.g. "M1_I"
    figure: int | None
    large: tuple[str, ...]                 # modifications with "a large error"
    divergent: tuple[str, ...]
    mismatch: tuple[str, ...]              # convergent but not coinciding with the DES
    error_percent: float | None            # a stated error for every modification (M2: 1e-9 %)

    def outcome(self, modification: str) -> str:
        for label, mods in (("divergent", self.divergent), ("mismatch", self.mismatch), ("large", self.large)):
            if modification in mods:
                return label
        if self.error_percent is not None:
            return f"{self.error_percent:g} %"
        return "not singled out"


@dataclass(frozen=True)
class StudyData:
    citation: str
    geometry: MuscleGeometry
    tendon_density: float
    table_3: Mapping[str, tuple[float, float]]     # origin letter -> [low, high]
    table_4_form: str
    table_4_des: NDArray[np.complex128]
    table_4_ide: NDArray[np.complex128]
    outcomes: Mapping[str, ModelOutcome]
    isometric_enhancement: tuple[str, ...]
    isometric_drop: tuple[str, ...]
    figures: Mapping[str, Mapping[int, Any]]

    def table_3_range(self, form_name: str) -> tuple[float, float]:
        return self.table_3[form_name.split("_")[-1][0]]


def _cx(rows: Any) -> NDArray[np.complex128]:
    return np.asarray([complex(float(r), float(i)) for r, i in rows], dtype=np.complex128)


def _outcome(model: str, d: Mapping[str, Any]) -> ModelOutcome:
    return ModelOutcome(model=model, figure=d.get("figure"), large=tuple(d.get("large", ())),
                        divergent=tuple(d.get("divergent", ())), mismatch=tuple(d.get("mismatch", ())),
                        error_percent=d.get("error_percent"))


@lru_cache(maxsize=4)
def load_study(path: Path = STUDY_FILE) -> StudyData:
    try:
        with Path(path).open() as fh:
            d = yaml.safe_load(fh)
    except OSError as exc:
        raise ConfigError("study", f"cannot read {path}: {exc.strerror}", "config/study/*.yaml") from None
    try:
        geo = d["geometry"]
        t4 = d["table_4"]
        s3 = d["section_3_isometric_start"]
        return StudyData(
            citation=str(d["citation"]),
            geometry=MuscleGeometry(float(geo["belly_length"]), float(geo["musculotendon_length"]),
                                    float(geo["tendon_diameter"])),
            tendon_density=float(d["tendon_density"]),
            table_3={k: (float(v[0]), float(v[1])) for k, v in d["table_3"].items()},
            table_4_form=str(t4["form"]), table_4_des=_cx(t4["des"]), table_4_ide=_cx(t4["ide"]),
            outcomes={m: _outcome(m, v) for m, v in d["figures_9_12"].items()},
            isometric_enhancement=tuple(s3["enhancement"]), isometric_drop=tuple(s3["drop"]),
            figures={k: {int(n): v for n, v in figs.items()} for k, figs in d["figures"].items()},
        )
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise ConfigError("study", f"{path}: malformed ({exc!r})", "the layout of config/study/*.yaml") from None
