"""`muscle-ros fit`: a simulated custom chain fitted back, the YAML used by simulate and the node's
parameter path, the report (text, JSON, plot, design), and bad data refused with exit 2."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from muscle_ros.cli import main
from muscle_ros.model import Scenario, form, load_chain, simulate

CUSTOM = {"name": "custom25", "masses": [0.000816, 0.1437, 0.000816], "stiffness": [15000, 937.5, 15000],
          "max_internal_force": 25}


@pytest.fixture(scope="module")
def run_csv(tmp_path_factory):
    d = tmp_path_factory.mktemp("fit")
    (d / "custom.yaml").write_text(yaml.safe_dump(CUSTOM))
    assert main(["simulate", str(d / "custom.yaml"), "--out", str(d / "run.csv")]) == 0
    return d / "run.csv"


def test_done_when_custom_chain_fitted_back_and_the_yaml_runs(run_csv, tmp_path, capsys):
    out = tmp_path / "fitted.yaml"
    assert main(["fit", str(run_csv), "--form", "M2_I_B2", "--free", "max_internal_force", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "max_internal_force" in text and "at rounding level" in text
    fitted = yaml.safe_load(out.read_text())
    assert abs(fitted["max_internal_force"] - 25.0) / 25.0 <= 1e-4
    chain = load_chain(out)
    assert chain.stiffness == form("M2_I_B2").stiffness and chain.masses == form("M2_I_B2").masses
    # the YAML runs in simulate ...
    assert main(["simulate", str(out), "--out", str(tmp_path / "again.csv")]) == 0
    truth = simulate(load_chain(run_csv.parent / "custom.yaml"), Scenario.load("complex"))
    again = np.genfromtxt(tmp_path / "again.csv", delimiter=",", names=True)
    np.testing.assert_allclose(again["p_kurcz"], truth.p_kurcz, rtol=0, atol=1e-9)
    # ... and through the node's form parameter (max_internal_force auto: the YAML's own F_max)
    from muscle_ros.ros.engine.core import MuscleCore
    from muscle_ros.ros.engine.params import build_chain, parse_params

    p = parse_params({"form": str(out)})
    node_chain = build_chain(p)
    assert node_chain.max_internal_force == fitted["max_internal_force"]
    MuscleCore(p, node_chain)


def test_json_report_plot_and_design(tmp_path, capsys):
    """Noisy ramp-and-hold data, three free parameters: every field of the report, and the plot file."""
    truth = form("M2_I_B2")
    scn = Scenario.load("isokinetic_isometric")
    r = simulate(truth.with_max_internal_force(22.0), scn)
    rng = np.random.default_rng(3)
    # the documented minimal CSV: t, activation, insertion_displacement (so displacement drive), p_kurcz
    rows = np.column_stack([r.t, r.activation, r.insertion_displacement,
                            r.p_kurcz + 0.05 * rng.standard_normal(len(r.t))])
    path = tmp_path / "bench.csv"
    np.savetxt(path, rows, delimiter=",", header="t,activation,insertion_displacement,p_kurcz", comments="")
    png = tmp_path / "fit.png"
    assert main(["fit", str(path), "--form", "M2_I_B2", "--free", "max_internal_force,stiffness,damping_factor",
                 "--json", "--plot", str(png), "--design"]) == 0
    rep = json.loads(capsys.readouterr().out)
    est = {p["name"]: p for p in rep["parameters"]}
    assert set(est) == {"max_internal_force", "stiffness", "damping_factor"}
    f = est["max_internal_force"]
    assert f["ci95"][0] < 22.0 < f["ci95"][1] and 0 < f["se"] < 0.1
    (res,) = rep["residuals"]
    assert res["signal"] == "p_kurcz" and res["rms"] == pytest.approx(0.05, rel=0.1) and res["white"]
    corr = np.array(rep["correlation"]["matrix"])
    assert corr.shape == (3, 3) and np.allclose(np.diag(corr), 1.0) and np.allclose(corr, corr.T)
    assert rep["design"]["scenarios"] and "summary" in rep["design"]
    assert png.stat().st_size > 10_000


def _csv(path, cols: dict):
    np.savetxt(path, np.column_stack(list(cols.values())), delimiter=",", header=",".join(cols), comments="")
    return str(path)


def _base_cols(n: int = 2000):
    r = simulate(form("M2_I_B2"), Scenario.load("isokinetic_isometric"))
    return {"t": r.t[:n], "activation": r.activation[:n], "insertion_displacement": r.insertion_displacement[:n],
            "p_kurcz": r.p_kurcz[:n]}


@pytest.mark.parametrize("case, free, message", [
    ("too_short", "max_internal_force", "too short"),
    ("not_excited", "max_internal_force,stiffness", "max_internal_force not excited"),
    ("nan_rows", "max_internal_force", "p_kurcz: NaN or Inf at rows 7, 8"),
    ("both_inputs_no_drive", "max_internal_force", "drive: no drive column but both external_force"),
    ("force_in_displacement_rows", "max_internal_force", "external_force: non-zero in displacement-drive"),
    ("drive_codes", "max_internal_force", "drive: values other than 0/1"),
    ("uneven_t", "max_internal_force", "t: not a uniform increasing grid"),
    ("unknown_free", "tendon_slack_length", "unknown free parameter 'tendon_slack_length'"),
])
def test_bad_data_exit_2_naming_the_problem(tmp_path, capsys, case, free, message):
    cols = _base_cols()
    if case == "too_short":
        cols = {k: v[:30] for k, v in cols.items()}
    elif case == "not_excited":                # passive muscle in force drive: F_max changes nothing
        r = simulate(form("M2_I_B2"), Scenario.load("eccentric_concentric"))
        cols = {"t": r.t[:900], "activation": r.activation[:900], "external_force": r.external_force[:900],
                "x0": r.x[:900, 0]}
    elif case == "nan_rows":
        cols["p_kurcz"] = cols["p_kurcz"].copy()
        cols["p_kurcz"][7:9] = np.nan
    elif case == "both_inputs_no_drive":
        cols["external_force"] = np.zeros(len(cols["t"]))
    elif case in ("force_in_displacement_rows", "drive_codes"):
        cols["external_force"] = np.full(len(cols["t"]), 3.0)
        cols["drive"] = np.ones(len(cols["t"])) * (2.0 if case == "drive_codes" else 1.0)
    elif case == "uneven_t":
        cols["t"] = cols["t"] ** 1.01
    path = _csv(tmp_path / f"{case}.csv", cols)
    assert main(["fit", path, "--form", "M2_I_B2", "--free", free]) == 2
    err = capsys.readouterr().err
    assert message in err, err


def test_not_excited_with_design_names_the_exertion(tmp_path, capsys):
    r = simulate(form("M2_I_B2"), Scenario.load("eccentric_concentric"))
    path = _csv(tmp_path / "passive.csv", {"t": r.t[:900], "activation": r.activation[:900],
                                           "external_force": r.external_force[:900], "x0": r.x[:900, 0]})
    assert main(["fit", path, "--form", "M2_I_B2", "--free", "max_internal_force", "--design"]) == 2
    err = capsys.readouterr().err
    assert "max_internal_force not excited" in err and "design:" in err and "Adding the exertion" in err


def test_missing_data_and_bad_options(tmp_path, capsys):
    assert main(["fit", str(tmp_path / "nothing.csv"), "--free", "stiffness"]) == 2
    assert "no file or bag" in capsys.readouterr().err
    path = _csv(tmp_path / "ok.csv", _base_cols())
    assert main(["fit", path, "--form", "M2_I_B2", "--free", "stiffness", "--signals", "torque"]) == 2
    assert "--signals: unknown signal 'torque'" in capsys.readouterr().err
    assert main(["fit", path, "--form", "M9_I_A1", "--free", "stiffness"]) == 2
    assert "unknown form" in capsys.readouterr().err
    assert main(["fit", path, "--form", "M2_I_B2", "--free", "stiffness", "--muscle", "biceps"]) == 2
    assert "a CSV holds one muscle" in capsys.readouterr().err
