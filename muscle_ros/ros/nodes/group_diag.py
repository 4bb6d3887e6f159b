"""The group node's diagnostics: one status for the group, one per muscle (pure over the node's state).

Group status ``<node fqn>: muscle group``: loop figures (as a single node) and totals.
Muscle status ``<namespace>/<muscle>: muscle`` (the name a single node of that muscle
would have), hardware_id = form: solver, drive, per-input counters, model faults, staleness.
Levels come from ``diagnostics.assess``, the single node's rules.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from .command_watch import diagnostic_values
from ..engine.channels import Channel
from .diag_cdr import RawStatus
from .diagnostics import HealthInputs, assess, loop_figures, raw_status
from .node_inputs import JOINT_STATES

__all__ = ["group_statuses"]


def group_statuses(node: Any, rec_err: str, wrong_type_publishers: int) -> list[RawStatus]:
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
        "cpu_dma_latency_us": loop.cpu_latency_us,
        "per_muscle_topics": g.per_muscle_topics,
        "record": g.node.record,
        "recording_error": rec_err,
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
    col = {int(i): c for c, i in enumerate(jn.index)} if jn is not None else {}
    fqn = node.get_fully_qualified_name()
    out = [raw_status(f"{fqn}: muscle group", f"{g.m} muscles", health, values)]
    ns = node.get_namespace().rstrip("/")
    model_time = b.time                       # one array (BatchStepper.time is computed when read)
    for i, s in enumerate(g.muscles):
        st_i = tuple((JOINT_STATES if is_joint[i] and c.value == disp else c.topic)
                     for c in Channel if stale[c.value, i])
        h = assess(HealthInputs(g.node.rate_hz, w, d_over, d_skip, int(d_rej[i]), st_i, 0, rec_err,
                                int(d_faults[i]), clock_problem))
        v: dict[str, object] = {
            "group": fqn,
            "index": i,
            "form": node.chains[i].name,
            "solver": s.params.solver.value,
            "drive": core.drive_of(i).value,
            "points": int(b.n[i]),
            "rate_hz_achieved": w.rate_hz,
            "model_time_s": float(model_time[i]),
            "rejected_inputs": int(rej_m[i]),
            "clamped_inputs": int(core.clamped[:, i].sum()),
            "stale_inputs": len(st_i),
            "stale_topics": ",".join(st_i),
            "model_faults": int(core.model_faults[i]),
            "activation_dynamics": s.params.activation_dynamics.value,
        }
        for c in Channel:
            k = c.value
            v[f"{c.topic}.received"] = int(core.received[k, i])
            v[f"{c.topic}.rejected"] = int(rejected[k, i])
            v[f"{c.topic}.rejected_nonfinite"] = int(core.rejected_nonfinite[k, i])
            v[f"{c.topic}.rejected_range"] = int(core.rejected_range[k, i])
            v[f"{c.topic}.rejected_length"] = int(core.rejected_length[k, i])
            v[f"{c.topic}.clamped"] = int(core.clamped[k, i])
            v[f"{c.topic}.applied_limited"] = int(core.applied_limited[k, i])
            v[f"{c.topic}.rejected_dynamics"] = int(core.rejected_mode[k, i])
        if i in col:
            k = col[i]
            v["joint"] = jn.joints[int(jn.joint_of[k])]
            v["joint_states.missing_joint"] = int(core.missing_joint[i])
            v["joint_states.skewed"] = int(core.rejected_skewed[disp, i])
            v["joint_angle_rad"] = float(jn.q[k])
            v["moment_arm_m"] = float(jn.r[k])
            v["joint_moment_nm"] = float(jn.tau[k])
        out.append(raw_status(f"{ns}/{s.name}: muscle", node.chains[i].name, h, v))
    return out
