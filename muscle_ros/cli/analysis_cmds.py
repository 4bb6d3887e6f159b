"""The reproduction command: the study's tables and figures against our model."""

from __future__ import annotations

import argparse
import sys
import time

from ..model import ConfigError, form_names
from ..model.errors import ModelError

__all__ = ["register", "cmd_reproduce"]


def cmd_reproduce(ns: argparse.Namespace) -> int:
    from ..analysis import reproduce

    names = None
    if ns.forms:
        names = [n.strip() for n in ns.forms.split(",") if n.strip()]
        unknown = [n for n in names if n not in form_names()]
        if unknown:
            print(f"muscle-ros: error: --forms: unknown form {unknown[0]!r} (allowed: the 54 preset names, "
                  "see `muscle-ros forms`)", file=sys.stderr)
            return 2
    t0 = time.perf_counter()
    try:
        result = reproduce(ns.out, names, ns.rate)
    except (ConfigError, ModelError, OSError) as exc:
        print(f"muscle-ros: error: {exc}", file=sys.stderr)
        return 2
    s = result.summary
    print(f"report written to {result.report} ({len(result.figures)} figures, {time.perf_counter() - t0:.0f} s)")
    t4, t3, se = s["table_4"], s["table_3"], s["static_errors"]
    print(f"  Table 4: fast eigenvalues within {t4['des_fast_rel_error_max']:.1e} (Table 1 masses), "
          f"{t4['des_fast_rel_error_max_geometry']:.1e} (tendon masses from the geometry)")
    print(f"  Table 3: in range over DES eigenvalues {t3['des_in_range']}/{t3['forms']}, "
          f"over IDE exponents {t3['ide_in_range']}/{t3['forms']}")
    print("  static DES-IDE error, worst converging form [%]: " +
          ", ".join(f"{k} {v:.1e}" for k, v in se["worst_percent"].items()))
    return 0


def register(sub: "argparse._SubParsersAction[argparse.ArgumentParser]") -> None:
    p = sub.add_parser("reproduce", help="the study's tables and figures against our model (Markdown + PNGs)")
    p.add_argument("--out", default="docs",
                   help="output directory: reproduction.md and reproduction/*.png (default docs)")
    p.add_argument("--forms", help="comma-separated subset of forms for Table 3 and Figs 9-12 (default all 54)")
    p.add_argument("--rate", type=float, default=1000.0, help="step rate [Hz] (default 1000)")
    p.set_defaults(func=cmd_reproduce)
