"""TEMPORARY (until the batch branch lands): subprocesses started by the group tests get the
test-only loop stand-in as muscle_ros.model.batch when the real module is absent."""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
try:
    import _batch_standin

    _batch_standin.install()
except Exception:  # noqa: BLE001 - never break an unrelated interpreter
    pass
