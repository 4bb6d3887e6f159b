"""Model commands: forms, info, simulate, compare, bench."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from ..model import ConfigError, Scenario, Solver, form_names, load_chain, simulate
from ..model.errors import ModelError

__all__ = ["register", "cmd_forms", "cmd_info", "cmd_simulate", "cmd_compare"]


def _fail(exc: Exception) -> int:
    print(f"muscle-ros: error: {exc}", file=sys.stderr)
    return 2


def cmd_forms(ns: argparse.Namespace) -> int:
    for name in form_names():
        print(name)
    return 0


def info_dict(spec: str) -> dict[str, Any]:
    from ..model.des import des_eigenvalues
    from ..model.ide import ide_eigenvalues
    from ..model.ide_coefficients import ide_coefficients

    chain = load_chain(spec)
    des_ev = des_eigenvalues(chain)
    coef = ide_coefficients(chain)
    ide_ev = ide_eigenvalues(coef)
    re = np.abs(des_ev.real)
    re_ide = np.abs(ide_ev.real)
    return {
        "form": chain.name,
        "n_points": chain.n,
        "masses": list(chain.masses),
        "stiffness": list(chain.stiffness),
        "damping": list(chain.damping),
        "damping_factor": chain.damping_factor,
        "contractile": list(chain.contractile),
        "contractile_weights": list(chain.internal_force_weights()),
        "max_internal_force": chain.max_internal_force,
        "des_eigenvalues": [[float(e.real), float(e.imag)] for e in des_ev],
        "ide_eigenvalues": [[float(e.real), float(e.imag)] for e in ide_ev],
        "stiffness_ratio": float(re.max() / re.min()),            # over the DES eigenvalues
        "ide_stiffness_ratio": float(re_ide.max() / re_ide.min()),  # over the IDE exponents s_i (Table 3)
        **_geometry_info(chain),
        "ide": {"A2": coef.a2, "A1": coef.a1, "A0": coef.a0, "q": coef.q,
                "static_stiffness": coef.static_stiffness,
                "B": [[float(b.real), float(b.imag)] for b in coef.b]},
    }


def _geometry_info(chain: Any) -> dict[str, Any]:
    """F_max's meaning, the isometric insertion force and (presets) the geometry."""
    from ..model.geometry import (deformation, element_rest_lengths, geometry_of, isometric_force,
                                  isometric_state, tendon_elements)

    out: dict[str, Any] = {
        "max_internal_force_meaning": "sum of the internal forces P_j at a = 1, not the force at the insertion",
        "isometric_force": isometric_force(chain, 1.0, 0.0),
    }
    geo = geometry_of(chain) if chain.n >= 3 else None
    if geo is not None:
        x, f = isometric_state(chain, 1.0, 0.0)
        out["geometry"] = {
            "belly_length": geo.belly_length, "musculotendon_length": geo.musculotendon_length,
            "tendon_diameter": geo.tendon_diameter, "tendon_length": geo.tendon_length,
            "tendon_area": geo.tendon_area, "element_rest_lengths": list(element_rest_lengths(chain, geo)),
            "tendon_elements": list(tendon_elements(chain)),
            "isometric_state": deformation(chain, geo, x, f).to_json(),
        }
    return out


def cmd_info(ns: argparse.Namespace) -> int:
    try:
        info = info_dict(ns.form)
    except (ConfigError, ModelError) as exc:
        return _fail(exc)
    if ns.json:
        print(json.dumps(info, indent=2))
        return 0
    print(f"{info['form']}: {info['n_points']} points")
    print(f"  masses [kg]      {info['masses']}")
    print(f"  stiffness [N/m]  {info['stiffness']}")
    print(f"  damping [N s/m]  {info['damping']}")
    print(f"  P_j at a=1 [N]   {[round(p, 6) for p in info['contractile_weights']]}")
    print(f"  DES eigenvalues  {info['des_eigenvalues'][0][0]:.6g} .. {info['des_eigenvalues'][-1][0]:.6g} 1/s"
          f"  (stiffness ratio {info['stiffness_ratio']:.6g})")
    print(f"  IDE exponents    {info['ide_eigenvalues'][0][0]:.6g} .. {info['ide_eigenvalues'][-1][0]:.6g} 1/s"
          f"  (stiffness ratio {info['ide_stiffness_ratio']:.6g}, the study's Table 3 measure)")
    print(f"  F_max = {info['max_internal_force']:g} N is the sum of the internal forces, not the insertion force;"
          f" isometric insertion force at x_0 = 0, a = 1: P_kurcz = {info['isometric_force']:.4g} N")
    geo = info.get("geometry")
    if geo:
        iso = geo["isometric_state"]
        print(f"  geometry [m]     belly {geo['belly_length']:g}, musculotendon {geo['musculotendon_length']:g},"
              f" tendon diameter {geo['tendon_diameter']:g}; element rest lengths "
              f"{[round(v, 6) for v in geo['element_rest_lengths']]}")
        stress = ", ".join(f"element {k}: {v / 1e6:.3g} MPa" for k, v in iso["tendon_stress"].items())
        print(f"  isometric state  element strain {[round(v, 5) for v in iso['element_strain']]},"
              f" belly strain {iso['belly_strain']:.4g}; tendon stress {stress}")
    ide = info["ide"]
    print(f"  IDE A2={ide['A2']:.6g} A1={ide['A1']:.6g} A0={ide['A0']:.6g}  "
          f"static stiffness {ide['static_stiffness']:.6g} N/m")
    return 0


def _per_form(path: str, name: str, several: bool) -> str:
    """``path`` itself for one form; ``stem_<form>.suffix`` beside it for several."""
    if not several:
        return path
    p = Path(path)
    return str(p.with_name(f"{p.stem}_{Path(name).stem}{p.suffix}"))


def _dynamics_args(ns: argparse.Namespace) -> dict[str, Any]:
    """simulate's activation_dynamics / emg keywords from --first-order and --emg (none: {})."""
    if not ns.first_order and not ns.emg:
        return {}
    from ..signals import ActivationKind, ActivationParams
    from ..signals.emg import EmgFilter
    from ..signals.offline import EmgProfile

    out: dict[str, Any] = {"activation_dynamics": ActivationParams(ActivationKind.FIRST_ORDER)}
    if ns.emg:
        try:
            raw = np.load(ns.emg) if ns.emg.endswith(".npy") else np.loadtxt(ns.emg, delimiter=",", ndmin=1)
        except (OSError, ValueError) as exc:
            raise ConfigError("--emg", f"{ns.emg}: {exc}", "a .npy or one-column .csv of raw EMG samples") from None
        try:
            design = EmgFilter(ns.emg_rate)
        except ValueError as exc:
            raise ConfigError("--emg-rate", f"{ns.emg_rate}", str(exc)) from None
        out["emg"] = EmgProfile(np.ravel(raw).astype(float), design, ns.emg_max, ns.emg_delay)
    return out


def cmd_simulate(ns: argparse.Namespace) -> int:
    from ..model import simulate_many

    specs = ns.forms or ["M1_I_A1"]
    several = len(specs) > 1
    try:
        chains = [load_chain(spec) for spec in specs]
        scenario = Scenario.load(ns.scenario)
        solver = Solver.parse(ns.solver)
        t0 = time.perf_counter()
        dyn = _dynamics_args(ns)
        if dyn and several:
            raise ConfigError("--first-order", "several forms", "one form with activation dynamics")
        # one form: its own Stepper; several: one batch (bitwise the same results)
        results = ([simulate(chains[0], scenario, solver, ns.rate, **dyn)] if not several
                   else simulate_many(chains, scenario, [solver] * len(chains), ns.rate))
        seconds = time.perf_counter() - t0
        if ns.out:
            for spec, result in zip(specs, results, strict=False):
                result.save(_per_form(ns.out, spec, several))
    except (ConfigError, ModelError) as exc:
        return _fail(exc)
    if several:
        print(f"{len(results)} forms, {solver.value.upper()}, scenario {scenario.name}, {ns.rate:g} Hz, one batch: "
              f"{len(results[0].t) - 1} steps in {seconds:.3f} s")
    for spec, chain, result in zip(specs, chains, results, strict=False):
        if not several:
            print(f"{chain.name}, {result.solver.value.upper()}, scenario {scenario.name}, {ns.rate:g} Hz: "
                  f"{len(result.t) - 1} steps in {seconds:.3f} s")
        else:
            print(f"{chain.name}:")
        print(f"  {'phase':<12} {'drive':<13} {'static value':>22}")
        for pv in result.phase_values():
            unit = "m" if pv.quantity == "x0" else "N"
            print(f"  {pv.phase:<12} {pv.drive.value:<13} {pv.quantity:>8} = {pv.value: .10g} {unit}")
        if ns.out:
            print(f"  samples written to {_per_form(ns.out, spec, several)}")
        if ns.plot:
            from ..plots import plot_simulation

            plot_simulation([result], _per_form(ns.plot, spec, several))
            print(f"  plot written to {_per_form(ns.plot, spec, several)}")
    return 0


def _is_recording(arg: str) -> bool:
    p = Path(arg)
    return p.is_dir() or p.suffix == ".mcap"


def _missing_target(arg: str) -> ConfigError | None:
    """The error for a compare target that is neither an existing bag/file nor a form name."""
    if Path(arg).exists():
        return None
    try:
        load_chain(arg)
        return None
    except ConfigError:
        return ConfigError("target", f"no bag and no form named {arg!r} exists",
                           "a recording (bag directory or .mcap file), a form name such as M1_I_A1 "
                           "(`muscle-ros forms`), a chain YAML file, or 'all'")


def cmd_compare(ns: argparse.Namespace) -> int:
    targets = ns.targets or ["all"]
    if len(targets) == 1 and _is_recording(targets[0]):
        return _compare_bag(targets[0], ns)
    from ..model.compare import compare_forms

    names = list(form_names()) if targets == ["all"] else targets
    for name in names:
        missing = _missing_target(name)
        if missing is not None:
            return _fail(missing)
    try:
        scenario = Scenario.load(ns.scenario)
        for name in names:
            load_chain(name)
        t0 = time.perf_counter()
        comparisons = compare_forms(names, scenario, ns.rate)
        seconds = time.perf_counter() - t0
    except (ConfigError, ModelError) as exc:
        return _fail(exc)
    if ns.json:
        print(json.dumps({"scenario": scenario.name, "rate_hz": ns.rate, "seconds": seconds,
                          "forms": [c.to_json() for c in comparisons]}, indent=2))
    else:
        phases = list(comparisons[0].phases)
        print(f"DES vs IDE, scenario {scenario.name}, {ns.rate:g} Hz, {len(names)} forms in {seconds:.1f} s")
        print("static error (DES-IDE)/DES [%] at each phase end; dynamic = max|IDE-DES|/max|DES| over the run")
        print(f"{'form':<10}" + "".join(f"{p:>13}" for p in phases) + f"{'dynamic':>11}")
        for c in comparisons:
            print(f"{c.form:<10}" + "".join(f"{c.phases[p]['error_percent']:>13.2e}" for p in phases)
                  + f"{c.max_rel_dynamic_error:>11.2e}")
        worst_s = max(c.max_static_error_percent for c in comparisons)
        worst_d = max(c.max_rel_dynamic_error for c in comparisons)
        print(f"worst static error {worst_s:.3e} %, worst dynamic error {worst_d:.3e}")
    if ns.plot:
        from ..plots import plot_static_errors

        plot_static_errors(comparisons, ns.plot)
        print(f"plot written to {ns.plot}", file=sys.stderr if ns.json else sys.stdout)
    return 0


def _compare_bag(path: str, ns: argparse.Namespace) -> int:
    from ..resim import compare_bag
    from ..resim.plots import plot_comparison

    try:
        result = compare_bag(path)
    except (ConfigError, ModelError, OSError, ValueError) as exc:
        return _fail(exc)
    summary = result.to_json()
    print(json.dumps(summary, indent=2, default=str) if ns.json else _text(summary))
    if ns.plot:
        plot_comparison(result, ns.plot)
        print(f"plot written to {ns.plot}", file=sys.stderr if ns.json else sys.stdout)
    return 0


def _text(summary: dict[str, Any]) -> str:
    if summary.get("kind") == "group":
        return _group_text(summary)
    return "\n".join(f"{k}: {v}" for k, v in summary.items() if not isinstance(v, (list, dict))) or str(summary)


def _group_text(summary: dict[str, Any]) -> str:
    """One line per muscle: max relative difference over x_0, v_0, P_kurcz, F_origin and the surface points."""
    lines = [f"{k}: {summary[k]}" for k in ("bag", "node", "muscles", "rate_hz", "steps", "duration_s",
                                            "max_rel_recorded_vs_resim", "max_rel_des_vs_ide")]
    lines.append("max rel. difference over x0, v0, p_kurcz, f_origin, x, v, element_force:")
    lines.append(f"  {'muscle':<14} {'form':<10} {'solver':<6} {'drive':<13} {'ticks':>6} {'resets':>6}"
                 f" {'recorded-resim':>15} {'DES-IDE':>10} {'static %':>10}")

    def worst(block: dict[str, Any]) -> float:
        vals = [float(v["max_rel"]) for v in block.values()]
        return max((v for v in vals if v == v), default=float("nan"))

    for mu in summary["per_muscle"]:
        lines.append(f"  {mu['name']:<14} {mu['form']:<10} {mu['solver']:<6} {mu['drive']:<13}"
                     f" {mu['recorded_outputs']['p_kurcz']:>6} {mu['resets']:>6}"
                     f" {worst(mu['recorded_vs_resim']):>15.2e} {worst(mu['des_vs_ide']):>10.2e}"
                     f" {float(mu['max_static_rel_error_percent']):>10.2e}")
    return "\n".join(lines)


def register(sub: "argparse._SubParsersAction[argparse.ArgumentParser]") -> None:
    p = sub.add_parser("forms", help="list the 54 named forms")
    p.set_defaults(func=cmd_forms)

    p = sub.add_parser("info", help="parameters, eigenvalues and IDE coefficients of a form")
    p.add_argument("form", help="form name (e.g. M1_I_A1) or chain YAML file")
    p.add_argument("--json", action="store_true", help="one JSON object")
    p.set_defaults(func=cmd_info)

    p = sub.add_parser("simulate", help="run forms through a scenario with one solver (several: one batch)")
    p.add_argument("forms", nargs="*", metavar="FORM",
                   help="form names or chain YAMLs (default M1_I_A1); several run as one batch, "
                        "--out/--plot then get _<form> before the suffix")
    p.add_argument("--solver", default="des", choices=[s.value for s in Solver])
    p.add_argument("--scenario", default="complex", help="name in config/scenarios/ or YAML path (default complex)")
    p.add_argument("--rate", type=float, default=1000.0, help="step rate [Hz] (default 1000)")
    p.add_argument("--out", help="write samples to FILE.csv or FILE.npz")
    p.add_argument("--plot", help="write a PNG plot")
    p.add_argument("--first-order", action="store_true",
                   help="first-order activation dynamics (10 ms / 40 ms): the scenario's activation is the excitation")
    p.add_argument("--emg", metavar="FILE", help="raw EMG (.npy or one-column .csv) -> envelope -> excitation "
                                                "(implies --first-order; the scenario gives drive and load)")
    p.add_argument("--emg-rate", type=float, default=1000.0, help="EMG sample rate [Hz] (default 1000)")
    p.add_argument("--emg-max", type=float, default=1.0, help="envelope normalisation (default 1)")
    p.add_argument("--emg-delay", type=float, default=0.02, help="electromechanical delay [s] (default 0.02)")
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("compare", help="DES vs IDE for forms (default all), or for a recording (bag path)")
    p.add_argument("targets", nargs="*", metavar="FORM|all|BAG")
    p.add_argument("--scenario", default="complex")
    p.add_argument("--rate", type=float, default=1000.0)
    p.add_argument("--json", action="store_true")
    p.add_argument("--plot", help="write a PNG plot")
    p.set_defaults(func=cmd_compare)
