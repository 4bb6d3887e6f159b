"""`muscle-ros --help` groups the commands by task, one command module per task: every command
is listed once, and each task's commands come from that task's module."""

from __future__ import annotations

import re

from muscle_ros.cli import TASKS, build_parser


def _groups(epilog: str) -> dict[str, list[str]]:
    out = {}
    for line in epilog.splitlines()[1:]:
        title, _, names = line.strip().partition(":")
        out[title] = [n.strip() for n in names.split(",")]
    return out


def test_every_command_is_listed_once_under_its_task():
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    groups = _groups(parser.epilog or "")
    listed = [n for names in groups.values() for n in names]
    assert sorted(listed) == sorted(sub.choices) and len(set(listed)) == len(listed)
    assert groups["benchmarks"] == ["bench", "bench-node", "soak", "bench-ramp", "bench-report"]
    assert groups["nodes"] == ["node", "group", "launch"] and groups["demos"] == ["demo"]


def test_each_task_s_commands_come_from_its_module():
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    modules = {m.__name__ for _t, m in TASKS}
    for name, p in sub.choices.items():
        module = p.get_default("func").__module__
        assert module in modules, (name, module)
        if re.match(r"bench|soak", name):
            assert module == "muscle_ros.cli.bench_cmds", (name, module)
