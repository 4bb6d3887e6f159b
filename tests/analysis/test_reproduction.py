"""The reproduction report's key numbers against the study's tables (config/study/), where we claim agreement."""

from __future__ import annotations

import numpy as np
import pytest

from muscle_ros.analysis import (Variant, form_errors, geometry_chain, isometric_start, load_study, mode_roots,
                                 table_3, table_4)
from muscle_ros.cli import main
from muscle_ros.model import Scenario, form
from muscle_ros.model.des import des_eigenvalues
from muscle_ros.model.geometry import isometric_force

STUDY = load_study()


def test_study_file_is_the_transcription() -> None:
    assert STUDY.table_4_form == "M1_I_A1"
    assert len(STUDY.table_4_des) == 10 and len(STUDY.table_4_ide) == 8
    assert set(STUDY.table_3) == {"A", "B", "C"}
    assert STUDY.isometric_drop == ("M3_I_A1",) and len(STUDY.isometric_enhancement) == 5


@pytest.mark.slow
@pytest.mark.usefixtures("ide_cache_all_forms")      # every form's IDE exponents
def test_table_3_ide_ratios_all_in_range() -> None:
    rows = table_3(STUDY)
    assert len(rows) == 54
    outside = [r.form for r in rows if not r.ide_in_range]
    assert outside == []
    # the DES ratios that miss the range are type I forms whose fastest DES mode is one the IDE lacks
    # (an insertion-end mode, faster than every exponent of the chain with x_0 clamped)
    out = [r for r in rows if not r.des_in_range]
    assert out
    for r in out:
        chain = form(r.form)
        assert "_I_" in r.form and r.des_ratio > r.high, r.form
        fastest_des = np.abs(des_eigenvalues(chain).real).max()
        fastest_ide = max(abs(s) for s in mode_roots(chain, clamp_insertion=True).fast)
        assert fastest_des > fastest_ide * 1.001, r.form


def test_table_4_fast_eigenvalues_within_the_mass_rounding() -> None:
    t4 = table_4(STUDY)
    chain = form("M1_I_A1")
    # Table 1 rounds masses to 6 decimals: a relative mass error of up to 5e-7/m moves an eigenvalue ~ as much
    worst_rounding = max(0.5e-6 / m for m in chain.masses)
    belly_rounding = max(0.5e-6 / m for m in chain.masses[1:-1])
    assert t4.des.fast.sum() == 5 and t4.ide.fast.sum() == 4
    for col in (t4.des, t4.ide):
        assert np.all(col.rel_error[col.fast] < worst_rounding)
        # tendon masses from the geometry: only the belly masses' rounding is left
        assert np.all(col.rel_error_geometry[col.fast] < belly_rounding)
    assert t4.tendon_half_mass == pytest.approx(0.000816, abs=5e-7)      # rounds to Table 1's value
    assert t4.des.rel_error_geometry[0] < 1e-5 and t4.des.rel_error_geometry[1] < 1e-5


def test_table_4_slow_pairs_cannot_be_exact() -> None:
    chain = form("M1_I_A1")
    for clamp in (False, True):
        modes = mode_roots(chain, clamp_insertion=clamp)
        assert min(modes.omega2) > 4.0 / chain.damping_factor ** 2          # every mode overdamped
        assert all(-20.0 < s < -10.0 for s in modes.slow)
    ev = des_eigenvalues(chain)
    assert np.all(ev.imag == 0)
    exact = np.sort(np.concatenate([mode_roots(chain).fast, mode_roots(chain).slow]))
    np.testing.assert_allclose(np.sort(ev.real), exact, rtol=1e-9)
    t4 = table_4(STUDY)
    slow = np.concatenate([t4.des.study[~t4.des.fast], t4.ide.study[~t4.ide.fast]])
    impossible = [z for z in slow if z.imag != 0 or z.real > -10.0]
    assert len(impossible) == 7
    # float64 roots of the exact characteristic polynomial break the cluster up the same way
    assert np.any(t4.des_float64_roots.imag != 0) and np.any(t4.ide_float64_roots.imag != 0)


def test_geometry_chain_only_changes_the_tendon_ends() -> None:
    chain = form("M1_I_A1")
    geo = geometry_chain(chain, STUDY)
    assert geo.masses[1:-1] == chain.masses[1:-1]
    assert geo.masses[0] == geo.masses[-1] == pytest.approx(1120 * np.pi * 0.002 ** 2 * (0.328 - 0.211986) / 2)
    assert geo.stiffness == chain.stiffness


@pytest.mark.parametrize("name", ["M3_I_A1", "M3_II_A1"])
def test_float64_derivation_fails_on_m3_while_50_digits_agree(name: str) -> None:
    fe = form_errors(name, Scenario.load("complex"))
    double = fe.variants[Variant.DOUBLE]
    assert double.diverges or double.max_error_percent > 10.0
    assert not fe.variants[Variant.OURS].diverges and fe.variants[Variant.OURS].max_error_percent < 1e-9
    assert not fe.variants[Variant.NAIVE].diverges and fe.variants[Variant.NAIVE].max_error_percent < 1e-5


def test_float64_derivation_is_fine_for_m2() -> None:
    fe = form_errors("M2_II_A1", Scenario.load("complex"), variants=(Variant.DOUBLE,))
    assert not fe.variants[Variant.DOUBLE].diverges and fe.variants[Variant.DOUBLE].max_error_percent < 1e-5


@pytest.mark.parametrize("name", ["M1_I_A1", "M3_I_A1", "M2_II_A1"])
def test_isometric_start_is_a_drop_and_history_free(name: str) -> None:
    tr = isometric_start(name)
    v = tr.values
    chain = form(name)
    assert v.at_0plus == pytest.approx(v.before + chain.damping[0] * 0.01, rel=1e-9)   # the damper's jump
    assert abs(v.after[1]) < abs(v.before) and abs(v.end) < abs(v.before)
    assert v.end == pytest.approx(isometric_force(chain, 1.0, -0.01), rel=1e-8)


def test_reproduce_rejects_an_unknown_form(capsys) -> None:
    assert main(["reproduce", "--out", "unused", "--forms", "M9_I_A1"]) == 2
    err = capsys.readouterr().err
    assert "--forms" in err and "M9_I_A1" in err


@pytest.mark.slow
def test_reproduce_writes_the_report(tmp_path, capsys) -> None:
    assert main(["reproduce", "--out", str(tmp_path), "--forms", "M1_I_A1,M2_II_A1,M3_I_C3"]) == 0
    text = (tmp_path / "reproduction.md").read_text()
    for heading in ("## Table 4", "## Table 3", "## Figures 9–12", "## Figures 6–8", "## Figures 21–32",
                    "## Section 3"):
        assert heading in text
    pngs = sorted((tmp_path / "reproduction").glob("*.png"))
    assert len(pngs) == 8
    for png in pngs:
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20000
        assert f"reproduction/{png.name}" in text
    assert "subset run: 3 forms" in text
    assert "Table 3: in range over DES eigenvalues 3/3, over IDE exponents 3/3" in capsys.readouterr().out
