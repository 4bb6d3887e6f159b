"""``muscle-ros reproduce``: the study, table by table and figure by figure, against our model.

Everything in the report is computed here from config/ (the forms and the study's
transcribed numbers in config/study/); nothing is typed in by hand.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence


from ..model.chain import form, form_names
from ..model.scenario import Scenario
from ..model.simulate import SimulationResult, simulate
from ..model.types import Solver
from . import plots
from .eigen import RatioRow, Table4, table_3, table_4
from .precision import (ClusterError, FormErrors, Variant, all_form_errors, cluster_root_error,
                        ROUNDING_PERCENT, ide_variant_stepper, stable_percent, stable_percent_text,
                        static_cancellation_percent)
from .study import StudyData, load_study
from .transition import TIMES, Transition, isometric_start

__all__ = ["Reproduction", "reproduce", "FIGURE_DIR_NAME", "SUMMARY_DIGITS", "stable_summary"]

FIGURE_DIR_NAME = "reproduction"
_A1 = ("M1_I_A1", "M2_I_A1", "M3_I_A1", "M1_II_A1", "M2_II_A1", "M3_II_A1")


@dataclass(frozen=True)
class Reproduction:
    report: Path
    figures: tuple[Path, ...]
    summary: dict[str, Any] = field(default_factory=dict)


def _c(z: complex) -> str:
    if abs(z.imag) < 1e-12:
        return f"{z.real:.3f}"
    return f"{z.real:.3f} {'+' if z.imag >= 0 else '−'} {abs(z.imag):.{3 if abs(z.imag) >= 1e-3 else 4}f}i"


def _e(v: float) -> str:
    return f"{v:.1e}"


def _runs(names: Sequence[str], scenario: str, rate_hz: float) -> list[tuple[str, SimulationResult, SimulationResult]]:
    sc = Scenario.load(scenario)
    out = []
    for name in names:
        chain = form(name)
        des = simulate(chain, sc, Solver.DES, rate_hz)
        ide = simulate(chain, sc, Solver.IDE, rate_hz, stepper=ide_variant_stepper(chain, Variant.OURS, rate_hz))
        out.append((name, des, ide))
    return out


def _table4_md(t4: Table4) -> list[str]:
    lines = ["| | study [1/s] | ours, Table 1 masses | rel. error | ours, tendon masses from geometry | rel. error "
             "| float64 roots of the exact polynomial (Table 1 masses) |",
             "|---|---|---|---|---|---|---|"]
    for label, col, f64 in (("DES", t4.des, t4.des_float64_roots), ("IDE", t4.ide, t4.ide_float64_roots)):
        for i, (s, o, g, r) in enumerate(zip(col.study, col.ours, col.ours_geometry, f64, strict=True)):
            lines.append(f"| {label} {i + 1} | {_c(s)} | {_c(o)} | {_e(col.rel_error[i])} | {_c(g)} | "
                         f"{_e(col.rel_error_geometry[i])} | {_c(r)} |")
    return lines


def _modes_md(t4: Table4) -> list[str]:
    lines = ["| | ω² [1/s²] | s_fast [1/s] | s_slow = ω²/s_fast [1/s] |", "|---|---|---|---|"]
    for label, modes in (("DES mode", t4.des_modes), ("IDE (x_0 clamped) mode", t4.ide_modes)):
        for i, (w2, f, s) in enumerate(zip(modes.omega2, modes.fast, modes.slow, strict=True)):
            lines.append(f"| {label} {i + 1} | {w2:.6g} | {f:.3f} | {s:.6f} |")
    return lines


def _summary_errors(errors: Sequence[FormErrors]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for model in ("M1_I", "M1_II", "M2_I", "M2_II", "M3_I", "M3_II"):
        fes = [fe for fe in errors if fe.form.startswith(model + "_")]
        if not fes:
            continue
        row: dict[str, Any] = {"forms": len(fes)}
        for v in Variant:
            vrs = [fe.variants[v] for fe in fes]
            conv = [vr.max_error_percent for vr in vrs if not vr.diverges]
            row[v.value] = {"diverging": [fe.form for fe, vr in zip(fes, vrs, strict=True) if vr.diverges],
                            "max_error_percent_converging": max(conv) if conv else None,
                            "min_error_percent_converging": min(conv) if conv else None}
        out[model] = row
    return out


def _errors_md(errors: Sequence[FormErrors], study: StudyData) -> list[str]:
    lines = ["| form | study (Section 3, Figs 9–12) | ours: 50-digit, by parts | 50-digit, as written | "
             "float64 roots/residues, as written | K_s exact [N/m] | K_s float64 [N/m] |",
             "|---|---|---|---|---|---|---|"]
    for fe in errors:
        model = "_".join(fe.form.split("_")[:2])
        outcome = study.outcomes[model].outcome(fe.form.split("_")[2]) if model in study.outcomes else ""
        o, nv, d = (fe.variants[v] for v in Variant)
        cells = [stable_percent_text(r.max_error_percent, r.variant, r.diverges, fe.form) for r in (o, nv, d)]
        lines.append(f"| {fe.form} | {outcome} | {' | '.join(cells)} | "
                     f"{fe.static_stiffness:.6g} | {d.static_stiffness:.6g} |")
    return lines


def _transition_md(trs: Sequence[Transition], study: StudyData) -> list[str]:
    head = " | ".join(f"+{t * 1e3:g} ms" for t in TIMES)
    lines = [f"| form | IDE | study | before the stop | 0+ | {head} | end of hold | |P| change at 1 ms / at the end |",
             "|---|---|---|---|---|" + "---|" * len(TIMES) + "---|---|"]
    for tr in trs:
        claimed = "enhancement" if tr.form in study.isometric_enhancement else \
            "drop" if tr.form in study.isometric_drop else ""
        v = tr.values
        zero = f"{v.at_0plus:.3f}" if v.at_0plus is not None else "—"
        lines.append(f"| {tr.form} | {tr.solver} | {claimed} | {v.before:.4f} | {zero} | "
                     + " | ".join(f"{a:.4f}" for a in v.after)
                     + f" | {v.end:.4f} | {tr.change(v.after[1])} / {tr.change(v.end)} |")
    return lines


def reproduce(out_dir: str | Path, names: Sequence[str] | None = None, rate_hz: float = 1000.0) -> Reproduction:
    """Compute every comparison, write ``out_dir``/reproduction.md and its figures."""
    out = Path(out_dir)
    figdir = out / FIGURE_DIR_NAME
    figdir.mkdir(parents=True, exist_ok=True)
    study = load_study()
    names = tuple(names or form_names())
    figs: list[Path] = []

    t4 = table_4(study)
    figs.append(plots.plot_table4(t4, figdir / "table4_eigenvalues.png"))
    rows: list[RatioRow] = table_3(study, names)
    figs.append(plots.plot_table3(rows, figdir / "table3_stiffness_ratio.png"))
    scenario = Scenario.load("complex")
    errors = all_form_errors(names, scenario, rate_hz)
    figs.append(plots.plot_static_errors(errors, study, figdir / "fig09_12_static_errors.png"))
    clusters = {m: cluster_root_error(form(m)) for m in ("M1_I_A1", "M1_II_A1", "M2_I_A1", "M2_II_A1",
                                                           "M3_I_A1", "M3_II_A1")}
    cancel = {n: static_cancellation_percent(form(n)) for n in names}
    disp = _runs(("M1_I_A1", "M2_I_A1", "M3_I_A1"), "complex", rate_hz)
    figs.append(plots.plot_runs([(f"Fig. {k}: {n}, displacements, complex exertion (DES solid, IDE dashed)", d, i)
                                 for k, (n, d, i) in zip((6, 7, 8), disp, strict=True)],
                                figdir / "fig06_08_displacements.png", "x"))
    desi = _runs(("M1_I_A1", "M1_II_A1", "M3_I_C3", "M3_II_C3"), "complex", rate_hz)
    figs.append(plots.plot_runs([(f"Figs {a}–{a + 1}: {n}, DES (solid) and IDE (dashed)", d, i)
                                 for a, (n, d, i) in zip((13, 15, 17, 19), desi, strict=True)],
                                figdir / "fig13_20_des_ide.png", "x"))
    iso = _runs(_A1, "isokinetic_isometric", rate_hz)
    figs.append(plots.plot_runs([(f"Fig. {21 + k}: {n}, isokinetic–isometric", d, i)
                                 for k, (n, d, i) in enumerate(iso)], figdir / "fig21_26_isokinetic_isometric.png",
                                "force", ncols=2))
    step = _runs(_A1, "step", rate_hz)
    figs.append(plots.plot_runs([(f"Fig. {27 + k}: {n}, step exertion", d, i)
                                 for k, (n, d, i) in enumerate(step)], figdir / "fig27_32_step.png", "force", ncols=2))
    trs = [isometric_start(n, "des", rate_hz) for n in _A1]
    trs_double = [isometric_start(n, Variant.DOUBLE.value, rate_hz) for n in _A1]
    figs.append(plots.plot_transitions(trs, figdir / "section3_isometric_start.png"))

    summary = _summary(t4, rows, errors, cancel, clusters, trs, trs_double, study)
    md = _markdown(t4, rows, errors, cancel, clusters, trs, trs_double, study, summary, names, rate_hz, iso, step)
    report = out / "reproduction.md"
    report.write_text(md)
    (figdir / "summary.json").write_text(json.dumps(stable_summary(summary), indent=2))
    return Reproduction(report, tuple(figs), summary)


SUMMARY_DIGITS = 6      # significant digits of summary.json's numbers (the last ones depend on the BLAS kernel)


def stable_summary(summary: dict[str, Any]) -> dict[str, Any]:
    """The summary as docs/reproduction/summary.json holds it: static errors as the report gives them
    (precision.stable_percent: the bound for a rounding-level value, else one significant digit), every
    other number to SUMMARY_DIGITS significant digits, so the file's bytes do not depend on the BLAS kernel."""
    def digits(x: Any) -> Any:
        if isinstance(x, bool) or not isinstance(x, float):
            return [digits(v) for v in x] if isinstance(x, list) else (
                {k: digits(v) for k, v in x.items()} if isinstance(x, dict) else x)
        return float(f"{x:.{SUMMARY_DIGITS}g}")

    out = digits(summary)
    errors = out["static_errors"]
    raw = summary["static_errors"]
    for v in Variant:
        errors["worst_percent"][v.value] = stable_percent(raw["worst_percent"][v.value], v)
        for model, row in raw["by_model"].items():
            for key in ("max_error_percent_converging", "min_error_percent_converging"):
                if row[v.value][key] is not None:
                    errors["by_model"][model][v.value][key] = stable_percent(row[v.value][key], v, model)
    out["note"] = (f"static errors of ours / as written below {ROUNDING_PERCENT[Variant.OURS]:g} / "
                   f"{ROUNDING_PERCENT[Variant.NAIVE]:g} % (M1 1e-06, M2 1e-07) are given as that bound (float64 "
                   "rounding), the "
                   f"others to one significant digit; all other numbers to {SUMMARY_DIGITS} significant digits")
    return out


def _summary(t4: Table4, rows: Sequence[RatioRow], errors: Sequence[FormErrors], cancel: dict[str, float],
             clusters: dict[str, ClusterError], trs: Sequence[Transition],
             trs_double: Sequence[Transition], study: StudyData) -> dict[str, Any]:
    def worst(v: Variant) -> float:
        vals = [fe.variants[v].max_error_percent for fe in errors if not fe.variants[v].diverges]
        return max(vals) if vals else float("nan")

    return {
        "table_4": {
            "des_fast_rel_error_max": float(t4.des.rel_error[t4.des.fast].max()),
            "des_fast_rel_error_max_geometry": float(t4.des.rel_error_geometry[t4.des.fast].max()),
            "ide_fast_rel_error_max": float(t4.ide.rel_error[t4.ide.fast].max()),
            "ide_fast_rel_error_max_geometry": float(t4.ide.rel_error_geometry[t4.ide.fast].max()),
            "tendon_half_mass": t4.tendon_half_mass,
            "min_omega2_des": min(t4.des_modes.omega2), "min_omega2_ide": min(t4.ide_modes.omega2),
        },
        "table_3": {"forms": len(rows), "des_in_range": sum(r.des_in_range for r in rows),
                    "ide_in_range": sum(r.ide_in_range for r in rows),
                    "des_out_of_range": [r.form for r in rows if not r.des_in_range]},
        "static_errors": {"worst_percent": {v.value: worst(v) for v in Variant},
                          "static_cancellation_percent_max": max(cancel.values()),
                          "by_model": _summary_errors(errors)},
        "slow_cluster": {k: {"roots": c.roots, "spread": c.spread, "float64_root_error": c.root_error,
                             "max_b": c.max_b, "max_b_float64": c.max_b_float64} for k, c in clusters.items()},
        "isometric_start": {tr.form: {"before": tr.values.before, "at_0plus": tr.values.at_0plus,
                                      "after": list(tr.values.after), "end": tr.values.end,
                                      "change_end": tr.change(tr.values.end),
                                      "double_change_end": td.change(td.values.end)}
                            for tr, td in zip(trs, trs_double, strict=True)},
        "study_isometric_start": {"enhancement": list(study.isometric_enhancement), "drop": list(study.isometric_drop)},
    }


def _markdown(t4: Table4, rows: Sequence[RatioRow], errors: Sequence[FormErrors], cancel: dict[str, float],
              clusters: dict[str, ClusterError], trs: Sequence[Transition],
              trs_double: Sequence[Transition], study: StudyData, summary: dict[str, Any],
              names: Sequence[str], rate_hz: float, iso: Any, step: Any) -> str:
    from .report_text import render

    return render(t4=t4, rows=rows, errors=errors, cancel=cancel, clusters=clusters, trs=trs, trs_double=trs_double,
                  study=study, summary=summary, names=names, rate_hz=rate_hz, iso=iso, step=step,
                  table4_md=_table4_md(t4), modes_md=_modes_md(t4), errors_md=_errors_md(errors, study),
                  transition_md=_transition_md(trs, study) + _transition_md(trs_double, study)[2:])
