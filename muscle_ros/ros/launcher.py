"""One node process per section of one ROS 2 params file: a muscle, or a group of muscles.

``plan_launch`` is pure: it reads the params file (standard ROS 2 layout: one
top-level key per node, ``/**`` for parameters every node shares, each with
``ros__parameters``), validates every node's effective parameters and returns
the plan.  A section with a ``muscles`` list is a group node (``muscle_ros.group``, its
muscles' keys nested under their names as in config/arm_group.yaml): a body split into
several groups is several processes, each with its own aggregated topics under its
namespace, and ``pin`` gives each process a core of its own where the OS allows it.
``muscle-ros launch`` runs it with ``run_plan``; ``launch/muscles.launch.py`` turns the same
plan into launch_ros Nodes, so the two cannot drift apart.  Each node gets the params file
itself, exactly as ``ros2 run ... --ros-args --params-file`` would.
"""

from __future__ import annotations

import ctypes
import functools
import os
import re
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence, TextIO

import yaml

from .errors import LaunchError, ParameterError
from .engine.param_hints import closest
from .engine.params import DEFAULTS, parse_params

__all__ = ["NodeLaunch", "LaunchPlan", "plan_launch", "run_plan", "NODE_MODULE", "EXECUTABLES",
           "GROUP_MODULE", "GROUP_NODE_NAME"]

NODE_MODULE = "muscle_ros.node"
GROUP_MODULE = "muscle_ros.group"   # --one-process: every section as one muscle of one group node
GROUP_NODE_NAME = "muscles"
# The console script (pyproject [project.scripts]; lib/muscle_ros/ in a colcon install) of each
# node module: its `main`, which `python -m <module>` runs (run_plan) and `ros2 launch` starts.
EXECUTABLES = {NODE_MODULE: "muscle_node", GROUP_MODULE: "muscle_group"}
_WILDCARDS = ("/**", "**")
_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")


@dataclass(frozen=True)
class NodeLaunch:
    name: str
    namespace: str                          # "/" or "/arm"
    parameters: Mapping[str, Any]           # effective values (shared /** merged with the section)
    params_file: Path
    ros_args: tuple[str, ...] = ()
    module: str = NODE_MODULE
    param_args: tuple[str, ...] = ()        # -p name:=value pairs (the one-process group's parameters)

    @property
    def fqn(self) -> str:
        return f"{self.namespace.rstrip('/')}/{self.name}"

    @property
    def topic_base(self) -> str:
        """Prefix of the node's relative topics ("" for namespace / with relative scope)."""
        private = str(self.parameters.get("topic_scope", DEFAULTS.topic_scope.value)).lower() == "private"
        return self.fqn if private else self.namespace.rstrip("/")

    @property
    def executable(self) -> str:
        """The console script that runs the same ``main`` as ``python -m <module>`` (see EXECUTABLES)."""
        return EXECUTABLES[self.module]

    def argv(self, python: str = sys.executable) -> list[str]:
        return [python, "-m", self.module, *self.node_ros_args()]

    def node_ros_args(self) -> list[str]:
        args = ["--ros-args", "-r", f"__node:={self.name}"]
        if self.namespace != "/":
            args += ["-r", f"__ns:={self.namespace}"]
        if self.param_args:      # one-process group: the sections arrive as -p, not the file
            args += list(self.param_args)
        else:
            args += ["--params-file", str(self.params_file)]
        return args + list(self.ros_args)


@dataclass(frozen=True)
class LaunchPlan:
    params_file: Path
    nodes: tuple[NodeLaunch, ...] = field(default_factory=tuple)
    pin: bool = False                       # node k on CPU k mod (the CPUs this launcher may use)

    def names(self) -> tuple[str, ...]:
        return tuple(n.fqn for n in self.nodes)


def _split(key: str) -> tuple[str, str]:
    """'biceps' -> ('/', 'biceps'); '/arm/biceps' -> ('/arm', 'biceps')."""
    parts = [p for p in key.split("/") if p]
    if not parts:
        raise LaunchError(f"section {key!r}: empty node name")
    for p in parts:
        if not _NAME.match(p):
            raise LaunchError(f"section {key!r}: {p!r} is not a valid ROS name "
                              "(letters, digits, underscores; wildcards only as /**)")
    return "/" + "/".join(parts[:-1]), parts[-1]


def plan_launch(params_file: str | Path, ros_args: Sequence[str] = (), one_process: bool = False,
                pin: bool = False) -> LaunchPlan:
    """The nodes of ``params_file`` with their validated effective parameters.

    ``one_process``: the same sections as the muscles of one group node (``group_plan``);
    ``pin``: each process on a core of its own (``run_plan``)."""
    path = Path(params_file).resolve()
    if not path.is_file():
        raise LaunchError(f"params file not found: {path}")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise LaunchError(f"{path}: not valid YAML ({exc})") from None
    if not isinstance(data, Mapping) or not data:
        raise LaunchError(f"{path}: expected node sections 'NAME: {{ros__parameters: {{...}}}}'")
    shared: dict[str, Any] = {}
    sections: list[tuple[str, Mapping[str, Any]]] = []
    for key, body in data.items():
        if not isinstance(body, Mapping) or "ros__parameters" not in body:
            raise LaunchError(f"{path}: section {key!r} has no 'ros__parameters' mapping")
        params = body["ros__parameters"]
        if not isinstance(params, Mapping):
            raise LaunchError(f"{path}: {key}.ros__parameters must be a mapping")
        if str(key) in _WILDCARDS:
            shared.update(params)
        elif "*" in str(key):
            raise LaunchError(f"{path}: section {key!r}: only the /** wildcard is supported")
        else:
            sections.append((str(key), params))
    if not sections:
        raise LaunchError(f"{path}: no node sections (only /**); add one section per muscle")
    known = set(DEFAULTS.as_ros()) | {"use_sim_time"}
    nodes = []
    seen: set[str] = set()
    for key, params in sections:
        namespace, name = _split(key)
        effective = {**shared, **params}
        if "muscles" in effective:
            if one_process:
                raise LaunchError(f"{path}: section {key!r} is a group (it has 'muscles'); --one-process "
                                  "turns single-muscle sections into one group")
            node = _group_section(path, key, namespace, name, effective, tuple(ros_args))
            if node.fqn in seen:
                raise LaunchError(f"{path}: node {node.fqn} appears twice")
            seen.add(node.fqn)
            nodes.append(node)
            continue
        unknown = sorted(set(effective) - known)
        if unknown:
            near = closest(unknown[0], known)
            hint = f"; did you mean {' or '.join(repr(n) for n in near)}?" if near else ""
            raise LaunchError(f"{path}: section {key!r}: unknown parameter {unknown[0]!r}{hint} "
                              f"(allowed: {', '.join(sorted(known))})")
        try:
            parse_params({k: v for k, v in effective.items() if k != "use_sim_time"})
        except ParameterError as exc:
            raise LaunchError(f"{path}: section {key!r}: {exc}") from None
        node = NodeLaunch(name, namespace, dict(effective), path, tuple(ros_args))
        if node.fqn in seen:
            raise LaunchError(f"{path}: node {node.fqn} appears twice")
        seen.add(node.fqn)
        nodes.append(node)
    _check_topic_collisions(path, nodes)
    if one_process:
        return LaunchPlan(path, (group_plan(path, nodes, tuple(ros_args)),), pin)
    return LaunchPlan(path, tuple(nodes), pin)


def _group_section(path: Path, key: str, namespace: str, name: str, params: Mapping[str, Any],
                   ros_args: tuple[str, ...]) -> NodeLaunch:
    """A group node's section, validated as the group node will read it (rclpy flattens the
    muscles' nested mappings to ``<muscle>.<key>``)."""
    from .engine.group_params import build_chains, parse_group

    flat: dict[str, Any] = {}
    for k, v in params.items():
        if isinstance(v, Mapping):
            flat.update({f"{k}.{sub}": value for sub, value in v.items()})
        else:
            flat[k] = v
    try:
        build_chains(parse_group({k: v for k, v in flat.items() if k != "use_sim_time"}))
    except ParameterError as exc:
        raise LaunchError(f"{path}: section {key!r} (a group): {exc}") from None
    return NodeLaunch(name, namespace, flat, path, ros_args, GROUP_MODULE)


def group_plan(path: Path, nodes: Sequence[NodeLaunch], ros_args: tuple[str, ...] = ()) -> NodeLaunch:
    """One group node ``<namespace>/muscles`` hosting every section as a muscle.

    The group serves each muscle's single-node topics under ``<namespace>/<muscle>/`` (the
    names a private-scope node has), so controllers written for the per-process launch keep
    working; hence the sections must share one namespace and use ``topic_scope: private``.
    Per-muscle keys go to ``<muscle>.<key>``; every other parameter must agree across sections.
    """
    from .engine.group_params import GROUP_NODE_KEYS, PER_MUSCLE_KEYS, parse_group

    namespaces = sorted({n.namespace for n in nodes})
    if len(namespaces) != 1:
        raise LaunchError(f"{path}: --one-process needs every section in one namespace (found {', '.join(namespaces)})")
    flat: dict[str, Any] = {"muscles": [n.name for n in nodes], "per_muscle_topics": True}
    for n in nodes:
        scope = str(n.parameters.get("topic_scope", DEFAULTS.topic_scope.value)).lower()
        if scope != "private":
            raise LaunchError(f"{path}: section {n.fqn}: --one-process serves the muscle's topics under "
                              f"{n.fqn}/ (topic_scope: private); set topic_scope: private")
        for key, value in n.parameters.items():
            if key in ("topic_scope", "use_sim_time"):
                continue
            if key in PER_MUSCLE_KEYS:
                flat[f"{n.name}.{key}"] = value
            elif key in GROUP_NODE_KEYS:
                if key in flat and flat[key] != value:
                    raise LaunchError(f"{path}: --one-process: '{key}' differs between sections "
                                      f"({flat[key]!r} vs {value!r} in {n.fqn}); one group has one {key}")
                flat[key] = value
    try:
        parse_group(flat)
    except ParameterError as exc:
        raise LaunchError(f"{path}: --one-process: {exc}") from None
    args: list[str] = []
    for key, value in flat.items():
        args += ["-p", f"{key}:={_ros_value(value)}"]
    return NodeLaunch(GROUP_NODE_NAME, namespaces[0], flat, path, ros_args, GROUP_MODULE, tuple(args))


def _ros_value(value: Any) -> str:
    """A parameter value as ``-p name:=VALUE`` reads it (YAML)."""
    return str(yaml.safe_dump(value, default_flow_style=True, width=1 << 20)).strip().removesuffix("...").strip()


def _check_topic_collisions(path: Path, nodes: Sequence[NodeLaunch]) -> None:
    """Two nodes must not share an input or output topic (relative scope in one namespace): a
    muscle's topics, a group's aggregated ones and, with per_muscle_topics, its muscles' own."""
    from .contract import load_contract, load_group_contract

    single, group = load_contract(), load_group_contract()
    owner: dict[str, str] = {}

    def claim(full: str, fqn: str) -> None:
        if full in owner:
            raise LaunchError(
                f"{path}: nodes {owner[full]} and {fqn} would both use {full}; give them "
                "different namespaces or set topic_scope: private (topics under the node name)")
        owner[full] = fqn

    for node in nodes:
        private = str(node.parameters.get("topic_scope", DEFAULTS.topic_scope.value)).lower() == "private"
        is_group = node.module == GROUP_MODULE and not node.param_args
        for t in (group if is_group else single).topics:
            if t.relative:
                claim(t.resolved(node.namespace, node.name, private), node.fqn)
        if is_group and node.parameters.get("per_muscle_topics"):
            for muscle in node.parameters.get("muscles", []):
                for t in single.topics:
                    if t.relative:
                        claim(t.resolved(node.namespace, str(muscle), True), f"{node.fqn} ({muscle})")


# -- running a plan ---------------------------------------------------------------------------
def _die_with_parent() -> None:
    """Child pre-exec: get SIGTERM if the launcher dies, even by kill -9."""
    try:
        ctypes.CDLL(None).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def _child_setup(cpu: int | None) -> None:
    """Child pre-exec: die with the parent; with ``cpu``, run on that CPU only (where allowed)."""
    _die_with_parent()
    if cpu is not None:
        try:
            os.sched_setaffinity(0, {cpu})
        except OSError:
            pass                      # not allowed here: reported by _affinity after the start


def _affinity(pid: int) -> str:
    """Where a started process may run, as the launcher reports it."""
    try:
        cpus = sorted(os.sched_getaffinity(pid))
    except OSError as exc:
        return f"affinity unknown ({exc.strerror})"
    if len(cpus) == 1:
        return f"pinned to CPU {cpus[0]}"
    return f"not pinned (may run on CPUs {','.join(map(str, cpus))}: the OS refused)"


def _pump(name: str, stream: TextIO, out: TextIO, lock: threading.Lock) -> None:
    for line in stream:
        with lock:
            out.write(f"[{name}] {line}" if line.endswith("\n") else f"[{name}] {line}\n")
            out.flush()


def run_plan(plan: LaunchPlan, out: TextIO = sys.stdout, grace_s: float = 5.0,
             python: str = sys.executable) -> int:
    """Start every node, prefix their output, stop all on SIGINT/SIGTERM or when one dies.

    Returns 0 after a requested stop, 1 if a node died (its name and exit code are printed).
    """
    lock = threading.Lock()
    stop = threading.Event()
    env = {**os.environ, "PYTHONUNBUFFERED": "1", "RCUTILS_COLORIZED_OUTPUT": "0"}
    procs: list[tuple[NodeLaunch, subprocess.Popen[str]]] = []
    pumps: list[threading.Thread] = []

    def on_signal(signum: int, _frame: Any) -> None:
        stop.set()

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    died: list[tuple[str, int]] = []
    cpus = sorted(os.sched_getaffinity(0))
    try:
        for k, node in enumerate(plan.nodes):
            cpu = cpus[k % len(cpus)] if plan.pin else None
            p = subprocess.Popen(node.argv(python), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                 text=True, env=env, start_new_session=True,
                                 preexec_fn=functools.partial(_child_setup, cpu))
            procs.append((node, p))
            assert p.stdout is not None
            t = threading.Thread(target=_pump, args=(node.fqn, p.stdout, out, lock), daemon=True)
            t.start()
            pumps.append(t)
        with lock:
            out.write(f"[launch] started {len(procs)} node(s): {', '.join(plan.names())}\n")
            if plan.pin:
                for node, p in procs:
                    out.write(f"[launch] {node.fqn}: {_affinity(p.pid)}\n")
            out.flush()
        while not stop.is_set():
            for node, p in procs:
                rc = p.poll()
                if rc is not None:
                    died.append((node.fqn, rc))
            if died:
                break
            stop.wait(0.1)
    finally:
        for _node, p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        deadline = time.monotonic() + grace_s
        for _node, p in procs:
            try:
                p.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        for t in pumps:
            t.join(timeout=1.0)
        for s, h in old.items():
            signal.signal(s, h)
    if died:
        with lock:
            for fqn, rc in died:
                out.write(f"[launch] node {fqn} died (exit code {rc}); stopped the others\n")
            out.flush()
        return 1
    with lock:
        codes = ", ".join(f"{n.fqn}={p.returncode}" for n, p in procs)
        out.write(f"[launch] stopped all nodes ({codes})\n")
        out.flush()
    return 0
