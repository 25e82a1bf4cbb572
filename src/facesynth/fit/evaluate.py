"""Shape error of a fitted mesh against ground truth."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from facesynth.geometry import similarity_align
from facesynth.template import template_regions

__all__ = ["MM_PER_UNIT", "face_error_mm"]

# Template units are centimetres.
MM_PER_UNIT = 10.0


def face_error_mm(fitted: ArrayLike, truth: ArrayLike, region: ArrayLike | None = None) -> float:
    """Mean vertex distance over ``region`` after a similarity alignment on that region, in mm.

    ``region`` is vertex ids, by default the template's narrow face (its ``narrow_face``
    region). The alignment removes what photographs cannot fix (absolute scale, the gauge); the
    distance is measured in the truth's scale.
    """
    f = np.asarray(fitted, dtype=np.float64)
    t = np.asarray(truth, dtype=np.float64)
    ids = np.arange(*template_regions()["narrow_face"]) if region is None else np.asarray(region)
    sim = similarity_align(f[ids], t[ids])
    return float(MM_PER_UNIT * np.mean(np.linalg.norm(sim.apply(f[ids]) - t[ids], axis=1)))
