"""muscle_ros: multi-part fusiform muscle models for ROS 2 (Jazzy).

Layers, dependencies one way: ``model`` (numerics only) <- ``recording``
(MCAP, no rclpy) <- ``ros`` (nodes, launcher) <- ``cli``.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["__version__", "CONFIG_DIR", "MSGS_SPEC_DIR"]

__version__ = "0.1.0"


def _data_dir(name: str) -> Path:
    """Locate a data folder: the source tree (also an editable install), else
    ``<prefix>/share/muscle_ros/<name>`` of a colcon/ament install, where the
    package sits in ``<prefix>/lib/pythonX.Y/site-packages/muscle_ros``."""
    import sys

    here = Path(__file__).resolve().parent
    candidates = [here.parent / name]
    candidates += [parent / "share" / "muscle_ros" / name for parent in here.parents]
    candidates.append(Path(sys.prefix) / "share" / "muscle_ros" / name)
    for candidate in candidates:
        if (candidate.parent / "package.xml").is_file() or candidate.parent == here.parent:
            if candidate.is_dir():
                return candidate
    return candidates[-1]


CONFIG_DIR = _data_dir("config")
MSGS_SPEC_DIR = _data_dir("msgs_spec")
