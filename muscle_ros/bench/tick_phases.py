"""CPU cost of each phase of the group node's tick, measured on a copy of the tick
(``MuscleGroupNode._tick`` and its input callback) outside ROS, for docs/performance.md.

``python -m muscle_ros.bench.tick_phases 100 700``: per size, the group of ``bench-node
--group`` (forms cycling over the 54, every 4th IDE, every 3rd displaced), one tick =

- inputs: per array input (external_force, activation, insertion_displacement) one message as
  the node gets it from DDS: its ``data`` read from the CDR bytes (``ros.fast_cdr``), then
  ``GroupCore.offer`` (validation, held values, the input_delay buffer); the DDS take itself is
  not in it (see the profile);
- step: ``GroupCore.step`` (inputs at the tick, limits, ``BatchStepper.step``, finiteness);
- outputs: stamps and copies into the pre-serialized messages, ``data()`` of each (no
  publish: that needs DDS, see the profile);
- recording: ``BagWriter.write`` of the four outputs (zstd, as the node's ``record``), and
  the writer thread's compression and writing (the bag is closed inside the timing).

The phases run in order in every tick (inputs stamped half a period before it, as
arriving between ticks), each timed with ``time.thread_time`` (this thread's CPU time);
the bag writer's thread (compression and writing, finished by closing the bag at the end of
each run) counts to recording as the process's CPU time minus this thread's; best and median over ``runs`` runs of
``ticks`` ticks.
"""

from __future__ import annotations

import gc
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["phase_costs", "main"]


def _raw(m: int) -> dict[str, Any]:
    from .group import bench_muscles

    raw: dict[str, Any] = {"muscles": [f"m{i}" for i in range(m)], "stale_timeout_s": 1.0}
    for i, mp in enumerate(bench_muscles(m)):
        raw.update({f"m{i}.{key}": value for key, value in mp.items()})
    return raw


def phase_costs(m: int, ticks: int = 400, runs: int = 5, record: bool = True) -> dict[str, Any]:
    """µs per tick of each phase for a group of ``m`` muscles (best / median of ``runs``);
    ``record``: False leaves the recording phase out (the node's default, no ``record``)."""
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from ..recording import BagWriter
    from ..ros.nodes.fast_cdr import multiarray_data
    from ..ros.engine.channels import Channel
    from ..ros.engine.group_core import APPLIED_NAMES, GroupCore
    from ..ros.engine.group_params import build_chains, parse_group
    from ..ros.engine.buffers import float_view
    from ..ros.nodes.preserialized import PreSerialized

    g = parse_group(_raw(m))
    core = GroupCore(g, build_chains(g))
    b = core.batch
    names = list(g.names)
    msgs = [JointState() for _ in range(4)]
    total = int(b.offsets[-1])
    msgs[0].name, msgs[1].name = names, names
    msgs[2].name = [f"{nm}/x{j}" for nm, n in zip(names, b.n, strict=True) for j in range(int(n))]
    msgs[3].name = [f"{nm}/{f}" for nm in names for f in APPLIED_NAMES]
    msgs[0].position = msgs[0].velocity = msgs[0].effort = [0.0] * m
    msgs[1].effort = [0.0] * m
    msgs[2].position = msgs[2].velocity = msgs[2].effort = [0.0] * total
    msgs[3].position = [0.0] * (m * len(APPLIED_NAMES))
    pv = ("position", "velocity", "effort")
    ser = (PreSerialized(msgs[0], pv), PreSerialized(msgs[1], ("effort",)), PreSerialized(msgs[2], pv),
           PreSerialized(msgs[3], ("position",)))
    copies = ((ser[0].views["position"], float_view(b.x0)), (ser[0].views["velocity"], float_view(b.v0)),
              (ser[0].views["effort"], float_view(b.p_kurcz)), (ser[1].views["effort"], float_view(b.f_origin)),
              (ser[2].views["position"], float_view(b.surface_x)), (ser[2].views["velocity"], float_view(b.surface_v)),
              (ser[2].views["effort"], float_view(b.surface_f)),
              (ser[3].views["position"], float_view(core.applied.reshape(-1))))
    inputs = [(ch, serialize_message(Float64MultiArray(data=np.full(m, v).tolist())))
              for ch, v in ((Channel.EXTERNAL_FORCE, 1.0), (Channel.ACTIVATION, 0.5),
                            (Channel.INSERTION_DISPLACEMENT, 0.0))]
    tmp = Path(tempfile.mkdtemp(prefix="tick_phases_"))
    topics = ["state", "origin_force", "surface_points", "applied_input"]
    bags = iter(range(10**6))

    def new_writer() -> Any:
        w = BagWriter(tmp / f"bag{next(bags)}", compression="zstd")
        for t in topics:
            w.add_topic(f"/g/muscles/{t}", "sensor_msgs/msg/JointState", qos=[])
        return w

    writer = [new_writer()]
    clock = [1_000_000_000_000]

    def tick(acc: list[float]) -> None:
        """The node's tick (its input callbacks first), each phase timed."""
        pt = time.thread_time
        t0 = pt()
        got = [(ch, multiarray_data(data)) for ch, data in inputs]       # the node's decoder (fast_cdr)
        t1 = pt()
        now = time.monotonic_ns()
        for ch, values in got:
            core.offer(ch, values, now, clock[0] - 500_000)
        t2 = pt()
        clock[0] += 1_000_000
        core.step(clock[0])
        t3 = pt()
        sec, nanosec = divmod(clock[0], 1_000_000_000)
        for ps in ser:
            ps.set_stamp(sec, nanosec)
        for dst, src in copies:
            dst[:] = src
        datas = [ps.data() for ps in ser]
        t4 = pt()
        if record:
            t = time.time_ns()
            w = writer[0]
            for data, name in zip(datas, topics, strict=True):
                w.write(f"/g/muscles/{name}", data, t, clock[0])
        t5 = pt()
        for k, dt in enumerate((t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4)):
            acc[k] += dt

    names_ = ("inputs: deserialize x3", "inputs: offer x3", "step", "outputs", "recording")
    per: dict[str, list[float]] = {k: [] for k in names_}
    gc.disable()
    try:
        for _ in range(runs):
            acc = [0.0] * len(names_)
            p0, th0 = time.process_time(), time.thread_time()
            for _ in range(ticks):
                tick(acc)
            writer[0].close()                 # the writer thread's compression and writing, all of it
            # the other threads' CPU time over the run (the bag writer's) counts to recording (not
            # recording: none, whatever else this process runs beside it)
            if record:
                acc[-1] += (time.process_time() - p0) - (time.thread_time() - th0)
            writer[0] = new_writer()
            for k, name in enumerate(names_):
                per[name].append(acc[k] / ticks * 1e6)
    finally:
        gc.enable()
        writer[0].close()
    sizes = {"input message bytes": len(inputs[0][1]), "surface_points bytes": len(ser[2].data()),
             "applied_input bytes": len(ser[3].data())}
    return {"muscles": m, "points": total, **sizes,
            "us": {k: {"best": min(v), "median": statistics.median(v)} for k, v in per.items()}}


def main(argv: list[str] | None = None) -> int:
    """``[--no-record] N...``"""
    args = list(argv if argv is not None else sys.argv[1:])
    record = "--no-record" not in args
    sizes = [int(a) for a in args if a != "--no-record"] or [100, 700]
    print(f"load average {os.getloadavg()[0]:.2f}; CPU µs per tick, best / median of 5 runs of 400 ticks"
          + ("" if record else "; not recording"))
    for m in sizes:
        r = phase_costs(m, record=record)
        cells = ", ".join(f"{k} {v['best']:.0f} / {v['median']:.0f}" for k, v in r["us"].items() if record
                          or k != "recording")
        print(f"{m} muscles ({r['points']} points; input {r['input message bytes']} B, surface_points "
              f"{r['surface_points bytes']} B, applied_input {r['applied_input bytes']} B): {cells}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
