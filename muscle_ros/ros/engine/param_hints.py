"""Naming a mistake in a node's parameters.  Pure (no rclpy).

- ``unknown_parameter``: a name the node does not have, with the closest known names
  (difflib), e.g. ``sovler`` -> did you mean ``solver``;
- ``params_files`` / ``params_file_note``: the ``--params-file`` arguments of a node and,
  when none of their sections applies to the node, which sections they have;
- ``muscle_defaults_note``: what a group muscle listed in ``muscles`` without a section of
  its own runs with.

``PARAMS_FILES`` carries the params files of the process's node (set by ``runner.run_node``
from the command line, since rclpy does not expose them).
"""

from __future__ import annotations

import contextvars
import difflib
import re
from collections.abc import Collection, Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

from ..errors import UnknownParameter

__all__ = ["PARAMS_FILES", "ROS_STANDARD", "closest", "is_ros_standard", "muscle_defaults_note",
           "params_file_note", "params_files", "section_matches", "file_sections", "unknown_parameter"]

# parameters every rclpy node has (or may have) that are not ours
ROS_STANDARD = frozenset({"use_sim_time", "start_type_description_service"})
_ROS_PREFIXES = ("qos_overrides.",)

PARAMS_FILES: contextvars.ContextVar[tuple[str, ...]] = contextvars.ContextVar("muscle_ros_params_files",
                                                                               default=())


def is_ros_standard(name: str) -> bool:
    """A parameter of rclpy itself (use_sim_time, qos_overrides.*, ...), not one of ours."""
    return name in ROS_STANDARD or name.startswith(_ROS_PREFIXES)


def closest(name: str, known: Collection[str], n: int = 3) -> tuple[str, ...]:
    """The known names closest to ``name`` (difflib ratio >= 0.6), best first."""
    return tuple(difflib.get_close_matches(name, sorted(known), n=n, cutoff=0.6))


def unknown_parameter(names: Mapping[str, Any], known: Collection[str]) -> UnknownParameter | None:
    """The first (sorted) name of ``names`` (name -> value) that is neither in ``known`` nor
    rclpy's own, as an UnknownParameter naming the closest known names; None if all are known."""
    for name in sorted(names):
        if name in known or is_ros_standard(name):
            continue
        return UnknownParameter(name, names[name], ", ".join(sorted(known)), closest(name, known))
    return None


def params_files(argv: Sequence[str]) -> tuple[str, ...]:
    """The ``--params-file FILE`` arguments inside ``--ros-args`` blocks of ``argv``."""
    out: list[str] = []
    in_ros = False
    it = iter(argv)
    for a in it:
        if a == "--ros-args":
            in_ros = True
        elif a == "--":
            in_ros = False
        elif in_ros and a == "--params-file":
            f = next(it, None)
            if f is not None:
                out.append(f)
    return tuple(out)


def file_sections(path: str | Path) -> tuple[str, ...]:
    """The top-level keys (node sections) of a ROS 2 params file; () if it cannot be read."""
    try:
        data = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError):
        return ()
    return tuple(str(k) for k in data) if isinstance(data, Mapping) else ()


def section_matches(section: str, fqn: str) -> bool:
    """Whether params-file section ``section`` applies to the node ``fqn`` (rcl's rules: a
    leading '/' is implied, ``/**`` matches any number of name parts, ``/*`` exactly one)."""
    key = section if section.startswith("/") else "/" + section
    pattern = re.escape(key).replace(r"/\*\*", r"(/[^/]+)*").replace(r"/\*", r"/[^/]+")
    return re.fullmatch(pattern, fqn) is not None


def params_file_note(files: Sequence[str], fqn: str) -> str:
    """'' if some section of ``files`` applies to node ``fqn``; else which sections there are."""
    if not files:
        return ""
    listed = []
    for f in files:
        sections = file_sections(f)
        if any(section_matches(s, fqn) for s in sections):
            return ""
        listed.append(f"{f} has {', '.join(sections) if sections else 'no sections'}")
    return (f"no section of the params file for this node {fqn} ({'; '.join(listed)}); name the section "
            f"{fqn} (or /**), or start the node as one of them with -r __node:=NAME -r __ns:=/NAMESPACE")


def muscle_defaults_note(muscles: Sequence[str], of: int, values: Mapping[str, Any]) -> str:
    """The log line for the muscles of ``muscles`` (``of`` in all) without any ``<muscle>.<key>``
    entry: they run with the group values ``values``."""
    names = ", ".join(muscles[:8]) + (f" and {len(muscles) - 8} more" if len(muscles) > 8 else "")
    shown = ", ".join(f"{k} {v}" for k, v in values.items())
    one = len(muscles) == 1
    return (f"muscle{'' if one else 's'} {names} ({len(muscles)} of {of}) {'has' if one else 'have'} no "
            f"<muscle>.<key> entries: {'it runs' if one else 'they run'} with the group values {shown}")
