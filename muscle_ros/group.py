"""``python -m muscle_ros.group [--managed] [--ros-args ...]``: run one muscle group node."""

from __future__ import annotations

import sys

from muscle_ros.entry import group

if __name__ == "__main__":
    sys.exit(group())
