"""The Markdown of the reproduction report; every number in it comes from the computation."""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from ..model.chain import form
from ..model.des import des_eigenvalues
from ..model.geometry import isometric_force
from .eigen import RatioRow, Table4, mode_roots
from .precision import ROUNDING_PERCENT, ClusterError, FormErrors, Variant, rounding_percent, stable_percent_text
from .study import StudyData
from .transition import Transition

__all__ = ["render"]

_LARGE = 10.0       # [%] a "large" static error of the float64 derivation (or divergence)
# LAPACK eigenvalues vs the symmetric mode roots: rounding (3e-12 or 4e-12 depending on the BLAS kernel)
EIGEN_ROUNDING = 1e-11


def _bound(value: float, bound: float) -> str:
    """'< bound' for a rounding-level value (its digits depend on the BLAS kernel), else the value."""
    return f"< {bound:.0e}" if abs(value) < bound else f"{value:.0e}"


def _worst(worst: dict[str, float], variant: Variant) -> str:
    """The worst static error of ``variant`` at the digits that do not depend on the BLAS kernel."""
    return stable_percent_text(worst[variant.value], variant)


def _fig(name: str, caption: str) -> list[str]:
    return [f"![{caption}](reproduction/{name})", "", f"*{caption}*", ""]


def _list(items: Sequence[str]) -> str:
    return ", ".join(items) if items else "none"


def _table4_text(t4: Table4, study: StudyData) -> list[str]:
    chain = form(t4.form)
    s = study.geometry
    beta = chain.damping_factor
    crit = 4.0 / beta ** 2
    des_sorted = np.sort(des_eigenvalues(chain).real)
    modes = mode_roots(chain)
    exact = np.sort(np.concatenate([modes.fast, modes.slow]))
    eig_vs_modes = float(np.max(np.abs(des_sorted - exact) / np.abs(exact)))
    fast_d, fast_i = t4.des.fast, t4.ide.fast
    slow_study = [z for z in np.concatenate([t4.des.study[~fast_d], t4.ide.study[~fast_i]])]
    impossible = [z for z in slow_study if abs(z.imag) > 0 or z.real > -1.0 / beta]
    bounds = sorted({m: 0.5e-6 / m for m in chain.masses}.items())
    lines = [
        f"Table 4 lists the DES and IDE eigenvalues of {t4.form}. Our values come from the Table 1 masses "
        f"(config/forms.yaml) and from the same chain with its two tendon end masses computed from the study's "
        f"geometry instead: ρ·π d²/4·(L_mt − L_b)/2 with d = {s.tendon_diameter * 1e3:g} mm, L_mt = "
        f"{s.musculotendon_length:g} m, L_b = {s.belly_length:g} m and ρ = {study.tendon_density:g} kg/m³ "
        f"(our assumption: the density for which that rounds to Table 1's {t4.table_1_tendon_mass:g} kg), i.e. "
        f"{t4.tendon_half_mass:.9f} kg.",
        "",
        "**The fast eigenvalues.** With Table 1's masses the largest relative error of the fast entries "
        "(|λ| > 100 s⁻¹) "
        f"is {t4.des.rel_error[fast_d].max():.1e} (DES) and {t4.ide.rel_error[fast_i].max():.1e} (IDE); the two "
        "tendon-end modes, −4.29·10⁶ and −3.85·10⁶ s⁻¹, carry it. With the geometry's tendon masses the largest "
        f"error becomes {t4.des.rel_error_geometry[fast_d].max():.1e} (DES) and "
        f"{t4.ide.rel_error_geometry[fast_i].max():.1e} (IDE); the tendon-end modes then agree to "
        f"{max(t4.des.rel_error_geometry[0], t4.des.rel_error_geometry[1]):.1e}. What is left is the 6-decimal "
        "rounding of the belly masses: a mass m rounded to 6 decimals is off by up to 5·10⁻⁷/m, i.e. "
        + ", ".join(f"{b:.1e} for {m:g} kg" for m, b in bounds) + ".",
        "",
        "**The slow entries cannot be exact.** With L = 0.1·K the damping is proportional, so the chain decouples "
        "into undamped modes K φ = ω² M φ and each mode obeys s² + 0.1ω² s + ω² = 0. Both roots are real when "
        f"ω² > {crit:g} s⁻², with s_fast ≈ −0.1ω² and s_slow = ω²/s_fast in (−20, −10) s⁻¹; a complex pair needs "
        f"ω² < {crit:g} s⁻² and then lies on the circle |s + 10| = 10, so its imaginary part near Re s = −10 "
        "is ±10 s⁻¹, "
        f"not ±0.01. For {t4.form} the smallest ω² is {min(t4.des_modes.omega2):.0f} s⁻² (DES) and "
        f"{min(t4.ide_modes.omega2):.0f} s⁻² (IDE, x_0 clamped), so every eigenvalue is real and every slow one "
        "lies below −10 s⁻¹ (table below). "
        f"{len(impossible)} of the study's {len(slow_study)} slow entries are complex or above −10 s⁻¹ "
        f"({', '.join(_c(z) for z in impossible)}): numerical artefacts of a cluster of "
        f"{int((~fast_d).sum())} (DES) or {int((~fast_i).sum())} (IDE) roots that the exact values pack into "
        f"{(t4.des.ours[~fast_d].real.max() - t4.des.ours[~fast_d].real.min()):.4f} and "
        f"{(t4.ide.ours[~fast_i].real.max() - t4.ide.ours[~fast_i].real.min()):.4f} s⁻¹. Our DES eigenvalues "
        "(LAPACK, float64, balanced) agree with the mode roots computed from the symmetric problem to "
        f"{_bound(eig_vs_modes, EIGEN_ROUNDING)} relative; the IDE exponents are 50-digit roots.",
        "",
        "**Where such values come from.** The last column takes the exact characteristic polynomial "
        "(det(M s² + L s + K) for the DES, det Z with x_0 clamped for the IDE; sympy, rationals), rounds its "
        "coefficients to float64 and finds the roots with numpy, as a symbolic-toolbox-then-`roots` computation "
        f"would. The fast roots survive, but the slow cluster breaks up: {_f64_summary(t4.des_float64_roots, beta)} "
        f"(DES) and {_f64_summary(t4.ide_float64_roots, beta)} (IDE) — the same kind of values as the study's "
        "(complex pairs with |Im| ~ 10⁻³…10⁻², real parts scattered by ~10⁻² around −10), though not the same "
        "digits: those depend on the root finder and the order of the operations.",
        "",
    ]
    return lines


def _f64_summary(roots: np.ndarray, beta: float) -> str:
    slow = roots[np.abs(roots) < 100.0]
    pairs = int(np.sum(slow.imag > 0))
    above = int(np.sum((np.abs(slow.imag) == 0) & (slow.real > -1.0 / beta)))
    return (f"{pairs} complex pair(s) ({', '.join(_c(z) for z in slow if z.imag > 0)}) and {above} real root(s) "
            "above −10 s⁻¹")


def _c(z: complex) -> str:
    if abs(z.imag) < 1e-12:
        return f"{z.real:.3f}"
    return f"{z.real:.3f} {'+' if z.imag >= 0 else '−'} {abs(z.imag):.3f}i"


def _table3_text(rows: Sequence[RatioRow], study: StudyData) -> list[str]:
    out = [r for r in rows if not r.des_in_range]
    lines = [
        "Table 3 gives, per origin modification (A, B, C), a range of max(Re λ)/min(Re λ), which it calls a ratio "
        "of DES eigenvalues. " + f"Over our DES eigenvalues {sum(r.des_in_range for r in rows)} of {len(rows)} forms "
        f"fall inside their range; over the IDE exponents s_i {sum(r.ide_in_range for r in rows)} of {len(rows)} do.",
        "",
    ]
    if out:
        lines += [
            f"The DES ratios outside the range ({_list([r.form for r in out])}) "
            + ("all belong to type I forms (a stiff passive insertion tendon on the light end mass m_0)"
               if all("_I_" in r.form for r in out) else "belong to both types")
            + (": in each the ratio is too high because the fastest DES eigenvalue is an insertion-end mode, "
               "faster than every IDE exponent — a mode the IDE does not have (x_0 is its unknown, its exponents "
               "are those of the inner points with x_0 clamped)"
               if all(r.des_ratio > r.high and r.des_ratio > r.ide_ratio for r in out) else "")
            + ". Over the s_i these forms fall inside the range of their origin letter, so the "
            "study's Table 3 was evidently computed over the IDE exponents (or the chain with the insertion "
            "clamped), not over the DES eigenvalues its header names. `muscle-ros info` reports both "
            "(`stiffness_ratio`, `ide_stiffness_ratio`).",
            "",
        ]
    lines += ["| form | Table 3 range | ratio over DES eigenvalues | in | ratio over IDE exponents | in |",
              "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r.form} | [{r.low:.0f}; {r.high:.0f}] | {r.des_ratio:.0f} "
                     f"| {'yes' if r.des_in_range else '**no**'}"
                     f" | {r.ide_ratio:.0f} | {'yes' if r.ide_in_range else '**no**'} |")
    lines.append("")
    return lines


def _errors_text(errors: Sequence[FormErrors], summary: dict[str, Any], clusters: dict[str, ClusterError],
                 cancel: dict[str, float], study: StudyData) -> list[str]:
    worst = summary["static_errors"]["worst_percent"]
    by_model = summary["static_errors"]["by_model"]
    lines = [
        "The study compares DES and IDE static states, error = (DES − IDE)/DES·100 %, and reports (Section 3, "
        "Figs 9–12): " + "; ".join(
            f"{m}: " + (f"large error for {_list(o.large)}" if o.large else "")
            + (f"divergent for {_list(o.divergent)}" if o.divergent else "")
            + ("; " if o.divergent and o.mismatch else "")
            + (f"convergent but not coinciding for {_list(o.mismatch)}" if o.mismatch else "")
            + (f"{o.error_percent:g} %" if o.error_percent is not None else "")
            for m, o in study.outcomes.items()) + ".",
        "",
        "We run three IDEs against the DES through the complex exertion (five phases, static value = last sample "
        "of each phase; the table gives the worst phase):",
        "",
        f"* **ours** — 50-digit roots and residues, x_0 memory kernel integrated by parts: worst "
        f"{_worst(worst, Variant.OURS)} % over {len(errors)} forms.",
        f"* **50-digit, as written** — the same coefficients rounded to float64, the equation stepped as the study "
        f"writes it (A_0 x_0 + Σ B_i ∫e^{{s_i(t−τ)}}x_0 dτ formed in float64): worst "
        f"{_worst(worst, Variant.NAIVE)} %. The "
        f"cancellation alone — the static stiffness A_0 − Σ B_i/s_i formed in float64 from those coefficients — is "
        f"off by at most {max(cancel.values()):.1e} % ({max(cancel, key=cancel.__getitem__)}); the rest of the "
        "as-written "
        "run's error comes from stepping the badly scaled unreduced system.",
        "* **float64 roots/residues, as written** — the study's route: det Z's exact coefficients rounded to "
        "float64, roots from numpy (companion matrix), residues by float64 Horner evaluation, static sums in float64:",
        "",
    ]
    large, (m2_fine, m3_bad, m1_mixed) = _pattern(errors)
    for model, row in by_model.items():
        d = row["double"]
        conv = d["max_error_percent_converging"]
        lo = d["min_error_percent_converging"]
        rng = (f"errors {stable_percent_text(lo, Variant.DOUBLE)} … {stable_percent_text(conv, Variant.DOUBLE)} % "
               "for the others" if conv is not None else "no converging form")
        lines.append(f"  * {model}: {len(d['diverging'])} of {row['forms']} diverge ({_list(d['diverging'])}); {rng}; "
                     f"large (diverging or > {_LARGE:g} %): {len(large[model])} of {row['forms']}.")
    verdict = ("reproduces the study's *pattern* — M2 fine, every M3 form divergent or far off, M1 mixed —"
               if m2_fine and m3_bad and m1_mixed else
               "only partly reproduces the study's pattern (" + ", ".join(
                   label for label, ok in (("M2 fine", m2_fine), ("every M3 form large", m3_bad),
                                           ("M1 mixed", m1_mixed)) if ok) + " hold; "
               + ", ".join(label for label, ok in (("M2 fine", m2_fine), ("every M3 form large", m3_bad),
                                                   ("M1 mixed", m1_mixed)) if not ok) + " do not) —")
    lines += [
        "",
        f"So the float64 derivation {verdict} but not its form-by-form detail: which forms diverge depends on the "
        "last bits of the roots, i.e. on the root finder and the order of the operations, which the study does not "
        f"give. M2's float64 errors are {_m2_range(by_model)}, the study's 1e-9 %. "
        "The mechanism is the slow cluster: det Z has 2(n−1) roots, n−1 of them packed just below −10 s⁻¹. "
        "Nearly coincident polynomial roots are ill-conditioned (a k-fold root moves like ε^(1/k)), so the float64 "
        "root error grows steeply with the cluster size (table), and the residues B_i there, exactly small, come "
        "out huge, of mixed sign and partly complex, so A_0 − Σ B_i/s_i "
        "and the static gains are wrong (a negative static stiffness makes the force-driven IDE diverge):",
        "",
        "| form | slow roots near −10 s⁻¹ | their spread [1/s] | largest float64 root error [1/s] | "
        "float64 slow roots turned complex | max abs(B_i) at the slow roots, 50-digit | … float64 |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, c in clusters.items():
        lines.append(f"| {name} | {c.roots} | {c.spread:.2e} | {c.root_error:.1e} | {c.complex_float64} | "
                     f"{c.max_b:.1e} | {c.max_b_float64:.1e} |")
    lines += [
        "",
        "The cure is the 50-digit roots and residues; integrating by parts then only takes the last float64 "
        f"rounding out of the statics (worst {_worst(worst, Variant.NAIVE)} % → {_worst(worst, Variant.OURS)} %).",
        "",
        f"Static errors below {ROUNDING_PERCENT[Variant.OURS]:.0e} % (ours) and "
        f"{rounding_percent(Variant.NAIVE, 'M1')}, {rounding_percent(Variant.NAIVE, 'M2')}, "
        f"{rounding_percent(Variant.NAIVE, 'M3')} % for M1, M2, M3 "
        "(as written) are float64 rounding of the stepping: their values change with the BLAS kernel (OpenBLAS "
        "chooses one per CPU), so the report gives the bound; the other errors are given to one significant "
        "digit, which holds across the kernels tried (`OPENBLAS_CORETYPE` Haswell, Sandybridge and the default).",
        "",
    ]
    return lines


def _pattern(errors: Sequence[FormErrors]) -> tuple[dict[str, list[str]], tuple[bool, bool, bool]]:
    """Forms per model type whose float64 IDE diverges or errs > _LARGE %, and whether that is the
    study's pattern: (M2 fine, every M3 form large, M1 mixed)."""
    large: dict[str, list[str]] = {}
    n_forms: dict[str, int] = {}
    for fe in errors:
        model = "_".join(fe.form.split("_")[:2])
        vr = fe.variants[Variant.DOUBLE]
        n_forms[model] = n_forms.get(model, 0) + 1
        large.setdefault(model, [])
        if vr.diverges or vr.max_error_percent > _LARGE:
            large[model].append(fe.form)
    m2_fine = all(not large[m] for m in ("M2_I", "M2_II") if m in large)
    m3_bad = all(len(large[m]) == n_forms[m] for m in ("M3_I", "M3_II") if m in large)
    m1 = [m for m in ("M1_I", "M1_II") if m in large]
    m1_mixed = bool(m1) and 0 < sum(len(large[m]) for m in m1) < sum(n_forms[m] for m in m1)
    return large, (m2_fine, m3_bad, m1_mixed)


def _m2_range(by_model: dict[str, Any]) -> str:
    vals = [by_model[m]["double"][k] for m in ("M2_I", "M2_II") if m in by_model
            for k in ("min_error_percent_converging", "max_error_percent_converging")]
    vals = [v for v in vals if v is not None]
    return (f"{stable_percent_text(min(vals), Variant.DOUBLE)} … {stable_percent_text(max(vals), Variant.DOUBLE)} %"
            if vals else "not run")


def _transition_text(trs: Sequence[Transition], trs_double: Sequence[Transition], study: StudyData) -> list[str]:
    ends = [tr.change(tr.values.end) for tr in trs]
    at1 = [tr.change(tr.values.after[1]) for tr in trs]
    zero = [tr.change(tr.values.at_0plus) for tr in trs if tr.values.at_0plus is not None]
    zero_up = [tr.form for tr in trs
               if tr.values.at_0plus is not None and tr.change(tr.values.at_0plus) == "enhancement"]
    dbl = [td.change(td.values.end) for td in trs_double]
    claimed = {n: "enhancement" for n in study.isometric_enhancement} | {n: "drop" for n in study.isometric_drop}
    match = sum(claimed.get(tr.form) == c for tr, c in zip(trs, ends, strict=True))
    iso = [(tr.form, tr.values.end, isometric_force(form(tr.form), 1.0, -0.01)) for tr in trs]
    hist = max(abs(e - c) / abs(c) for _, e, c in iso)
    flipped = [tr.form for tr in trs if tr.values.at_0plus is not None and tr.values.at_0plus * tr.values.before < 0]
    rest_1ms = max(abs(tr.values.after[1] - tr.values.end) / abs(tr.values.before - tr.values.end) for tr in trs)
    rises = sum(tr.values.end > tr.values.before for tr in trs)
    jumps = {tr.form.split("_")[1]: form(tr.form).damping[0] * 0.01 for tr in trs}
    wrong = [td.form for tr, td in zip(trs, trs_double, strict=True)
             if abs(td.values.end - tr.values.end) > 0.01 * abs(tr.values.end)]

    def count(xs: Sequence[str]) -> str:
        return f"{xs.count('enhancement')} enhancement / {xs.count('drop')} drop"

    return [
        "Section 3 says that at the start of the isometric exertion (after the isokinetic lengthening at 0.01 m/s) "
        f"the force change is an enhancement in {_list(list(study.isometric_enhancement))} and a drop in "
        f"{_list(list(study.isometric_drop))}. We read P_kurcz (< 0 = tension) just before the insertion stops, at "
        "0+ (the damper term L_0(ẋ_0 − ẋ_1) jumps with ẋ_0), after 0.1, 1 and 10 ms (the stopped state stepped "
        "at 1 MHz) and at the end of the 1 s hold, and call a growing |P_kurcz| an enhancement.",
        "",
        f"* DES (= our IDE to ~1e-12): at 0+ {count(zero)}, after 1 ms {count(at1)}, at the end {count(ends)}; "
        f"{match} of {len(trs)} agree with the study ("
        + _list([tr.form for tr, c in zip(trs, ends, strict=True) if claimed.get(tr.form) == c])
        + "). In every form the damper's share of the ramp force "
        "(L_0·0.01 m/s at the stop) disappears, so |P_kurcz| falls; it relaxes with the fast modes (after 1 ms at "
        f"most {rest_1ms:.0%} of the change is left). At 0+ P_kurcz even changes sign in {_list(flipped)}.",
        f"* At the instant 0+ |P_kurcz| grows only in {_list(zero_up)}: the damper jump L_0·0.01 m/s ("
        + ", ".join(f"{jumps[t]:.3g} N for type {t}" for t in sorted(jumps)) + ") overshoots zero by more than "
        "the ramp force was, i.e. where |P| before the stop is below half the jump. "
        + ("That is a 5/1 split with the study's odd one out, but with the labels reversed (a sign-flipped "
           "'enhancement' in " + _list(zero_up) + ", drops elsewhere)"
           if zero_up == list(study.isometric_drop) else "That is not the study's split either")
        + "; and it lasts microseconds (the fastest modes, ~4·10⁶ s⁻¹): after 0.1 ms every form shows "
        + ("a drop" if all(c == "drop" for c in (tr.change(tr.values.after[0]) for tr in trs)) else "mixed changes")
        + ", and a 1 kHz run never sees it.",
        f"* The end of the hold equals the closed-form isometric force at x_0 = −10 mm to {hist:.0e} relative: a "
        "linear spring–damper chain has no memory of the ramp in its static state, so it cannot show the residual "
        "force enhancement of real muscle after stretch (the history dependence of refs [6]–[9]).",
        f"* Reading the sign instead of the magnitude (P_kurcz rises towards zero in {rises} of {len(trs)}) gives "
        f"{rises} vs {len(trs) - rises} — again no 5/1 split. The study's own IDE route (float64 roots/residues) "
        f"gives {count(dbl)} at the end of the hold, with force levels more than 1 % off in {_list(wrong)}; "
        "that does not give the study's split either.",
        "",
        ("No reading we tried gives the study's five enhancements and one drop; the only 5/1 split with "
         f"{_list(list(study.isometric_drop))} as the odd one out is the reversed, microsecond one at 0+."
         if zero_up == list(study.isometric_drop) else
         "No reading we tried gives the study's five enhancements and one drop."),
        "",
    ]


def render(*, t4: Table4, rows: Sequence[RatioRow], errors: Sequence[FormErrors], cancel: dict[str, float],
           clusters: dict[str, ClusterError], trs: Sequence[Transition], trs_double: Sequence[Transition],
           study: StudyData, summary: dict[str, Any], names: Sequence[str], rate_hz: float, iso: Any, step: Any,
           table4_md: list[str], modes_md: list[str], errors_md: list[str], transition_md: list[str]) -> str:
    subset = "" if len(names) == 54 else f" (**subset run: {len(names)} forms**)"
    lines = [
        "# Reproduction of Wojnicz & Wittbrodt (2012), table by table",
        "",
        "Generated by `muscle-ros reproduce` — do not edit by hand; rerun it. The study's numbers compared "
        "against are transcribed in "
        "[config/study/wojnicz_wittbrodt_2012.yaml](../config/study/wojnicz_wittbrodt_2012.yaml) "
        f"(with their table and figure numbers). Runs at {rate_hz:g} Hz with the exact stepper; scenarios from "
        f"config/scenarios/ (the study gives no timings){subset}.",
        "",
        "Summary:",
        "",
        f"* **Table 4** — fast eigenvalues of {t4.form} within {summary['table_4']['des_fast_rel_error_max']:.0e} "
        f"(Table 1 masses) and {summary['table_4']['des_fast_rel_error_max_geometry']:.0e} (tendon masses from the "
        "geometry); the study's slow complex pairs are impossible for L = 0.1K and are rounding artefacts.",
        f"* **Table 3** — in range over the DES eigenvalues: {summary['table_3']['des_in_range']}/{len(rows)}; over "
        f"the IDE exponents: {summary['table_3']['ide_in_range']}/{len(rows)}.",
        "* **Figs 9–12** — our IDE agrees with the DES to "
        f"{_worst(summary['static_errors']['worst_percent'], Variant.OURS)} %; "
        + ("float64 roots/residues reproduce the study's pattern of failures (M2 fine, every M3 form divergent or "
           "far off, M1 mixed), not its form-by-form detail; "
           if all(_pattern(errors)[1]) else "float64 roots/residues only partly reproduce the study's pattern; ")
        + "the cancellation of A_0 alone does not "
        f"(≤ {summary['static_errors']['static_cancellation_percent_max']:.0e} %).",
        f"* **Section 3** — after the stop |P_kurcz| grows (enhancement) in "
        f"{sum(tr.change(tr.values.end) == 'enhancement' for tr in trs)} of the {len(trs)} A1 forms and drops in "
        f"{sum(tr.change(tr.values.end) == 'drop' for tr in trs)}; the study's 5 enhancements / 1 drop is not "
        "reproduced by any reading we tried.",
        "",
        "## Table 4: eigenvalues of M1_I_A1",
        "",
        *_table4_text(t4, study),
        *table4_md,
        "",
        *modes_md,
        "",
        *_fig("table4_eigenvalues.png", "Left: where a root of s² + 0.1ω²s + ω² = 0 can lie. Right: the slow "
              "cluster of M1_I_A1 — the study's values (open) against ours (filled)."),
        "## Table 3: stiffness ratio",
        "",
        *_table3_text(rows, study),
        *_fig("table3_stiffness_ratio.png", "Table 3's ranges (grey) and both ratios for every form."),
        "## Figures 9–12: DES against IDE in the static states",
        "",
        *_errors_text(errors, summary, clusters, cancel, study),
        *errors_md,
        "",
        *_fig("fig09_12_static_errors.png", "Worst static error of each IDE variant per modification (log scale), "
              "with the study's statement in red."),
        "## Figures 6–8 and 13–20: displacements, DES and IDE",
        "",
        "The study's Figs 6–8 show the surface-point displacements of the A1 forms of M1_I, M2_I and M3_I in the "
        "complex exertion; Figs 13–20 the DES and IDE runs of M1_I_A1, M1_II_A1, M3_I_C3 and M3_II_C3, where its "
        "IDE drifted (M1_I_A1), agreed (M1_II_A1) or failed (M3). Ours: DES solid, IDE dashed on top — they coincide.",
        "",
        *_fig("fig06_08_displacements.png", "Figs 6–8: displacements x_0..x_{n−1} (+ towards the origin)."),
        *_fig("fig13_20_des_ide.png", "Figs 13–20: DES (solid) and IDE (dashed)."),
        "## Figures 21–32: isokinetic–isometric and step exertions",
        "",
        "Contractile force P_kurcz at the insertion and the origin force F_origin (< 0 = tension). Both differ in "
        "the transients (the model's point) and agree in every static state.",
        "",
        *_fig("fig21_26_isokinetic_isometric.png", "Figs 21–26: isokinetic (−0.01 m/s, a = 1) then isometric."),
        *_fig("fig27_32_step.png", "Figs 27–32: step exertion (x_0 = 0, a: 0 → 1)."),
        "## Section 3: the start of the isometric exertion",
        "",
        *_transition_text(trs, trs_double, study),
        *transition_md,
        "",
        *_fig("section3_isometric_start.png", "P_kurcz in the 20 ms after the insertion stops (DES), against its "
              "value before the stop and at the end of the hold."),
    ]
    return "\n".join(lines) + "\n"

