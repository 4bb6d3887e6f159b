"""Typed memoryviews of numpy arrays.

``memoryview(arr)`` of a C-contiguous float64 array is a writable view in format ``"d"``
whose items are Python floats; numpy's stubs do not declare the buffer protocol, so the
type checker sees neither that the call is allowed nor the item type.  One cast, here.
"""

from __future__ import annotations

from typing import Any, cast

import numpy as np
from numpy.typing import NDArray

__all__ = ["float_view"]


def float_view(arr: NDArray[np.float64]) -> memoryview[float]:
    """A writable view of ``arr`` (float64, C-contiguous) whose items are floats."""
    return cast("memoryview[float]", memoryview(cast(Any, arr)))
