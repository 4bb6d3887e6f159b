"""compare_bag on a recording laid out as the muscle node writes it (docs/contract.md)."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from muscle_ros.model import Drive, form, make_stepper
from muscle_ros.recording import BagWriter
from muscle_ros.recording.node_record import METADATA_NAME, NodeRecord
from muscle_ros.ros.contract import load_contract
from muscle_ros.resim import compare_bag
from muscle_ros.resim.single import BagSummary, load_comparison
from muscle_ros.resim.plots import plot_bag_comparison
from muscle_ros.resim.errors import CompareError
from recording_support import TS, float64_cdr, stamped_joint_state_cdr

T0 = 1_700_000_000_000_000_000
RATE = 1000.0


def _wrench(stamp: int, fx: float) -> bytes:
    m = TS.types["geometry_msgs/msg/WrenchStamped"]
    hdr = TS.types["std_msgs/msg/Header"](
        stamp=TS.types["builtin_interfaces/msg/Time"](sec=stamp // 10**9, nanosec=stamp % 10**9), frame_id="")
    v3 = TS.types["geometry_msgs/msg/Vector3"]
    msg = m(header=hdr, wrench=TS.types["geometry_msgs/msg/Wrench"](force=v3(x=fx, y=0.0, z=0.0),
                                                                       torque=v3(x=0.0, y=0.0, z=0.0)))
    return bytes(TS.serialize_cdr(msg, "geometry_msgs/msg/WrenchStamped"))


def make_node_like_bag(path, solver="des", seconds=1.6, drop_step=None, reset_at=None, skip=()):
    """``skip``: ticks the node skipped (no model step, nothing published; the stamps keep the grid)."""
    chain = form("M2_I_A1")
    st = make_stepper(chain, solver, RATE)
    w = BagWriter(path)
    ns = "/m1/"
    w.add_topic(ns + "activation", "std_msgs/msg/Float64")
    for name in ("contractile_force", "origin_force"):
        w.add_topic(ns + name, "geometry_msgs/msg/WrenchStamped")
    for name in ("surface_points", "applied_input"):
        w.add_topic(ns + name, "sensor_msgs/msg/JointState")
    # the metadata as the node writes it (NodeRecord), so a change of its keys reaches this bag too
    w.add_metadata(METADATA_NAME, NodeRecord(node="/m1", parameters={"form": chain.name, "solver": solver,
                                                                     "rate_hz": RATE},
                                             chain=chain.to_dict(), model=dict(st.description),
                                             contract_version=load_contract().version).to_record())
    names = ["external_force", "activation", "insertion_displacement", "drive", "step"]
    n_steps = int(seconds * RATE)
    x_start = 0.0
    for k in range(n_steps):
        t = k / RATE
        if k in skip:
            continue
        if reset_at is not None and k == reset_at:
            st.reset()
        if t < 0.8:   # eccentric then concentric in force drive
            drive, pz, a, xc = Drive.FORCE, 10.0, (0.0 if t < 0.4 else 1.0), 0.0
            x_start = float(st.x[0])
        else:         # isokinetic ramp (-0.01 m/s) then hold, displacement drive; the state carries over
            drive, pz, a = Drive.DISPLACEMENT, 0.0, 1.0
            xc = x_start - 0.01 * (min(t, 1.2) - 0.8 + 1 / RATE)
        st.step(pz, a, xc, drive)
        stamp = T0 + k * 1_000_000
        if k == 0:
            w.write(ns + "activation", float64_cdr(a), stamp - 5, stamp - 10)
        if drop_step is not None and k == drop_step:
            continue
        applied = [pz, a, xc, 0.0 if drive is Drive.FORCE else 1.0, float(st.steps)]
        w.write(ns + "contractile_force", _wrench(stamp, st.p_kurcz), stamp + 1, stamp)
        w.write(ns + "origin_force", _wrench(stamp, st.f_origin), stamp + 2, stamp)
        w.write(ns + "surface_points", stamped_joint_state_cdr(stamp, [f"x{j}" for j in range(chain.n)], st.x, st.v,
                                               st.element_force), stamp + 3, stamp)
        w.write(ns + "applied_input", stamped_joint_state_cdr(stamp, names, applied), stamp + 4, stamp)
    w.close()
    return n_steps


@pytest.mark.slow
def test_compare_reproduces_recording_and_compares_solvers(tmp_path):
    bag = tmp_path / "run"
    n = make_node_like_bag(bag)
    result = compare_bag(bag)
    assert isinstance(result.summary, BagSummary) and result.summary.steps == n
    with pytest.raises(dataclasses.FrozenInstanceError):
        result.summary.steps = 0
    r = result.to_json()
    json.dumps(r)  # JSON-able for `muscle-ros compare --json`
    assert r["form"] == "M2_I_A1" and r["steps"] == n and r["recorded_solver"] == "des"
    assert r["resets"] == 0 and r["missing_steps"] == 0 and r["first_step"] == 1
    # Same solver, same inputs: the re-simulation is the recording, bit for bit.
    assert r["des_vs_recorded"]["p_kurcz"]["max_abs"] == 0.0
    assert r["des_vs_recorded"]["x"]["max_abs"] == 0.0
    # DES vs IDE agree closely (README.md "The model") and the static states are listed per input stretch.
    assert r["des_vs_ide"]["x"]["max_rel"] < 1e-6
    assert r["ide_vs_recorded"]["f_origin"]["max_rel"] < 1e-6
    assert len(r["static_states"]) >= 3
    assert r["max_static_rel_error_percent"] < 1e-4
    first = r["static_states"][0]
    assert first["inputs"]["activation"] == 0.0 and first["des"]["p_kurcz"] == pytest.approx(-10.0, rel=1e-9)
    png = plot_bag_comparison(result, tmp_path / "cmp.png")
    assert png.stat().st_size > 20_000


def test_compare_ide_recording_resets_and_gaps(tmp_path):
    bag = tmp_path / "ide_run"
    make_node_like_bag(bag, solver="ide", seconds=1.0, drop_step=500, reset_at=700)
    r = compare_bag(bag).to_json()
    assert r["recorded_solver"] == "ide"
    assert r["ide_vs_recorded"]["p_kurcz"]["max_abs"] == 0.0
    assert r["missing_steps"] == 1 and r["resets"] == 1
    cmp = load_comparison(bag)
    assert cmp.sim["des"]["x"].shape == (999, 3)


def test_compare_rejects_non_muscle_bag(tmp_path):
    bag = tmp_path / "other"
    w = BagWriter(bag)
    w.add_topic("/x", "std_msgs/msg/Float64")
    w.write("/x", float64_cdr(1.0), T0, T0)
    w.close()
    with pytest.raises(CompareError, match="muscle_ros"):
        compare_bag(bag)
    with pytest.raises(ValueError, match="does not exist"):
        compare_bag(tmp_path / "nope")


def test_compare_plots_break_their_lines_at_skipped_ticks(tmp_path):
    """355 skipped ticks while the muscle lengthens (force drive, eccentric phase): every line of the
    plot has a NaN in the gap and no point inside it (no straight ramp through ticks that do not exist)."""
    from muscle_ros.resim.plots import bag_comparison_figure

    bag = tmp_path / "gap"
    skipped = range(45, 400)
    make_node_like_bag(bag, seconds=1.6, skip=skipped)
    cmp = load_comparison(bag)
    t_before, t_after = (skipped.start - 1) / RATE, skipped.stop / RATE       # the recorded ticks around it
    fig = bag_comparison_figure(cmp)
    lines = [ln for ax in fig.axes for ln in ax.get_lines() if len(ln.get_xdata()) > 100]
    assert len(lines) == 2 * cmp.summary.n_points + 4 + 3, [ln.get_label() for ln in lines]   # x, forces, |DES-IDE|
    for ln in lines:
        x, y = np.asarray(ln.get_xdata(), float), np.asarray(ln.get_ydata(), float)
        k = int(np.searchsorted(x[np.isfinite(x)], t_before + 1e-9))
        assert np.isnan(x).sum() == 1 and np.isnan(y).sum() >= 1, ln.get_label()
        gap = np.flatnonzero(np.isnan(x))[0]
        assert x[gap - 1] == pytest.approx(t_before, abs=1e-9) and x[gap + 1] == pytest.approx(t_after, abs=1e-9)
        assert np.isnan(y[gap]) and k == gap, ln.get_label()
        inside = x[np.isfinite(x)]
        assert not np.any((inside > t_before + 1e-9) & (inside < t_after - 1e-9)), ln.get_label()
    p_des = next(ln for ln in lines if ln.get_label() == "P_kurcz DES")
    assert "355" not in fig.axes[0].get_title() and "1 gaps" in fig.axes[0].get_title()
    y = np.asarray(p_des.get_ydata(), float)
    assert np.nanmax(np.abs(y)) < 25.0           # a 20 N muscle
    png = tmp_path / "gap.png"
    fig.savefig(png, dpi=110)
    assert png.stat().st_size > 20_000


def test_gaps_are_found_by_the_sample_period():
    from muscle_ros.plots import Gaps

    t = np.array([0.0, 0.001, 0.002, 0.010, 0.011])
    g = Gaps(t, 0.001)
    assert g.count == 1 and np.isnan(g.t[3]) and list(g.t[[0, 1, 2, 4, 5]]) == list(t)
    y = np.arange(10.0).reshape(5, 2)
    assert g(y).shape == (6, 2) and np.isnan(g(y)[3]).all()
    assert Gaps(t[:3], 0.001).count == 0 and Gaps(t).count == 1      # median spacing by default
    assert Gaps(np.array([0.0])).count == 0
