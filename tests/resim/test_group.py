"""resim.core.resimulate_group (the group compare's batched replay of applied inputs)
against the single-muscle replay: resets of all or some muscles, ticks lost by all or some."""

from __future__ import annotations

import numpy as np
import pytest

from muscle_ros.model import form
from muscle_ros.resim.core import resimulate, resimulate_group

FORMS = ["M3_II_B2", "M1_I_A1", "M2_I_C3"]
RATE = 1000.0


def _applied(rng: np.random.Generator, steps: np.ndarray) -> np.ndarray:
    N, m = steps.shape
    a = np.zeros((N, m, 5))
    seg = np.repeat(rng.uniform(size=(N // 20 + 1, m, 3)), 20, axis=0)[:N]
    a[:, :, 0] = (seg[:, :, 0] - 0.5) * 20.0
    a[:, :, 1] = seg[:, :, 1]
    a[:, :, 2] = (seg[:, :, 2] - 0.5) * 0.004
    a[:, 2, 3] = 1.0                               # muscle 2 displacement-driven
    a[:, 2, 0] = 0.0
    a[:, :2, 2] = 0.0
    a[:, :, 4] = steps
    return a


def _steps(N: int, m: int) -> np.ndarray:
    s = np.tile(np.arange(1, N + 1), (m, 1)).T.copy()
    s[60:] -= 60                                   # a reset of the whole group at row 60
    s[90:] += 3                                    # 3 ticks lost by every muscle
    return s


@pytest.mark.parametrize("case", ["group", "one_muscle_reset", "one_muscle_lost"])
def test_batched_equals_per_muscle(case):
    rng = np.random.default_rng(7)
    chains = [form(f) for f in FORMS]
    steps = _steps(150, 3)
    if case == "one_muscle_reset":                 # a model fault resets muscle 1 alone at row 120
        steps[120:, 1] = np.arange(1, 31)
    if case == "one_muscle_lost":                  # muscle 0 skips 2 more ticks: the per-muscle fallback
        steps[130:, 0] += 2
    applied = _applied(rng, steps)
    got = resimulate_group(chains, RATE, applied)
    for i, ch in enumerate(chains):
        want = resimulate(ch, RATE, applied[:, i, :])
        assert got[i].resets == want.resets and got[i].missing_steps == want.missing_steps
        for solver, q in want.sim.items():
            for k, arr in q.items():
                assert np.array_equal(got[i].sim[solver][k], arr), (i, solver, k)
    assert got[0].resets == 1 and got[1].resets == (2 if case == "one_muscle_reset" else 1)
    assert got[0].missing_steps == (5 if case == "one_muscle_lost" else 3)
    # the outputs move (not all zeros: the inputs reached the steppers)
    assert all(np.ptp(r.sim["des"]["p_kurcz"]) > 0 for r in got)


def _group_bag(path, layout_rows, with_applied=True):
    import json

    from muscle_ros.recording import BagWriter
    from recording_support import stamped_joint_state_cdr

    ch = form("M1_I_A1")
    w = BagWriter(path)
    w.add_topic("/g/muscles/applied_input", "sensor_msgs/msg/JointState")
    w.add_metadata("muscle_ros", {
        "node": "/g/muscles", "kind": "group", "rate_hz": "1000.0",
        "muscles": json.dumps([{"name": "a", "chain": ch.to_dict(), "solver": "des", "drive": "force"}]),
        "applied_input_layout": json.dumps({"rows": layout_rows,
                                            "columns": ["external_force", "activation", "insertion_displacement",
                                                        "drive", "step"]})})
    if with_applied:
        t0 = 1_700_000_000_000_000_000
        for k in range(3):
            names = [f"a/{f}" for f in ("external_force", "activation", "insertion_displacement", "drive", "step")]
            t = t0 + k * 10**6
            w.write("/g/muscles/applied_input", stamped_joint_state_cdr(t, names, [1.0, 0.5, 0.0, 0.0, k + 1]), t, t)
    w.close()
    return path


def test_group_bag_errors_name_the_problem(tmp_path, capsys):
    from muscle_ros.cli import main
    from muscle_ros.resim import compare_bag
    from muscle_ros.resim.errors import CompareError

    ok = compare_bag(_group_bag(tmp_path / "ok", ["a"])).to_json()
    assert ok["kind"] == "group" and ok["steps"] == 3 and ok["per_muscle"][0]["recorded_outputs"]["p_kurcz"] == 0
    with pytest.raises(CompareError, match="applied_input_layout"):
        compare_bag(_group_bag(tmp_path / "bad_layout", ["b"]))
    with pytest.raises(CompareError, match="no muscles/applied_input topic|has no messages"):
        compare_bag(_group_bag(tmp_path / "empty", ["a"], with_applied=False))
    assert main(["compare", str(tmp_path / "bad_layout")]) == 2
    assert "applied_input_layout" in capsys.readouterr().err


def test_group_plot_breaks_its_lines_at_skipped_ticks(tmp_path):
    """80 ticks skipped by the group (stamps jump, steps consecutive): every line of the group plot has
    a NaN between the ticks around the gap and no point inside it."""
    import json

    from muscle_ros.recording import BagWriter
    from muscle_ros.resim.group import load_group_comparison
    from muscle_ros.resim.plots import group_comparison_figure
    from recording_support import stamped_joint_state_cdr

    ch = form("M1_I_A1")
    path = tmp_path / "gap"
    w = BagWriter(path)
    w.add_topic("/g/muscles/applied_input", "sensor_msgs/msg/JointState")
    cols = ["external_force", "activation", "insertion_displacement", "drive", "step"]
    w.add_metadata("muscle_ros", {
        "node": "/g/muscles", "kind": "group", "rate_hz": "1000.0",
        "muscles": json.dumps([{"name": "a", "chain": ch.to_dict(), "solver": "des", "drive": "force"}]),
        "applied_input_layout": json.dumps({"rows": ["a"], "columns": cols})})
    t0, step = 1_700_000_000_000_000_000, 0
    for k in range(300):
        if 100 <= k < 180:
            continue                          # skipped ticks: nothing published, the model does not step
        step += 1
        t = t0 + k * 10**6
        w.write("/g/muscles/applied_input",
                stamped_joint_state_cdr(t, [f"a/{f}" for f in cols], [5.0, 0.5, 0.0, 0.0, step]), t, t)
    w.close()
    fig = group_comparison_figure(load_group_comparison(path))
    lines = [ln for ax in fig.axes for ln in ax.get_lines() if len(ln.get_xdata()) > 100]
    assert len(lines) == 3
    for ln in lines:
        x = np.asarray(ln.get_xdata(), float)
        gap = np.flatnonzero(np.isnan(x))
        assert len(gap) == 1 and np.isnan(np.asarray(ln.get_ydata(), float)[gap[0]])
        assert x[gap[0] - 1] == pytest.approx(0.099) and x[gap[0] + 1] == pytest.approx(0.180)
    assert "1 gaps" in fig.axes[0].get_title()


def test_static_forces_at_round_off_are_zero_not_fifty_percent():
    """An unloaded static state: both solvers' origin force is round-off (-8.7e-19 N against
    -4.3e-19 N, a 700-muscle bench bag): no error below the floor; above it the study's measure."""
    from muscle_ros.resim.core import FORCE_FLOOR, static_segments

    N = 400
    applied = np.zeros((N, 5))
    applied[:, 1] = 0.0006
    applied[:, 4] = np.arange(1, N + 1)
    t = np.arange(N) / RATE

    def sims(f_des: float, f_ide: float, pk: float = -1.0) -> dict:
        out = {}
        for s, f in (("des", f_des), ("ide", f_ide)):
            out[s] = {"p_kurcz": np.full(N, pk), "f_origin": np.full(N, f), "x": np.full((N, 3), 6.6e-6)}
        return out

    floor = FORCE_FLOOR * 20.0
    (seg,) = static_segments(applied, t, RATE, sims(-8.673617379884035e-19, -4.336808689942018e-19), floor)
    assert seg["rel_error_percent"]["f_origin"] == 0.0
    (seg,) = static_segments(applied, t, RATE, sims(-8.673617379884035e-19, -4.336808689942018e-19))
    assert seg["rel_error_percent"]["f_origin"] == pytest.approx(50.0)       # no floor: the noise
    (seg,) = static_segments(applied, t, RATE, sims(-2.0, -1.0), floor)
    assert seg["rel_error_percent"]["f_origin"] == pytest.approx(50.0)       # a real difference stays
    (seg,) = static_segments(applied, t, RATE, sims(-1.0, -1.0, pk=3e-12), floor)
    assert seg["rel_error_percent"]["p_kurcz"] == 0.0


def test_columns_take_every_message_whatever_the_bags_counts_say():
    """A bag whose statistics undercount (none, from another writer): every message is still read,
    at its tick; a tick without a message is NaN; a changed name order is followed."""
    from pathlib import Path
    from types import SimpleNamespace

    from muscle_ros.resim.group import _applied_rows, _columns
    from recording_support import stamped_joint_state_cdr

    t0 = 1_700_000_000_000_000_000
    cols = ["external_force", "activation", "insertion_displacement", "drive", "step"]
    ticks = [t0 + k * 10**6 for k in range(1500)]
    applied = [SimpleNamespace(data=stamped_joint_state_cdr(t, [f"a/{c}" for c in cols], [1.0, 0.5, 0.0, 0.0, k + 1]),
                               publish_time=t) for k, t in enumerate(ticks)]
    state = [SimpleNamespace(data=stamped_joint_state_cdr(t, ["b", "a"] if k >= 700 else ["a", "b"],
                                                          [k, -k] if k >= 700 else [-k, k]), publish_time=t)
             for k, t in enumerate(ticks) if k != 5]
    msgs = {"/g/muscles/applied_input": applied, "/g/muscles/state": state}
    reader = SimpleNamespace(
        topics={t: SimpleNamespace(msgtype="sensor_msgs/msg/JointState", message_count=0) for t in msgs},
        messages=lambda topics: iter(msgs[topics[0]]))
    bag = Path("undercounted")
    stamps, rows = _applied_rows(reader, "/g/muscles/applied_input", ["a"], bag)
    assert len(stamps) == 1500 and rows.shape == (1500, 1, 5) and rows[-1, 0, 4] == 1500
    c = _columns(reader, "/g/muscles/state", stamps, ("position",), ["a", "b"], bag)
    a = c.full(0, 0)
    assert np.isnan(a[5]) and a[4] == -4 and a[699] == -699 and a[700] == -700 and a[1499] == -1499
    assert np.count_nonzero(np.isnan(a)) == 1
