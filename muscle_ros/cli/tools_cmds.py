"""Measurement sub-commands of muscle_ros.tools: ``bench-ramp``."""

from __future__ import annotations

import argparse
import json
import os
import sys
from typing import Any

__all__ = ["register"]


def _cmd_bench_ramp(ns: argparse.Namespace) -> int:
    from ..bench.ramp import RampConfig, format_result, result_dict, run_ramp

    results = []
    domain = ns.domain if ns.domain is not None else int(os.environ.get("ROS_DOMAIN_ID", "0"))
    for rate in ns.sender_rate:
        for stamped in ((False, True) if ns.both else (ns.stamped,)):
            for _ in range(ns.runs):
                cfg = RampConfig(sender_hz=rate, stamped=stamped, input_delay=ns.input_delay,
                                 dejitter=not ns.no_dejitter, rate_hz=ns.rate, form=ns.form, domain_id=domain)
                try:
                    r = run_ramp(cfg, ns.out)
                except (RuntimeError, TimeoutError) as exc:
                    print(f"muscle-ros bench-ramp: {exc}", file=sys.stderr)
                    return 1
                results.append(r)
                print(format_result(r), flush=True)
    if ns.json:
        with open(ns.json, "w") as fh:
            json.dump([result_dict(r) for r in results], fh, indent=2)
    return 0


def register(sub: Any) -> None:
    p = sub.add_parser("bench-ramp", help="stream the isokinetic ramp to a live node and compare with the ideal ramp")
    p.add_argument("--sender-rate", type=float, nargs="+", default=[1000.0], metavar="HZ",
                   help="controller rate(s) [Hz] (default 1000)")
    p.add_argument("--stamped", action="store_true", help="stream insertion_displacement_stamped (PointStamped)")
    p.add_argument("--both", action="store_true", help="run unstamped and stamped")
    p.add_argument("--input-delay", default="auto", help="the node's input_delay [s] or auto (0 = before timed inputs)")
    p.add_argument("--no-dejitter", action="store_true", help="node parameter dejitter:=false")
    p.add_argument("--rate", type=float, default=1000.0, help="node rate [Hz]")
    p.add_argument("--form", default="M1_I_A1")
    p.add_argument("--runs", type=int, default=1)
    p.add_argument("--domain", type=int, default=None, help="ROS domain id (default ROS_DOMAIN_ID or 0)")
    p.add_argument("--out", default=None, help="directory for the bags (default a temporary one)")
    p.add_argument("--json", default=None, metavar="FILE", help="write the results as JSON")
    p.set_defaults(func=_cmd_bench_ramp)
    p = sub.add_parser("bench-report", help="measure the figures README quotes (bench-node, groups, bench-ramp; "
                       ">= 3 runs) into docs/benchmarks.json and .md")
    from ..bench.report import add_arguments, run_args

    add_arguments(p)
    p.set_defaults(func=run_args)
