"""The group node's diagnostics: one status for the group, one per muscle (pure over the node's state).

Group status ``<node fqn>: muscle group``: loop figures (as a single node) and totals.
Muscle status ``<namespace>/<muscle>: muscle`` (the name a single node of that muscle
would have), hardware_id = form: solver, drive, per-input counters, model faults, staleness.
Levels come from ``diagnostics.assess``, the single node's rules.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from .command_watch import diagnostic_values
from ..engine.channels import Channel
from ..runtime.background import Steps, drain
from .diag_cdr import ColumnStatuses, RawStatus
from .diagnostics import HealthInputs, assess, format_value, loop_figures, raw_status
from .node_inputs import JOINT_STATES

__all__ = ["group_statuses", "group_statuses_steps"]


def group_statuses(node: Any, rec_err: str, wrong_type_publishers: int) -> tuple[RawStatus, ColumnStatuses]:
    """The group's status (row) and the muscles' statuses (by columns, for ``diagnostic_array_cdr``)."""
    return drain(group_statuses_steps(node, rec_err, wrong_type_publishers))


def group_statuses_steps(node: Any, rec_err: str,
                         wrong_type_publishers: int) -> Steps[tuple[RawStatus, ColumnStatuses]]:
    """``group_statuses`` in steps (diag_cdr.Steps): one muscle column a step.  The figures are
    read in the first three steps (the window and the counters first, the muscles' arrays copied
    before their columns are built), so a report is of one moment to within a few ticks, whatever
    runs between the later steps."""
    core, loop, g = node.core, node.loop, node.gparams
    b = core.batch
    w = loop.stats.window()
    rejected = core.rejected()                     # (3, m)
    rej_m = rejected.sum(axis=0)
    now = {"overruns": loop.stats.overruns, "skipped": loop.scheduler.skipped, "ticks": loop.stats.count,
           "rejected": rej_m.copy(), "faults": core.model_faults.copy()}
    last = node._diag_last or {"overruns": 0, "skipped": 0, "ticks": 0, "rejected": np.zeros_like(rej_m),
                               "faults": np.zeros_like(core.model_faults)}
    node._diag_last = now
    d_over, d_skip = now["overruns"] - last["overruns"], now["skipped"] - last["skipped"]
    clock_problem = node._loop_window(now["ticks"] - last["ticks"], d_skip, d_over)   # as the single node
    d_rej, d_faults = now["rejected"] - last["rejected"], now["faults"] - last["faults"]
    yield
    stale = core.stale(time.monotonic_ns())        # (3, m)
    jn = core.joints
    is_joint = np.zeros(g.m, dtype=bool)
    if jn is not None:
        is_joint[jn.index] = True
    disp = Channel.INSERTION_DISPLACEMENT.value

    def topics(mask: Any) -> tuple[str, ...]:          # mask: (3,) or (3, m) stale flags
        out = []
        for c in Channel:
            row = mask[c.value]
            if c.value == disp and np.ndim(row) and np.any(row & is_joint):
                out.append(JOINT_STATES)
                row = row & ~is_joint
            if np.any(row):
                out.append(c.topic)
        return tuple(out)

    stale_topics = topics(stale)
    strangers, command = diagnostic_values(node.command_watch)
    health = assess(HealthInputs(g.node.rate_hz, w, d_over, d_skip, int(d_rej.sum()), stale_topics,
                                 wrong_type_publishers, rec_err, int(d_faults.sum()), clock_problem,
                                 strangers))
    values: dict[str, object] = {
        "muscles": g.m,
        "points": int(b.offsets[-1]),
        **loop_figures(g.node.rate_hz, w, loop),
        **node._clock_values(),
        "rejected_inputs": int(rejected.sum()),
        "clamped_inputs": core.total_clamped(),
        "stale_inputs": int(stale.sum()),
        "stale_topics": ",".join(stale_topics),
        "wrong_type_publishers": wrong_type_publishers,
        "model_faults": int(core.model_faults.sum()),
        "resets": core.resets,
        "loop": loop.kind.value,
        "realtime_priority": loop.realtime_priority,
        "realtime_dropped": loop.demoted_count,
        "cpu_dma_latency_us": loop.cpu_latency_us,
        "per_muscle_topics": g.per_muscle_topics,
        "record": g.node.record,
        "recording_error": rec_err,
        "diagnostics_skipped": node._reports_skipped,   # reports not started: the previous one was pending
        **command,
    }
    for c in Channel:
        values[f"{c.topic}.messages"] = int(core.messages[c.value])
        values[f"{c.topic}.wrong_length"] = int(core.messages_wrong_length[c.value])
        values[f"{c.topic}.applied_limited"] = int(core.applied_limited[c.value].sum())
        timing = core.timing(c)
        if timing is not None:
            values[f"{c.topic}.late"] = timing.late
            values[f"{c.topic}.underruns"] = timing.underruns
    emg = getattr(node, "emg", None)
    if emg is not None:
        from .emg_topics import emg_values

        values.update(emg_values(emg))
    if jn is not None:
        values["joints"] = ",".join(jn.joints)
        values["joint_states.missing_joint"] = int(core.missing_joint.sum())
        values["joint_states.late"] = jn.late()
        values["joint_states.skewed"] = int(core.rejected_skewed[disp, jn.index].sum())
        for j, name in enumerate(jn.joints):
            values[f"{name}.angle_rad"] = float(jn.q_joint[j])
            values[f"{name}.torque_nm"] = float(jn.torque[j])
    fqn = node.get_fully_qualified_name()
    group = raw_status(f"{fqn}: muscle group", f"{g.m} muscles", health, values)
    yield
    muscles = yield from _muscle_columns(node, w, d_over, d_skip, d_rej, d_faults, clock_problem, rec_err,
                                         rejected, rej_m, stale, is_joint)
    return group, muscles


def _ints(a: Any) -> list[str]:
    """An integer array's values as decimal strings (numpy's conversion, no Python int per value)."""
    return np.asarray(a, dtype=np.int64).astype(str).tolist()


def _muscle_columns(node: Any, w: Any, d_over: int, d_skip: int, d_rej: Any, d_faults: Any, clock_problem: str,
                    rec_err: str, rejected: Any, rej_m: Any, stale: Any, is_joint: Any) -> Steps[ColumnStatuses]:
    """One status per muscle, by columns: the values of all muscles of a key at once (a column a step;
    the arrays are copied before the first column, so every column is of the same moment)."""
    core, g = node.core, node.gparams
    b, jn, m = core.batch, core.joints, g.m
    fqn = node.get_fully_qualified_name()
    ns = node.get_namespace().rstrip("/")
    disp = Channel.INSERTION_DISPLACEMENT.value
    forms = [c.name for c in node.chains]
    # stale inputs per muscle (rare: only muscles with any stale input get a Python tuple)
    st_i: list[tuple[str, ...]] = [()] * m
    for i in np.flatnonzero(stale.any(axis=0)):
        st_i[i] = tuple((JOINT_STATES if is_joint[i] and c.value == disp else c.topic)
                        for c in Channel if stale[c.value, i])
    # health: every muscle without its own trouble shares the group-wide verdict
    rate = g.node.rate_hz
    clean = assess(HealthInputs(rate, w, d_over, d_skip, 0, (), 0, rec_err, 0, clock_problem))
    levels, messages = [clean.level] * m, [clean.message] * m
    for i in np.flatnonzero((d_rej != 0) | (d_faults != 0) | stale.any(axis=0)):
        h = assess(HealthInputs(rate, w, d_over, d_skip, int(d_rej[i]), st_i[i], 0, rec_err, int(d_faults[i]),
                                clock_problem))
        levels[i], messages[i] = h.level, h.message
    yield
    drives = ["force" if d == 0 else "displacement" for d in core.drive.tolist()]
    # the moment of the report: the counters as they are now (the loop goes on between the steps)
    counts = {name: np.array(getattr(core, name)) for name in (
        "received", "rejected_nonfinite", "rejected_range", "rejected_length", "clamped", "applied_limited",
        "rejected_mode", "model_faults")}
    times = b.time.tolist()          # rejected and rej_m: the caller's own arrays, computed for this report
    specs: list[tuple[str, Callable[[], Sequence[str | None]]]] = [
        ("group", lambda: [fqn] * m),
        ("index", lambda: _ints(np.arange(m))),
        ("form", lambda: forms),
        ("solver", lambda: [s.params.solver.value for s in g.muscles]),
        ("drive", lambda: drives),
        ("points", lambda: _ints(b.n)),
        ("rate_hz_achieved", lambda: [format_value(w.rate_hz)] * m),
        ("model_time_s", lambda: [f"{t:.6g}" for t in times]),
        ("rejected_inputs", lambda: _ints(rej_m)),
        ("clamped_inputs", lambda: _ints(counts["clamped"].sum(axis=0))),
        ("stale_inputs", lambda: [str(len(t)) for t in st_i]),
        ("stale_topics", lambda: [",".join(t) for t in st_i]),
        ("model_faults", lambda: _ints(counts["model_faults"])),
        ("activation_dynamics", lambda: [s.params.activation_dynamics.value for s in g.muscles]),
    ]
    for c in Channel:
        k, t = c.value, c.topic
        specs += [(f"{t}.received", lambda k=k: _ints(counts["received"][k])),
                  (f"{t}.rejected", lambda k=k: _ints(rejected[k])),
                  *((f"{t}.{name}", lambda k=k, name=name: _ints(counts[name][k])) for name in (
                      "rejected_nonfinite", "rejected_range", "rejected_length", "clamped", "applied_limited")),
                  (f"{t}.rejected_dynamics", lambda k=k: _ints(counts["rejected_mode"][k]))]
    if jn is not None:                            # the joint keys, for the joint-space muscles only
        idx = jn.index.tolist()

        def joint_col(vals: list[str]) -> list[str | None]:
            col: list[str | None] = [None] * m
            for i, v in zip(idx, vals, strict=True):
                col[i] = v
            return col

        missing, skewed = _ints(core.missing_joint[jn.index]), _ints(core.rejected_skewed[disp, jn.index])
        q, r, tau = jn.q.tolist(), jn.r.tolist(), jn.tau.tolist()
        specs += [("joint", lambda: joint_col([jn.joints[j] for j in jn.joint_of.tolist()])),
                  ("joint_states.missing_joint", lambda: joint_col(missing)),
                  ("joint_states.skewed", lambda: joint_col(skewed)),
                  ("joint_angle_rad", lambda: joint_col([f"{v:.6g}" for v in q])),
                  ("moment_arm_m", lambda: joint_col([f"{v:.6g}" for v in r])),
                  ("joint_moment_nm", lambda: joint_col([f"{v:.6g}" for v in tau]))]
    cols: dict[str, Sequence[str | None]] = {}
    for key, make in specs:
        cols[key] = make()
        yield
    names = [f"{ns}/{s.name}: muscle" for s in g.muscles]
    return ColumnStatuses(levels, names, messages, forms, tuple(cols), tuple(cols.values()))
