"""Thin setup.py for colcon's ament_python build (metadata lives in pyproject.toml).

colcon (colcon-ros, build type ament_python) runs ``setup.py``; the data
files below give the ament index marker and share/muscle_ros/{package.xml,
config, launch, msgs_spec}; setup.cfg puts the executables of
pyproject's [project.scripts] in lib/muscle_ros/, where ``ros2 run muscle_ros
muscle-ros node`` looks.  ``pip install -e .`` keeps using pyproject.toml.
"""

from __future__ import annotations

from glob import glob
from typing import Any

from setuptools import setup
from setuptools.dist import Distribution

PACKAGE = "muscle_ros"


class _Distribution(Distribution):
    """Keep ``python_requires`` a string after pyproject.toml is applied.

    New setuptools stores it as a packaging SpecifierSet, whose repr colcon's
    setup.py introspection (ast.literal_eval of the Distribution's attributes)
    cannot parse.
    """

    def parse_config_files(self, *args: Any, **kwargs: Any) -> None:
        super().parse_config_files(*args, **kwargs)
        if getattr(self, "python_requires", None) is not None:
            self.python_requires = str(self.python_requires)
        if getattr(self.metadata, "python_requires", None) is not None:
            self.metadata.python_requires = str(self.metadata.python_requires)


def _tree(folder: str) -> list[tuple[str, list[str]]]:
    """(share/muscle_ros/<dir>, files) for every directory under ``folder``."""
    import os

    out = []
    for root, _dirs, files in os.walk(folder):
        paths = [os.path.join(root, f) for f in sorted(files) if not f.endswith((".pyc",))]
        if paths:
            out.append((os.path.join("share", PACKAGE, root), paths))
    return out


setup(
    distclass=_Distribution,
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/launch", sorted(glob("launch/*.launch.py"))),
        *_tree("config"),
        *_tree("msgs_spec"),
    ],
)
