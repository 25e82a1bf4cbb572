"""Rigid parts stay rigid: eyeballs and teeth follow the warp as similarity transforms."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray

from facesynth.geometry import similarity_align
from facesynth.typing import F64

__all__ = ["rigidify"]


def rigidify(
    original: F64, warped: F64, groups: Mapping[str, NDArray[np.int64]], *, allow_scale: bool = True
) -> F64:
    """Replace each group's warped vertices by the best similarity image of its original ones.

    An RBF warp bends everything it touches; an eyeball must stay a sphere (so it can rotate in
    its socket for gaze) and teeth must not shear. For each group the similarity (or, with
    ``allow_scale=False``, rigid) transform closest to the warp at its vertices is fitted
    (Umeyama 1991) and applied to the group's original vertices.

    Args:
        original: (V, 3) vertices before the warp.
        warped: (V, 3) vertices after it.
        groups: name -> vertex ids moving as one body.
    Returns:
        (V, 3) a copy of ``warped`` with the groups made rigid.
    """
    out = warped.copy()
    for ids in groups.values():
        sim = similarity_align(original[ids], warped[ids], allow_scale=allow_scale)
        out[ids] = sim.apply(original[ids])
    return out
