"""Array type aliases used across facesynth (floor 1: imports nothing of facesynth).

Shapes are not part of the type; docstrings give them, e.g. ``vertices: (V, 3) float64``.
"""

from __future__ import annotations

from typing import TypeAlias

import numpy as np
from numpy.typing import NDArray

__all__ = ["F32", "F64", "I32", "I64", "U8", "B"]

F64: TypeAlias = NDArray[np.float64]
F32: TypeAlias = NDArray[np.float32]
I64: TypeAlias = NDArray[np.int64]
I32: TypeAlias = NDArray[np.int32]
U8: TypeAlias = NDArray[np.uint8]
B: TypeAlias = NDArray[np.bool_]
