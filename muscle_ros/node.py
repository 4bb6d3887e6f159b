"""``python -m muscle_ros.node [--ros-args ...]``: run one muscle node."""

from __future__ import annotations

import sys

from muscle_ros.ros.node import main

__all__ = ["main"]

if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
