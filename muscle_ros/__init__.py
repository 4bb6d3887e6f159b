"""muscle_ros: multi-part fusiform muscle models for ROS 2 (Jazzy).

Layers, dependencies one way: ``model`` (numerics only) <- ``recording``
(MCAP, no rclpy) <- ``ros`` (nodes, launcher) <- ``cli``.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["__version__", "CONFIG_DIR", "MSGS_SPEC_DIR"]

__version__ = "0.1.0"


def _data_dir(name: str) -> Path:
    """Locate a data folder: the source tree, or share/muscle_ros of an install."""
    here = Path(__file__).resolve().parent
    for candidate in (here.parent / name, here / "_data" / name):
        if candidate.is_dir():
            return candidate
    import sys

    installed = Path(sys.prefix) / "share" / "muscle_ros" / name
    return installed


CONFIG_DIR = _data_dir("config")
MSGS_SPEC_DIR = _data_dir("msgs_spec")
