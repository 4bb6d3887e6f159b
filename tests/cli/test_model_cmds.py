"""The model commands through the real console entry point."""

import json
import subprocess
import sys

import numpy as np
import pytest

from muscle_ros.cli import main


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "muscle_ros", *args], capture_output=True, text=True, timeout=300)


def test_forms(capsys) -> None:
    assert main(["forms"]) == 0
    assert len(capsys.readouterr().out.split()) == 54


def test_info_json(capsys) -> None:
    assert main(["info", "M1_I_A1", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    for key in ("form", "n_points", "masses", "stiffness", "damping", "contractile_weights",
                "des_eigenvalues", "ide_eigenvalues", "stiffness_ratio"):
        assert key in info
    assert info["n_points"] == 5 and len(info["des_eigenvalues"]) == 10 and len(info["ide_eigenvalues"]) == 8
    re = [e[0] for e in info["des_eigenvalues"]]
    assert re == sorted(re)                                   # most negative first
    assert info["stiffness_ratio"] == pytest.approx(max(map(abs, re)) / min(map(abs, re)))
    assert sum(info["contractile_weights"]) == pytest.approx(20.0)


def test_bad_form_is_a_clear_error() -> None:
    r = run("info", "M9_I_A1")
    assert r.returncode == 2 and "form" in r.stderr and "allowed" in r.stderr and "Traceback" not in r.stderr


def test_simulate_writes_files(tmp_path) -> None:
    out, png = tmp_path / "run.npz", tmp_path / "run.png"
    r = run("simulate", "M2_II_B1", "--solver", "ide", "--scenario", "eccentric_concentric",
            "--rate", "2000", "--out", str(out), "--plot", str(png))
    assert r.returncode == 0, r.stderr
    assert "eccentric" in r.stdout and "concentric" in r.stdout
    data = np.load(out)
    assert len(data["t"]) == 4001 and data["t"][-1] == pytest.approx(2.0)
    assert png.stat().st_size > 20000 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_compare_json(capsys, tmp_path) -> None:
    png = tmp_path / "cmp.png"
    assert main(["compare", "M1_I_A1", "M3_II_C2", "--json", "--plot", str(png)]) == 0
    data = json.loads(capsys.readouterr().out)
    assert [f["form"] for f in data["forms"]] == ["M1_I_A1", "M3_II_C2"]
    for f in data["forms"]:
        assert list(f["phases"]) == ["eccentric", "concentric", "isokinetic", "isometric", "step"]
        for v in f["phases"].values():
            assert v["error_percent"] == pytest.approx((v["des"] - v["ide"]) / v["des"] * 100)
            assert abs(v["error_percent"]) < 1e-7
        assert f["max_rel_dynamic_error"] < 1e-6
    assert png.stat().st_size > 20000


@pytest.mark.slow
def test_bench_quick_json(capsys) -> None:
    assert main(["bench", "--quick", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    sizes = {(r["form"], r["solver"]) for r in data["step_costs"]}
    assert len(sizes) == 6 and all(r["us_per_step"] > 0 for r in data["step_costs"])
    assert {(r["method"], r["rtol"]) for r in data["ivp"]["solve_ivp"]} == {("BDF", 1e-8), ("LSODA", 1e-10),
                                                                             ("LSODA", 1e-12)}
    assert all(r["max_rel_error"] < 1e-6 for r in data["ivp"]["solve_ivp"])
    assert data["ivp"]["exact"]["max_rel_error"] < 1e-12
    # the offline run with history against the node's step per tick, on the same inputs
    hc = data["history"]
    assert hc["muscles"] == 108 and all(hc[k] > 0 for k in ("step_per_tick_us", "run_history_us", "simulate_many_us"))


def test_simulate_several_forms_is_one_batch_equal_to_single_runs(tmp_path, capsys) -> None:
    out = tmp_path / "run.npz"
    assert main(["simulate", "M1_I_A1", "M3_II_C2", "--solver", "ide", "--scenario", "step", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "2 forms" in text and "one batch" in text
    for name in ("M1_I_A1", "M3_II_C2"):
        single = tmp_path / f"{name}.npz"
        assert main(["simulate", name, "--solver", "ide", "--scenario", "step", "--out", str(single)]) == 0
        batched, one = np.load(tmp_path / f"run_{name}.npz"), np.load(single)
        for key in one.files:
            assert np.array_equal(batched[key], one[key]), (name, key)
