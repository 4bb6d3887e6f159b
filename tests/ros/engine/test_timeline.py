"""Events on the commands' timeline: a reset, a drive change and new limits take effect at their
time + input_delay, in order with the commands sent before them, in both cores alike.  Pure."""

from __future__ import annotations

import numpy as np
import pytest

from muscle_ros.model import Drive, form
from muscle_ros.ros.engine.core import Channel, MuscleCore
from muscle_ros.ros.engine.group_core import GroupCore
from muscle_ros.ros.engine.group_params import parse_group
from muscle_ros.ros.engine.params import parse_params
from muscle_ros.ros.engine.timeline import EventKind, Timeline

MS = 1_000_000
T0 = 1_700_000_000 * 10**9 + 250_000       # ticks at T0 + k ms; commands at T0 + k ms - 0.25 ms


def test_timeline_orders_events_and_applies_them_at_time_plus_delay():
    tl: Timeline[int] = Timeline(2 * MS)
    tl.put(EventKind.RESET, 1, T0)
    tl.put(EventKind.DRIVE, 2, T0 + MS)
    assert tl.due(T0 + MS) == []
    assert [e.payload for e in tl.due(T0 + 2 * MS)] == [1]
    tl.put(EventKind.LIMITS, 3, T0)                    # the clock went back: not before the earlier event
    assert [e.payload for e in tl.due(T0 + 3 * MS)] == [2, 3]
    now: Timeline[int] = Timeline(0)                   # no input delay: at the next tick
    now.put(EventKind.RESET, 4, T0 + 10 * MS)
    assert [e.payload for e in now.due(T0)] == [4] and len(now) == 0
    with pytest.raises(ValueError):
        Timeline(-1)


def _cores(delay: float):
    raw = {"drive": "force", "input_delay": delay}
    single = MuscleCore(parse_params(raw), form("M1_I_A1"))
    group = GroupCore(parse_group({"muscles": ["m"], **raw}), [form("M1_I_A1")])
    return single, group


def _run(single: MuscleCore, group: GroupCore, events: dict[int, list[tuple[str, object]]], n: int = 60):
    """Commands every 1 ms (time T0 + k ms - 0.25 ms): P_zew = k/10 N, x_0 = k/1000 mm, a = 1;
    at index k the listed events are requested with the same time as that command."""
    rows_s, rows_g, out_s, out_g = [], [], [], []
    for k in range(n):
        t = T0 + k * MS - 250_000
        for ch, v in ((Channel.EXTERNAL_FORCE, k / 10), (Channel.ACTIVATION, 1.0),
                      (Channel.INSERTION_DISPLACEMENT, k * 1e-6 if k != 36 else float("nan"))):
            # (sample 36 of x_0, in displacement drive, is rejected: both cores repeat the last
            # accepted value at its time)
            single.offer(ch, v, t, t)
            group.offer(ch, [v], t, t)
        for what, arg in events.get(k, []):
            if what == "reset":
                single.request_reset(t)
                group.request_reset(time_ns=t)
            elif what == "drive":
                single.request_drive(arg, t)            # type: ignore[arg-type]
                group.request_drive(0, arg, t)          # type: ignore[arg-type]
            else:
                single.request_limits(*arg, t)          # type: ignore[misc]
                group.request_limits(0, *arg, t)        # type: ignore[misc]
        tick = T0 + k * MS
        single.step(tick)
        out_s.append(single.out())
        group.step(tick)
        out_g.append(group.out(0))
        rows_s.append(single.applied.copy())
        rows_g.append(group.applied[0].copy())
    return np.array(rows_s), np.array(rows_g), np.array(out_s), np.array(out_g)


def test_a_reset_and_a_drive_change_land_with_the_commands_of_their_time():
    single, group = _cores(0.002)
    events = {20: [("reset", None)], 30: [("drive", Drive.DISPLACEMENT)], 45: [("drive", Drive.FORCE), ("reset", None)]}
    a_s, a_g, o_s, o_g = _run(single, group, events)
    assert np.array_equal(a_s, a_g) and np.array_equal(o_s, o_g)     # one behaviour in both cores
    step, drive, p_zew, x_cmd = a_s[:, 4], a_s[:, 3], a_s[:, 0], a_s[:, 2]
    # the command of time T0 + k ms - 0.25 ms is applied at tick k + 2 (2 ms input delay) ...
    assert p_zew[25] == pytest.approx(23 / 10)
    # ... and so is an event requested with it: the reset of index 20 at tick 22, with command 20
    assert step[21] == 22 and step[22] == 1
    assert p_zew[22] == pytest.approx(20 / 10)
    # the drive change of index 30 at tick 32, with x_0 command 30 (not a tick earlier or later)
    assert list(drive[30:34]) == [0.0, 0.0, 1.0, 1.0]
    assert x_cmd[32] == pytest.approx(30.25e-6)   # FOH at T0 + 30 ms between commands 30, 31
    assert p_zew[31] == pytest.approx(29 / 10) and p_zew[32] == 0.0
    assert list(drive[46:49]) == [1.0, 0.0, 0.0] and step[47] == 1
    assert single.resets == group.resets == 2


def test_without_input_delay_events_apply_at_the_next_tick():
    single, group = _cores(0.0)
    a_s, a_g, _, _ = _run(single, group, {10: [("reset", None), ("drive", Drive.DISPLACEMENT)]}, n=20)
    assert np.array_equal(a_s, a_g)
    assert a_s[9, 4] == 10 and a_s[10, 4] == 1 and a_s[10, 3] == 1.0 and a_s[9, 3] == 0.0


def test_new_limits_apply_at_their_time_and_bound_what_exceeds_them():
    """force_limit lowered to 1.5 N with command 20 (P_zew 2.0 N): applied from tick 22, when the
    commands 20..22 accepted under the old limit are still pending: they, and the 2.2 N held after
    them while the later commands are rejected on arrival, are applied at the limit, counted."""
    single, group = _cores(0.002)
    a_s, a_g, _, _ = _run(single, group, {20: [("limits", (1.5, 0.05))]}, n=40)
    assert np.array_equal(a_s, a_g)
    p_zew = a_s[:, 0]
    assert p_zew[21] == pytest.approx(1.9)
    assert np.all(p_zew[22:] == 1.5)
    assert single.force_limit == 1.5 and group.force_limit[0] == 1.5
    assert single.applied_limited[0] == int(group.applied_limited[0, 0]) == 40 - 22
    assert single.counters(Channel.EXTERNAL_FORCE).rejected_range == 40 - 23
