"""muscle_ros: multi-part fusiform muscle models for ROS 2 (Jazzy).

Layers, dependencies one way: ``model`` (numerics only) <- ``recording``
(MCAP, no rclpy) <- ``ros`` (nodes, launcher) <- ``cli``.
"""

from __future__ import annotations

import os
from pathlib import Path

# The model's matrices are tiny (at most ~50 x 50): OpenBLAS threads only add
# synchronisation to them, and a real-time process must not spin BLAS threads
# beside its controller (measurement: docs/batch_layout.md).  Takes effect when
# muscle_ros is imported before numpy; an explicit OPENBLAS_NUM_THREADS wins.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

__all__ = ["__version__", "CONFIG_DIR", "MSGS_SPEC_DIR"]

__version__ = "0.1.0"


def _data_dir(name: str) -> Path:
    """Locate a data folder: the source tree (also an editable install), else
    ``<prefix>/share/muscle_ros/<name>`` of a colcon/ament install, where the
    package sits in ``<prefix>/lib/pythonX.Y/site-packages/muscle_ros``."""
    import sys

    here = Path(__file__).resolve().parent
    source = here.parent / name
    if source.is_dir():
        return source
    # an installed share/muscle_ros is recognised by its package.xml
    shares = [p / "share" / "muscle_ros" for p in (*here.parents, Path(sys.prefix))]
    for share in shares:
        if (share / "package.xml").is_file() and (share / name).is_dir():
            return share / name
    return shares[-1] / name

CONFIG_DIR = _data_dir("config")
MSGS_SPEC_DIR = _data_dir("msgs_spec")
