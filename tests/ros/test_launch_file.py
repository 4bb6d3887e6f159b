"""launch/muscles.launch.py, run: ``generate_launch_description()`` and its OpaqueFunction, and the
command line each launch_ros ``Node`` would start, against what ``muscle-ros launch`` (run_plan)
starts for the same params file: the same ``main`` (console script vs ``python -m``), node names,
namespaces and params file.

ROS 2 ``launch`` / ``launch_ros`` are not on the package index this project installs from (only
rclpy and the message packages are), so the launch API is replaced here by recording doubles with
the keyword signatures of the real classes (launch_ros/actions/node.py ``Node.__init__``:
``executable, package, name, namespace, exec_name, parameters, remappings, ros_arguments,
arguments, **kwargs``; launch ``DeclareLaunchArgument(name, *, default_value, description, ...)``,
``OpaqueFunction(*, function, args, kwargs)``, ``LaunchConfiguration(variable_name, *, default)``),
and the command is assembled as launch_ros assembles it: ``<prefix>/lib/<package>/<executable>
*arguments --ros-args -r __node:=<name> -r __ns:=<namespace> --params-file <file>``.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
import tomllib
import types
from pathlib import Path
from typing import Any

import pytest

from muscle_ros.ros.launcher import plan_launch
from repo_paths import REPO

ROOT = REPO
LAUNCH_FILE = ROOT / "launch" / "muscles.launch.py"
PREFIX = Path("/opt/colcon_install")          # where a colcon install would put lib/ and share/


class _Context:
    def __init__(self, configurations: dict[str, str]) -> None:
        self.launch_configurations = configurations


class LaunchConfiguration:
    def __init__(self, variable_name: str, *, default: Any = None) -> None:
        self.name, self.default = variable_name, default

    def perform(self, context: _Context) -> str:
        return context.launch_configurations.get(self.name, self.default)


class LaunchDescription:
    def __init__(self, initial_entities: list[Any] | None = None, *, deprecated_reason: str | None = None) -> None:
        self.entities = list(initial_entities or [])


class DeclareLaunchArgument:
    def __init__(self, name: str, *, default_value: Any = None, description: str | None = None,
                 choices: Any = None, **kwargs: Any) -> None:
        self.name, self.default_value, self.description = name, default_value, description


class OpaqueFunction:
    def __init__(self, *, function: Any, args: Any = None, kwargs: Any = None, **left: Any) -> None:
        self.function, self.args, self.kwargs = function, list(args or []), dict(kwargs or {})

    def execute(self, context: _Context) -> Any:
        return self.function(context, *self.args, **self.kwargs)


class Node:
    def __init__(self, *, executable: str, package: str | None = None, name: str | None = None,
                 namespace: str | None = None, exec_name: str | None = None, parameters: list[Any] | None = None,
                 remappings: Any = None, ros_arguments: list[str] | None = None, arguments: list[str] | None = None,
                 **kwargs: Any) -> None:
        assert remappings is None and exec_name is None          # (not used by the launch file)
        assert all(isinstance(p, str) for p in parameters or []), parameters     # file paths
        exe = str(PREFIX / "lib" / package / executable) if package is not None else executable
        self.package, self.executable, self.kwargs = package, executable, kwargs
        # as launch_ros Node.__init__ and _perform_substitutions build ExecuteProcess's cmd
        self.cmd = [exe, *(arguments or []), *(["--ros-args", *ros_arguments] if ros_arguments else []), "--ros-args"]
        if name is not None:
            self.cmd += ["-r", f"__node:={name}"]
        if namespace is not None:
            self.cmd += ["-r", f"__ns:={namespace if namespace.startswith('/') else '/' + namespace}"]
        for p in parameters or []:
            self.cmd += ["--params-file", p]


@pytest.fixture
def launch_file(monkeypatch):
    """The launch file as a module, importing the doubles in place of launch / launch_ros."""
    share = ROOT            # the source tree has share/muscle_ros's layout (config/, launch/)
    fakes = {
        "launch": {"LaunchDescription": LaunchDescription},
        "launch.actions": {"DeclareLaunchArgument": DeclareLaunchArgument, "OpaqueFunction": OpaqueFunction},
        "launch.substitutions": {"LaunchConfiguration": LaunchConfiguration},
        "launch_ros": {},
        "launch_ros.actions": {"Node": Node},
        "ament_index_python": {},
        "ament_index_python.packages": {"get_package_share_directory":
                                        lambda pkg: str(share) if pkg == "muscle_ros" else pytest.fail(pkg)},
    }
    for name, attrs in fakes.items():
        mod = types.ModuleType(name)
        mod.__dict__.update(attrs)
        monkeypatch.setitem(sys.modules, name, mod)
    spec = importlib.util.spec_from_file_location("muscles_launch", LAUNCH_FILE)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _run(launch_file, params_file: str | None = None) -> tuple[DeclareLaunchArgument, list[Node]]:
    ld = launch_file.generate_launch_description()
    assert isinstance(ld, LaunchDescription)
    (arg,) = [e for e in ld.entities if isinstance(e, DeclareLaunchArgument)]
    (fn,) = [e for e in ld.entities if isinstance(e, OpaqueFunction)]
    assert arg.name == "params_file"
    nodes = fn.execute(_Context({"params_file": params_file or arg.default_value}))
    assert all(isinstance(n, Node) for n in nodes)
    return arg, nodes


def _ros_args(argv: list[str]) -> list[str]:
    """The arguments from the first --ros-args on, with the default namespace made explicit."""
    out = argv[argv.index("--ros-args"):]
    return out if "__ns:=" in " ".join(out) else [*out[:3], "-r", "__ns:=/", *out[3:]]


def _console_scripts() -> dict[str, str]:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]


def _entry(target: str) -> Any:
    module, func = target.split(":")
    return getattr(importlib.import_module(module), func)


def _main_of(module: str) -> Any:
    """The function ``python -m <module>`` runs: ``f`` of its ``if __name__ == "__main__": sys.exit(f())``."""
    import ast

    mod = importlib.import_module(module)
    tree = ast.parse(Path(mod.__file__ or "").read_text())
    for stmt in tree.body:
        if isinstance(stmt, ast.If) and "__main__" in ast.unparse(stmt.test):
            (call,) = [n for n in ast.walk(stmt) if isinstance(n, ast.Call) and isinstance(n.func, ast.Name)
                       and n.func.id != "exit"]
            assert isinstance(call.func, ast.Name)
            return getattr(mod, call.func.id)
    raise AssertionError(f"{module} has no __main__ block")


def test_launch_file_starts_what_run_plan_starts(launch_file):
    arg, nodes = _run(launch_file)
    assert Path(arg.default_value) == ROOT / "config" / "arm_muscles.yaml"
    plan = plan_launch(arg.default_value)
    assert [n.kwargs["output"] for n in nodes] == ["screen"] * len(plan.nodes)
    assert len(nodes) == len(plan.nodes) == 4
    scripts = _console_scripts()
    for got, want in zip(nodes, plan.nodes, strict=True):
        argv = want.argv("python")               # run_plan starts exactly this (python -m <module> ...)
        assert argv[:2] == ["python", "-m"]
        # the same program: the launched console script runs the `main` that `python -m` runs
        assert got.package == "muscle_ros" and got.cmd[0] == str(PREFIX / "lib" / "muscle_ros" / got.executable)
        assert got.executable in scripts, (got.executable, scripts)
        assert _entry(scripts[got.executable]) is _main_of(argv[2])
        # the same node name, namespace and params file
        assert _ros_args(got.cmd) == _ros_args(argv), (got.cmd, argv)
        assert got.cmd[1:] == _ros_args(got.cmd)          # no arguments before --ros-args


def test_launch_file_reads_the_given_params_file(launch_file, tmp_path):
    cfg = tmp_path / "two.yaml"
    cfg.write_text("/lab/a:\n  ros__parameters:\n    form: M2_I_A1\n"
                   "/b:\n  ros__parameters:\n    solver: ide\n")
    _arg, nodes = _run(launch_file, str(cfg))
    assert [_ros_args(n.cmd) for n in nodes] == [
        ["--ros-args", "-r", "__node:=a", "-r", "__ns:=/lab", "--params-file", str(cfg)],
        ["--ros-args", "-r", "__node:=b", "-r", "__ns:=/", "--params-file", str(cfg)]]
    assert [_ros_args(n.cmd) for n in nodes] == [_ros_args(n.argv()) for n in plan_launch(cfg).nodes]


def test_every_node_module_has_a_console_script():
    """NodeLaunch.executable for each module the launcher can start (one process per muscle and
    the one-process group) is a console script running that module's ``main``."""
    from muscle_ros.ros.launcher import EXECUTABLES

    scripts = _console_scripts()
    for module, exe in EXECUTABLES.items():
        assert _entry(scripts[exe]) is _main_of(module)
    one = plan_launch(ROOT / "config" / "arm_muscles.yaml", one_process=True).nodes[0]
    assert one.executable == "muscle_group" and one.argv("python")[2] == one.module
