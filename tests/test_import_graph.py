"""The package's import graph has no circle: every import between its modules, at module level
or inside a function (a lazy import is still a dependency), except those under
``if TYPE_CHECKING:`` and a package ``__init__``'s re-exports of its own submodules."""

from __future__ import annotations

import ast
from pathlib import Path

import muscle_ros

ROOT = Path(muscle_ros.__file__).parent


def _modules() -> dict[str, Path]:
    out = {}
    for p in ROOT.rglob("*.py"):
        parts = list(p.relative_to(ROOT.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = p
    return out


def import_graph() -> dict[str, set[str]]:
    mods = _modules()
    edges: dict[str, set[str]] = {m: set() for m in mods}
    for m, p in mods.items():
        tree = ast.parse(p.read_text(encoding="utf-8"))
        base = m.split(".") if p.name == "__init__.py" else m.split(".")[:-1]
        typing_only = {id(n) for node in ast.walk(tree)
                       if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test)
                       for n in ast.walk(node)}
        for node in ast.walk(tree):
            if id(node) in typing_only:
                continue
            targets: list[str] = []
            if isinstance(node, ast.ImportFrom):
                mod = (".".join(base[:len(base) - node.level + 1] + ([node.module] if node.module else []))
                       if node.level else node.module or "")
                targets = [f"{mod}.{a.name}" if f"{mod}.{a.name}" in mods else mod for a in node.names]
            elif isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            for t in targets:
                while t and t not in mods:
                    t = t.rpartition(".")[0]
                if t and t != m and not t.startswith(m + "."):
                    edges[m].add(t)
    return edges


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(edges[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return out


def test_no_import_circle():
    edges = import_graph()
    assert len(edges) > 100
    assert cycles(edges) == []
    # the lifecycle mixin knows no node (rclpy's LifecycleNodeMixin); the nodes build their
    # managed classes from it when asked
    assert not edges["muscle_ros.ros.nodes.managed"] & {"muscle_ros.ros.nodes.single_node",
                                                         "muscle_ros.ros.nodes.group_node"}


def reaches(edges: dict[str, set[str]], start: str) -> set[str]:
    """The modules ``start`` imports, directly or through others."""
    seen: set[str] = set()
    todo = [start]
    while todo:
        for w in edges.get(todo.pop(), set()) - seen:
            seen.add(w)
            todo.append(w)
    return seen


def test_resim_comparisons_do_not_reach_each_other():
    """The single-muscle and the group comparison share resim.core only; the dispatcher
    ``compare_bag`` sits in resim/__init__.py, which neither imports (the graph leaves a package's
    re-exports of its own submodules out, so an import of the package would hide a circle)."""
    edges = import_graph()
    single, group = "muscle_ros.resim.single", "muscle_ros.resim.group"
    for a, b in ((single, group), (group, single)):
        assert b not in reaches(edges, a), f"{a} imports {b}"
    resim_modules = [m for m in edges if m.startswith("muscle_ros.resim.")]
    assert {single, group, "muscle_ros.resim.core"} <= set(resim_modules)
    assert [m for m in resim_modules if "muscle_ros.resim" in reaches(edges, m)] == []


def test_reaches_follows_imports_through_others():
    assert reaches({"a": {"b"}, "b": {"c"}, "c": set(), "d": {"a"}}, "a") == {"b", "c"}


def test_the_cycle_finder_finds_a_circle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []
    edges = import_graph()
    assert "muscle_ros.ros.nodes.managed" in edges["muscle_ros.ros.nodes.single_node"]          # a lazy import counts


def _rooms_table() -> dict[str, set[str]]:
    """docs/architecture.md's table: room -> the rooms it may import."""
    text = (ROOT.parent / "docs" / "architecture.md").read_text(encoding="utf-8")
    rooms: dict[str, set[str]] = {}
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) != 3 or not cells[0].startswith("`"):
            continue
        names = [n.strip("`/ ").removesuffix(".py") for n in cells[0].split(",")]
        may = cells[2]
        allowed = set() if may in {"—", "-"} else {n.strip("` ").removesuffix(".py") for n in may.split(",")}
        for n in names:
            rooms[n] = allowed
    return rooms


def _room(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def violations(graph: dict[str, set[str]], rooms: dict[str, set[str]]) -> list[str]:
    """Imports of ``graph`` against ``rooms`` (room -> allowed rooms; "every room above": all but cli)."""
    everything = set(rooms)
    against = []
    for m, targets in sorted(graph.items()):
        src = _room(m)
        if not src or src == "__main__":
            continue
        if src not in rooms:
            against.append(f"{m}: room {src!r} is not in docs/architecture.md's table")
            continue
        allowed = rooms[src]
        if "every room above" in allowed:
            allowed = everything - {src, "cli"}
        against += [f"{m} -> {t}" for t in sorted(targets)
                    if _room(t) and _room(t) != src and _room(t) not in allowed]
    return against


def test_imports_follow_the_rooms_of_docs_architecture():
    rooms = _rooms_table()
    want = {"model", "recording", "ros", "clients", "demo", "bench", "cli", "signals", "resim", "analysis"}
    assert want <= set(rooms), rooms
    assert violations(import_graph(), rooms) == []


def test_the_rooms_check_sees_an_import_against_the_table():
    rooms = _rooms_table()
    bad = {"muscle_ros.model.chain": {"muscle_ros.ros.engine.core"},
           "muscle_ros.ros.engine.core": {"muscle_ros.clients.probe"},
           "muscle_ros.cli.x": {"muscle_ros.demo.scenario_run"}, "muscle_ros.newroom.x": set()}
    assert violations(bad, rooms) == ["muscle_ros.model.chain -> muscle_ros.ros.engine.core",
                                      "muscle_ros.newroom.x: room 'newroom' is not in docs/architecture.md's table",
                                      "muscle_ros.ros.engine.core -> muscle_ros.clients.probe"]


def _ros_room(module: str) -> str:
    """The room inside ros/ (``ros/engine`` ...; a module of ros/ itself is its own room), "" outside."""
    parts = module.split(".")
    return f"ros/{parts[2]}" if len(parts) > 2 and parts[1] == "ros" else ""


def ros_violations(graph: dict[str, set[str]], rooms: dict[str, set[str]]) -> list[str]:
    """Imports between the rooms of ros/ against the second table of docs/architecture.md."""
    against = []
    for m, targets in sorted(graph.items()):
        src = _ros_room(m)
        if not src:
            continue
        if src not in rooms:
            against.append(f"{m}: room {src!r} is not in docs/architecture.md's table of ros/")
            continue
        against += [f"{m} -> {t}" for t in sorted(targets)
                    if _ros_room(t) and _ros_room(t) != src and _ros_room(t) not in rooms[src]]
    return against


def test_imports_inside_ros_follow_its_rooms():
    rooms = _rooms_table()
    assert {"ros/engine", "ros/runtime", "ros/nodes", "ros/bag", "ros/contract", "ros/launcher"} <= set(rooms), rooms
    graph = import_graph()
    assert any(m.startswith("muscle_ros.ros.engine.") for m in graph)
    assert ros_violations(graph, rooms) == []
    # the engine is pure: nothing of rclpy or of the nodes (a test of the table itself)
    bad = {"muscle_ros.ros.engine.core": {"muscle_ros.ros.nodes.single_node", "muscle_ros.ros.contract"},
           "muscle_ros.ros.newroom.x": set()}
    assert ros_violations(bad, rooms) == [
        "muscle_ros.ros.engine.core -> muscle_ros.ros.nodes.single_node",
        "muscle_ros.ros.newroom.x: room 'ros/newroom' is not in docs/architecture.md's table of ros/"]


def test_the_engine_imports_no_rclpy():
    """ros/engine/ is pure: importing all of it loads no rclpy (run in a fresh interpreter)."""
    import subprocess
    import sys

    code = ("import pkgutil, sys, importlib, muscle_ros.ros.engine as e\n"
            "[importlib.import_module(f'muscle_ros.ros.engine.{m.name}') for m in pkgutil.iter_modules(e.__path__)]\n"
            "print(sorted(k for k in sys.modules if k.split('.')[0] in ('rclpy', 'rosidl_runtime_py')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]", out
