"""GroupCore (pure): vectorised validation, per-muscle counters, drives, resets, faults, and
equality with the single node's MuscleCore / Stepper."""

from __future__ import annotations

import math

import numpy as np
import pytest

from muscle_ros.model import Drive, form, make_stepper
from muscle_ros.ros.engine.core import Channel, MuscleCore, Verdict
from muscle_ros.ros.engine.group_core import GroupCore
from muscle_ros.ros.engine.group_params import build_chains, parse_group
from muscle_ros.ros.engine.params import parse_params

E, A, X = Channel.EXTERNAL_FORCE, Channel.ACTIVATION, Channel.INSERTION_DISPLACEMENT


def _core(raw):
    g = parse_group(raw)
    return GroupCore(g, build_chains(g))


MIXED = {"muscles": ["a", "b", "c", "d"], "force_limit": 100.0, "displacement_limit": 0.1,
         "a.form": "M1_I_A1", "a.solver": "ide", "b.form": "M3_II_B2", "c.form": "M2_I_C3",
         "c.drive": "displacement", "d.form": "M1_II_A1", "d.solver": "ide", "d.drive": "displacement",
         "d.force_limit": 5.0}


def test_wrong_length_rejects_the_whole_message_and_counts_every_muscle():
    c = _core(MIXED)
    assert c.offer(E, [1.0, 2.0, 3.0, 4.0], 10) is Verdict.ACCEPTED
    assert c.offer(E, [9.0, 9.0, 9.0], 11) is Verdict.REJECTED_LENGTH
    assert c.offer(E, [], 12) is Verdict.REJECTED_LENGTH
    assert c.held[E.value].tolist() == [1.0, 2.0, 3.0, 4.0]
    assert c.rejected_length[E.value].tolist() == [2, 2, 2, 2]
    assert c.received[E.value].tolist() == [3, 3, 3, 3]
    assert c.messages_wrong_length[E.value] == 2 and c.messages[E.value] == 3
    assert "3 entries, expected 4" in c.last_problem or "0 entries, expected 4" in c.last_problem


def test_bad_entries_are_rejected_one_by_one_per_muscle():
    c = _core(MIXED)
    assert c.offer(E, [1.0, math.nan, 200.0, 6.0], 10) is Verdict.REJECTED_NONFINITE
    # a: accepted; b: NaN; c: beyond 100 N; d: beyond its own 5 N limit
    assert c.held[E.value].tolist() == [1.0, 0.0, 0.0, 0.0]
    assert c.rejected_nonfinite[E.value].tolist() == [0, 1, 0, 0]
    assert c.rejected_range[E.value].tolist() == [0, 0, 1, 1]
    assert c.last_rx_ns[E.value].tolist() == [10, 0, 0, 0]
    assert c.offer(X, [0.05, -math.inf, 0.5, -0.01], 20) is Verdict.REJECTED_NONFINITE
    assert c.held[X.value].tolist() == [0.05, 0.0, 0.0, -0.01]
    assert c.rejected()[X.value].tolist() == [0, 1, 1, 0]
    assert c.offer(A, [2.0, -1.0, 0.3, math.nan], 30) is Verdict.REJECTED_NONFINITE
    assert c.held[A.value].tolist() == [1.0, 0.0, 0.3, 0.0]
    assert c.clamped[A.value].tolist() == [1, 1, 0, 0]
    assert c.offer(A, [0.5, 1.5, 0.5, 0.5], 40) is Verdict.CLAMPED and "b=1.5" in c.last_problem
    assert c.total_rejected() == 3 + 2 + 1 and c.total_clamped() == 3


def test_single_values_and_malformed_per_muscle():
    c = _core(MIXED)
    assert c.offer_one(A, 2, 0.7, 5) is Verdict.ACCEPTED and c.held[A.value, 2] == 0.7
    assert c.offer_one(A, 2, 7.0, 6) is Verdict.CLAMPED and c.held[A.value, 2] == 1.0
    assert c.offer_one(E, 3, 6.0, 7) is Verdict.REJECTED_RANGE
    assert c.offer_one(E, 3, math.nan, 8) is Verdict.REJECTED_NONFINITE
    assert c.malformed(X, 1) is Verdict.REJECTED_MALFORMED
    assert c.malformed(X) is Verdict.REJECTED_MALFORMED
    assert c.rejected_malformed[X.value].tolist() == [1, 2, 1, 1]
    assert c.rejected()[E.value].tolist() == [0, 0, 0, 2]


def test_stale_follows_each_muscles_drive_and_timeout():
    c = _core({**MIXED, "stale_timeout_s": 0.1, "a.stale_timeout_s": 0.0})
    c.offer(E, [1.0, 1.0, 1.0, 1.0], 1)
    c.offer(X, [0.0, 0.0, 0.0, 0.0], 1)
    s = c.stale(1 + 200_000_000)
    assert s[E.value].tolist() == [False, True, False, False]     # c, d: displacement drive
    assert s[X.value].tolist() == [False, False, True, True]      # a: never stale
    assert not s[A.value].any()                                    # never received


def _applied_row(core, i):
    return core.applied[i].tolist()


@pytest.mark.parametrize("seed", [0, 1])
def test_one_muscle_group_equals_the_single_node_core(seed):
    rng = np.random.default_rng(seed)
    name = "M1_II_A1" if seed else "M2_II_B1"          # IDE on a form other tests derive too
    raw = {"form": name, "solver": "ide" if seed else "des", "force_limit": 100.0, "displacement_limit": 0.1}
    if seed:        # excitation -> first-order activation dynamics with a shape: the same bits in both cores
        raw |= {"activation_dynamics": "first_order", "activation_shape_factor": -1.5}
    single = MuscleCore(parse_params(raw), form(name))
    group = _core({"muscles": ["m"], **raw})
    for k in range(400):
        t = k * 1000
        for ch in Channel:
            if rng.random() < 0.3:
                v = float(rng.choice([rng.normal(0, 50), rng.uniform(-0.2, 0.2), rng.uniform(-0.5, 1.5), math.nan]))
                assert single.offer(ch, v, t) is group.offer(ch, [v], t)
        if k in (150, 300):
            d = Drive.DISPLACEMENT if k == 150 else Drive.FORCE
            single.request_drive(d)
            group.request_drive(0, d)
        if k == 250:
            single.request_reset()
            group.request_reset()
        single.step()
        out = single.out()
        group.step()
        assert np.array_equal(group.out(0), out)     # the scalar and the array input paths: the same bits
        assert group.applied[0].tolist() == single.applied.tolist()
    assert group.received[:, 0].tolist() == single.received
    assert group.rejected()[:, 0].tolist() == [a + b + c + d for a, b, c, d in
                                               zip(single.rejected_nonfinite, single.rejected_range,
                                                   single.rejected_malformed, single.rejected_mode, strict=True)]
    refused = Channel.ACTIVATION if seed else Channel.EXCITATION       # the input the dynamics mode refuses
    assert single.rejected_mode[refused.value] > 0 and sum(single.rejected_mode) == single.rejected_mode[refused.value]
    assert group.clamped[:, 0].tolist() == single.clamped and group.resets == single.resets == 1


def test_mixed_group_equals_independent_steppers_with_per_muscle_drive_and_reset():
    c = _core(MIXED)
    g = c.params
    steppers = [make_stepper(ch, s.params.solver, 1000.0) for ch, s in zip(c.chains, g.muscles, strict=False)]
    drives = [s.params.drive for s in g.muscles]
    rng = np.random.default_rng(3)
    for k in range(300):
        e, a, x = rng.normal(0, 3, 4), rng.uniform(0, 1, 4), rng.uniform(-0.01, 0.01, 4)
        c.offer(E, e, k)
        c.offer(A, a, k)
        c.offer(X, x, k)
        if k == 100:
            c.request_drive(0, Drive.DISPLACEMENT)
            drives[0] = Drive.DISPLACEMENT
        if k == 200:
            c.request_reset([1, 3])
            steppers[1].reset()
            steppers[3].reset()
        c.step()
        for i, st in enumerate(steppers):
            force = drives[i] is Drive.FORCE
            out = st.step(e[i] if force else 0.0, a[i], 0.0 if force else x[i], drives[i])
            np.testing.assert_allclose(c.out(i), out, rtol=1e-14, atol=1e-14 * (np.abs(out).max() + 1e-300))
            assert c.applied[i].tolist() == [e[i] if force else 0.0, a[i], 0.0 if force else x[i],
                                             0.0 if force else 1.0, float(st.steps), 0.0]
    b = c.batch
    assert b.steps.tolist() == [300, 100, 300, 100]
    np.testing.assert_array_equal(b.p_kurcz, [c.out(i)[3 * int(b.n[i])] for i in range(4)])


def test_a_non_finite_output_resets_only_that_muscle():
    c = _core(MIXED)
    c.offer(A, [1.0, 1.0, 1.0, 1.0], 1)
    for _ in range(5):
        c.step()
    b = c.batch
    real = b.step

    def poisoned(*args):
        real(*args)
        b.surface_v[b.offsets[2] + 1] = math.nan

    b.step = poisoned
    c.step()
    b.step = real
    assert c.model_faults.tolist() == [0, 0, 1, 0]
    assert b.steps.tolist() == [6, 6, 0, 6] and c.applied[2, 4] == 0.0
    assert np.all(np.isfinite(b.surface_v)) and b.p_kurcz[2] == 0.0
    c.step()
    assert b.steps.tolist() == [7, 7, 1, 7]


def test_the_tick_allocates_no_per_muscle_python_objects():
    """Guard against a Python loop over muscles creeping into step(): the tick of 200 muscles
    creates about as many objects as the tick of 2 (tracemalloc block count)."""
    import tracemalloc

    def blocks(m):
        c = _core({"muscles": [f"m{i}" for i in range(m)]})
        c.offer(A, np.full(m, 0.5), 1)
        c.step()
        tracemalloc.start()
        before = tracemalloc.take_snapshot()
        for _ in range(3):
            c.step()
        after = tracemalloc.take_snapshot()
        tracemalloc.stop()
        return sum(s.count_diff for s in after.compare_to(before, "filename") if "group_core" in str(s.traceback))

    assert blocks(200) <= blocks(2) + 2


def test_timed_array_commands_follow_each_muscles_own_jitter_buffer():
    """With an input_delay every array command is one sample of every muscle at its time: the
    applied inputs are those of one single-node TimedChannel per muscle fed the same samples
    (activation zero-order hold, insertion displacement first-order hold, bit for bit); a
    rejected entry repeats that muscle's last accepted value at the sample's time."""
    from muscle_ros.ros.engine.timed import Hold, TimedChannel

    ms = 1_000_000
    c = _core({**MIXED, "input_delay": 0.002})
    assert c.timed is not None and c.timed[X.value].delay_ns == 2 * ms
    per = {ch: [TimedChannel(h, 2 * ms, 0.0) for _ in range(4)] for ch, h in ((A, Hold.ZOH), (X, Hold.FOH))}
    rng = np.random.default_rng(3)
    last = {A: np.zeros(4), X: np.zeros(4)}
    t_cmd = 0
    for k in range(1, 200):
        tick = k * ms
        if k % 7 == 0 and k < 180:                       # a command every 7 ms, at its time
            t_cmd = tick - int(rng.integers(0, ms))
            for ch, scale in ((A, 1.0), (X, 0.05)):
                v = rng.uniform(0.0, scale, 4)
                if k == 70:
                    v[1] = math.nan                       # muscle b keeps its last accepted value
                c.offer(ch, v, tick, t_cmd)
                v = np.where(np.isfinite(v), v, last[ch])
                last[ch] = v
                for i in range(4):
                    per[ch][i].push(t_cmd, float(v[i]))
        c.step(tick)
        want_a = [per[A][i].at(tick) for i in range(4)]
        want_x = [per[X][i].at(tick) for i in range(4)]
        assert c.applied[:, 1].tolist() == want_a, k
        disp = c.drive == 1                               # x_0 commands reach the displacement-driven muscles
        assert c.applied[disp, 2].tolist() == [w for w, d in zip(want_x, disp, strict=True) if d], k
    assert c.timing(A) is not None and c.timing(A).samples == 25
    # a command whose apply time has passed (but newer than the one in force) is late: applied
    # from the next tick on, counted; one older than the command in force is obsolete
    c.offer(A, [0.9, 0.9, 0.9, 0.9], 300 * ms, 190 * ms)
    c.step(300 * ms)
    assert c.applied[:, 1].tolist() == [0.9] * 4 and c.timing(A).late == 1
    c.offer(A, [0.1, 0.1, 0.1, 0.1], 301 * ms, 100 * ms)
    c.step(301 * ms)
    assert c.applied[:, 1].tolist() == [0.9] * 4 and c.timing(A).late == 2


def test_no_input_delay_is_immediate():
    c = _core({**MIXED, "input_delay": 0.0})
    assert c.timed is None and c.timing(A) is None
    c.offer(A, [0.1, 0.2, 0.3, 0.4], 1, 10**12)          # a time far ahead: ignored
    c.step(5)
    assert c.applied[:, 1].tolist() == [0.1, 0.2, 0.3, 0.4]


def test_a_muscles_own_timed_samples_follow_its_own_path_and_leave_the_others_alone():
    """offer_one with a time (the single node, a per-muscle stamped topic) feeds the muscle's own
    jitter buffer: muscle a follows its own ramp exactly although its samples fall between the
    array commands' times, and muscle b's array-commanded ramp is the same bits as without them;
    an array command for a makes the array its source again."""
    ms = 1_000_000
    raw = {"muscles": ["a", "b"], "drive": "displacement", "input_delay": 0.003, "displacement_limit": 0.1}
    mixed, ref = _core(raw), _core(raw)
    xa, xb = [], []
    for k in range(80):
        t = 10**12 + k * ms
        arr = [0.0, k * 1e-4]                            # b: a ramp of 0.1 mm per ms, a: 0 by the arrays
        if k < 60:
            mixed.offer(X, arr, k, t)
            ref.offer(X, arr, k, t)
            # a's own samples, half a period later, a ramp of 0.2 mm per ms of its own
            assert mixed.offer_one(X, 0, (k + 0.5) * 2e-4, k, t + ms // 2) is Verdict.ACCEPTED
        elif k == 60:
            mixed.offer(X, [0.5e-3, 6e-3], k, t)
            ref.offer(X, [0.5e-3, 6e-3], k, t)
        mixed.step(t + ms // 4)
        ref.step(t + ms // 4)
        xa.append(mixed.applied[0, 2])
        xb.append((mixed.applied[1, 2], ref.applied[1, 2]))
    got, want = np.array(xb).T
    assert np.array_equal(got, want)                     # b: untouched by a's samples
    ramp = (np.arange(80) + 0.25 - 3) * 2e-4             # a's own line at tick - input_delay
    np.testing.assert_allclose(xa[4:60], ramp[4:60], rtol=1e-12)
    assert xa[-1] == 0.5e-3                               # commanded by the array again (held)
    assert mixed.timing(X).samples == 60 + 61 and mixed.timing(X).late == 0


def test_run_time_parameters_one_path_drive_and_limits_on_the_timeline_stale_timeout_at_once():
    """GroupCore.request_params (both nodes' parameter callback): the stale timeout is a threshold
    and applies at once (it was settable in one node kind and not the other); drive and limits
    wait for their time + input_delay like the commands."""
    from dataclasses import replace

    c = _core({**MIXED, "stale_timeout_s": 0.1, "input_delay": 0.002})
    c.offer(E, [1.0, 1.0, 1.0, 1.0], 1)
    old = c.params.muscles[1].params
    assert c.stale(1 + 200_000_000)[E.value, 1]
    c.request_params(1, old, replace(old, stale_timeout_s=0.0, drive=Drive.DISPLACEMENT, force_limit=7.0), 10**9)
    assert not c.stale(1 + 200_000_000)[E.value, 1]                    # at once
    c.step(10**9 + 1_000_000)
    assert c.drive_of(1) is Drive.FORCE and c.force_limit[1] == 100.0   # not yet: at t + 2 ms
    c.step(10**9 + 2_000_000)
    assert c.drive_of(1) is Drive.DISPLACEMENT and c.force_limit[1] == 7.0
