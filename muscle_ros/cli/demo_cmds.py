"""The demos: ``demo`` (the scenario over DDS, checked against the offline simulation),
``demo --closed-loop`` and ``demo --emg`` (thin: parse, call, exit code)."""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Any

from ..shutdown import StopRequest
from .bag_cmds import _domain_note, _domain_refused

__all__ = ["register"]


def _cmd_closed_loop(ns: argparse.Namespace) -> int:
    from dataclasses import replace
    from pathlib import Path

    from ..demo.elbow import load_config, plot_closed_loop, run_closed_loop

    out = Path(ns.out or f"muscle_ros_closed_loop_{time.strftime('%Y%m%d_%H%M%S')}")
    if (out / "bag").exists():
        print(f"muscle-ros demo: {out / 'bag'} exists; choose another --out", file=sys.stderr)
        return 2
    cfg = load_config()
    if ns.duration:
        cfg = replace(cfg, duration_s=ns.duration)
    try:
        bag = run_closed_loop(out, cfg)
    except RuntimeError as exc:
        print(f"muscle-ros demo: {exc}", file=sys.stderr)
        return 1
    png = plot_closed_loop(bag, out / "closed_loop.png")
    print(f"bag:  {bag}\nplot: {png}")
    return 0


def _cmd_demo(ns: argparse.Namespace) -> int:
    from pathlib import Path

    if ns.closed_loop:
        return _cmd_closed_loop(ns)
    if ns.emg:
        from ..demo.emg_run import emg_demo_command

        return 2 if _domain_refused() else emg_demo_command(ns.out, ns.form, ns.rate, StopRequest(),
                                                            tuple(getattr(ns, "ros_args", ())))

    from ..model import Scenario, chain_from_dict
    from ..recording import BagReader
    from ..recording.node_record import json_value
    from ..resim.single import load_comparison
    from ..resim.plots import plot_bag_comparison
    from ..demo.scenario_run import DEMO_NAMESPACE, DEMO_NODE, DemoConfig, run_demo
    from ..demo.check import check_demo

    out = Path(ns.out or f"muscle_ros_demo_{time.strftime('%Y%m%d_%H%M%S')}")
    bag = out / "bag"
    if bag.exists():
        print(f"muscle-ros demo: {bag} exists; choose another --out", file=sys.stderr)
        return 2
    try:
        samples = Scenario.load(ns.scenario).sample(ns.rate)
    except (ValueError, OSError) as exc:
        print(f"muscle-ros demo: {exc}", file=sys.stderr)
        return 2
    out.mkdir(parents=True, exist_ok=True)
    stop = StopRequest()
    if _domain_refused():
        return 2
    cfg = DemoConfig(out=out, form=ns.form, solver=ns.solver, rate_hz=ns.rate)
    print(f"starting the muscle node {DEMO_NAMESPACE}/{DEMO_NODE} ({ns.form}, {ns.solver}, {ns.rate:g} Hz, "
          f"{_domain_note()}), log {cfg.log}", flush=True)
    print(f"driving it through '{ns.scenario}' ({samples.steps} steps, {samples.steps / ns.rate:g} s) "
          "over DDS ...", flush=True)
    run = run_demo(cfg, samples, stop, tuple(getattr(ns, "ros_args", ())))
    if run.error:
        print(f"muscle-ros demo: {run.error}", file=sys.stderr)
    if not run.ok:
        print(f"muscle-ros demo: the node exited with {run.node_exit_code}; see {cfg.log}", file=sys.stderr)
        return 1
    comparison = load_comparison(bag)
    result = comparison.to_json()
    check = check_demo(comparison, samples, chain_from_dict(json_value(BagReader(bag).metadata["muscle_ros"], "chain")),
                       ns.solver, run.skipped, run.late_ends)
    result["sanity"] = {**check.to_json(), "sender_skipped": [list(r) for r in run.skipped],
                        "sender_late_ends": list(run.late_ends), "input_delay_s": cfg.input_delay_s}
    png = plot_bag_comparison(comparison, out / "comparison.png")
    (out / "comparison.json").write_text(json.dumps(result, indent=2))
    if ns.json:
        print(json.dumps(result, indent=2))
    else:
        d = result["des_vs_ide"]
        print(f"recorded {result['steps']} steps ({result['duration_s']:.2f} s, {result['resets']} resets, "
              f"{result['missing_steps']} missing); re-simulation with the node's solver differs by "
              f"{result[result['recorded_solver'] + '_vs_recorded']['p_kurcz']['max_abs']:.1e} N")
        print(f"DES vs IDE: max |dP_kurcz| {d['p_kurcz']['max_abs']:.2e} N, max |dx| {d['x']['max_abs']:.2e} m, "
              f"max static rel. error {result['max_static_rel_error_percent']:.2e} %")
    if not ns.json:
        parts = ", ".join(f"{p.name} {p.ticks_live}/{p.ticks_expected} ticks, {p.max_force_dev_n:.1e} N"
                          for p in check.parts)
        print(f"live run vs the offline scenario: max |P_kurcz| {check.max_abs_p_kurcz_n:.2f} N; "
              f"per part (ticks live/scenario, max |dP_kurcz| outside +-5 ms of input changes): {parts}")
    skipped = samples.steps - run.steps_sent
    if skipped > 0:
        print(f"WARNING: the controller (this process) fell behind and skipped {skipped} of {samples.steps} "
              "samples to stay in real time (its sleeps overshot: a loaded machine, or a Python timer's "
              "jitter); the node held or interpolated across them")
    for line in check.warnings + check.problems:
        print(f"WARNING: {line}")
    print(f"bag:        {bag}")
    print(f"plot:       {png}")
    print(f"comparison: {out / 'comparison.json'}")
    if not check.ok:
        print("muscle-ros demo: the live run is not the scenario (see the WARNING lines)", file=sys.stderr)
        return 1
    return 0


def register(sub: Any) -> None:
    p = sub.add_parser("demo", help="run a muscle node through a scenario over DDS, record it, compare DES/IDE, plot")
    p.add_argument("--out", default=None, help="output directory (default ./muscle_ros_demo_<time>)")
    p.add_argument("--form", default="M1_I_A1")
    p.add_argument("--solver", default="des", choices=["des", "ide"], help="the live node's solver")
    p.add_argument("--scenario", default="complex", help="scenario name or YAML (default complex)")
    p.add_argument("--rate", type=float, default=1000.0, help="node and controller rate [Hz]")
    p.add_argument("--json", action="store_true", help="print the comparison as JSON")
    p.add_argument("--closed-loop", action="store_true",
                   help="instead: an elbow plant and a biceps/triceps pair in a closed loop "
                        "(config/elbow_closed_loop.yaml)")
    p.add_argument("--duration", type=float, default=None, help="closed loop: seconds (default from the config)")
    p.add_argument("--emg", action="store_true",
                   help="instead: a synthetic, seeded EMG burst pattern drives an isometric muscle through its "
                        "EMG envelope and activation dynamics (muscle_ros/demo/emg_run.py)")
    p.set_defaults(func=_cmd_demo)
