"""The calibration command: ``muscle-ros fit DATA --form FORM --free NAME[,NAME...] --out chain.yaml``."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from ..model import ConfigError, load_chain
from ..model.errors import ModelError

__all__ = ["register", "cmd_fit"]


def _fail(exc: Exception) -> int:
    print(f"muscle-ros: error: {exc}", file=sys.stderr)
    return 2


def _signals(spec: str | None, F: Any) -> tuple[Any, ...]:
    names = [s.strip() for s in (spec or "").split(",") if s.strip()]
    allowed = [s.value for s in F.Signal]
    for n in names:
        if n not in allowed:
            raise F.FitError("--signals", f"unknown signal {n!r}", ", ".join(allowed))
    return tuple(F.Signal(n) for n in names) if names else tuple(F.Signal)


def cmd_fit(ns: argparse.Namespace) -> int:
    from ..analysis import fit as F

    try:
        base = load_chain(ns.form)
        params = F.parse_free(ns.free, base)
        signals = _signals(ns.signals, F)
        data = F.load_data(ns.data, ns.muscle)
    except (F.FitError, ConfigError, ModelError) as exc:
        return _fail(exc)
    try:
        result = F.fit(base, params, data, signals, F.Jacobian(ns.jacobian), name=ns.name or f"{base.name}_fit")
    except F.FitError as exc:
        if ns.design and exc.what == "--free":      # not excited: still say which exertion would excite it
            d = F.design(base, params, F.start_values(params, base), data, F.initial_weights(data, signals),
                         noise_known=False)
            print(f"muscle-ros: error: {exc}\n  design: {d.summary(params)}", file=sys.stderr)
            return 2
        return _fail(exc)
    except (ConfigError, ModelError) as exc:
        return _fail(exc)
    design = None
    if ns.design:
        design = F.design(base, params, [e.value for e in result.estimates], data, result.weights)
    if ns.out:
        F.write_chain(result, data, ns.out)
    if ns.plot:
        F.plot_fit(result, data, ns.plot)
    if ns.json:
        report = F.to_json(result, data, design, ns.out)
        if ns.plot:
            report["plot"] = ns.plot
        print(json.dumps(report, indent=2))
    else:
        print(F.to_text(result, data, design, ns.out))
        if ns.plot:
            print(f"  plot written to {ns.plot}")
    return 0


def register(sub: "argparse._SubParsersAction[argparse.ArgumentParser]") -> None:
    p = sub.add_parser("fit", help="calibrate: fit chain parameters to a bag or CSV, with standard errors",
                       description="Least squares of the exact DES simulator to measured data. DATA: a bag of a "
                                   "muscle node or group node (--muscle), a CSV as `simulate --out` writes it, or a "
                                   "minimal CSV (t, activation, external_force and/or insertion_displacement, "
                                   "drive, reset, and measured p_kurcz / x0 / f_origin; see docs/calibration.md).")
    p.add_argument("data", metavar="DATA", help="bag directory, .mcap file or .csv file")
    p.add_argument("--form", default="M1_I_A1",
                   help="the chain to start from and keep fixed apart from --free: a form name or a chain YAML "
                        "(default M1_I_A1)")
    p.add_argument("--free", required=True,
                   help="comma-separated: max_internal_force, stiffness (one scale on every K_j), stiffness[j], "
                        "damping_factor")
    p.add_argument("--out", help="write the fitted chain YAML here (usable wherever a form name goes)")
    p.add_argument("--muscle", help="the muscle of a group bag")
    p.add_argument("--signals", help="measured signals to fit, comma-separated: p_kurcz, x0, f_origin "
                                     "(default every one the data hold)")
    p.add_argument("--design", action="store_true",
                   help="also say which exertion of config/scenarios would make the parameters identifiable")
    p.add_argument("--plot", help="PNG of data vs fit with residuals")
    p.add_argument("--json", action="store_true", help="the report as JSON")
    p.add_argument("--jacobian", choices=["sensitivity", "fd"], default="sensitivity",
                   help="sensitivity (exact, default) or fd (finite differences)")
    p.add_argument("--name", help="the fitted chain's name (default: the start form's name + _fit)")
    p.set_defaults(func=cmd_fit)
