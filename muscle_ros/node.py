"""``python -m muscle_ros.node [--managed] [--ros-args ...]``: run one muscle node."""

from __future__ import annotations

import sys

from muscle_ros.entry import node

if __name__ == "__main__":
    sys.exit(node())
