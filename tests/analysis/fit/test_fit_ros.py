"""Calibration from a live node's bag: a node running a custom chain (F_max 25 N, stiffness x 1.3) is
recorded over DDS, fitted back from the default form, and the fitted YAML runs in a second node."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
import yaml

pytest.importorskip("rclpy")

from muscle_ros.analysis.fit import Signal, from_bag, predict
from muscle_ros.cli import main
from muscle_ros.model import form, load_chain
from muscle_ros.resim.single import read_recording
from recording_support import record_live_node

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def _truth_yaml(path):
    base = form("M1_I_A1")
    path.write_text(yaml.safe_dump({"name": "truth", "masses": list(base.masses),
                                    "stiffness": [1.3 * k for k in base.stiffness], "max_internal_force": 25.0}))
    return path


# force drive: passive under 5 N, then half and full activation under 5 N and 8 N (10 ms apart)
STEPS = ([(("external_force", 5.0), ("activation", 0.0))] * 40 + [(("activation", 0.5),)] * 40
         + [(("external_force", 8.0), ("activation", 1.0))] * 40)


def test_live_bag_fitted_back_from_the_default_form(ros, tmp_path, capsys):
    truth = _truth_yaml(tmp_path / "truth.yaml")
    bag = tmp_path / "live"
    record_live_node(ros, bag, "/cal", STEPS, params=("-p", f"form:={truth}"), settle_s=0.8)
    recorded = read_recording(bag).chain
    assert recorded.max_internal_force == 25.0           # max_internal_force auto: the YAML's own

    fitted_yaml = tmp_path / "fitted.yaml"
    assert main(["fit", str(bag), "--free", "max_internal_force,stiffness", "--out", str(fitted_yaml),
                 "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["start_form"] == "M1_I_A1" and rep["data"]["kind"] == "bag" and rep["data"]["steps"] > 1000
    est = {p["name"]: p["value"] for p in rep["parameters"]}
    print(f"live bag: {rep['data']['steps']} steps, estimates {est}, {rep['seconds']:.2f} s")
    assert est["max_internal_force"] == pytest.approx(25.0, rel=1e-3)
    assert est["stiffness"] == pytest.approx(1.3, rel=1e-3)
    # the fitted chain re-simulates the bag's outputs to the recording's own noise level (none: rounding)
    res = {r["signal"]: r for r in rep["residuals"]}
    assert set(res) == {"x0", "f_origin"}                 # p_kurcz = -P_zew in force drive: not fitted
    for r in res.values():
        assert r["rounding_level"] and r["rms"] <= 1e-9 * r["data_rms"], r

    # the fitted YAML runs in a node: its bag says so, and the node steps the fitted chain exactly
    bag2 = tmp_path / "again"
    domain = ros.domain()
    node = ros.node(domain, ["-r", "__ns:=/cal2", "-p", f"record:={bag2}", "-p", f"form:={fitted_yaml}"])
    probe = ros.probe(domain, bases=("/cal2",), listen=("applied_input",), name="fit_probe2")
    probe.wait_connected(timeout=20.0)
    for values in STEPS[:60]:
        for topic, value in values:
            probe.publish(f"/cal2/{topic}", value)
        time.sleep(0.01)
    time.sleep(0.3)
    assert ros.close() == [0, 0], node.output            # both nodes (the first already stopped)
    fitted = load_chain(fitted_yaml)
    ran = read_recording(bag2).chain
    assert ran.max_internal_force == fitted.max_internal_force and ran.stiffness == fitted.stiffness
    data = from_bag(bag2)
    pred = predict(fitted, data)
    ok = data.informative(Signal.X0)
    assert ok.sum() > 500
    np.testing.assert_allclose(pred[Signal.X0][ok], data.measured[Signal.X0][ok], rtol=0, atol=1e-15)
