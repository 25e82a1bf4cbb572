"""Regional blends (§4.1): the face split into softly feathered regions, a blend per region.

Six regions: forehead and brows, eyes, lower face, each split into the subject's left and
right. Boundaries are horizontal (between the brows and the eyes, between the eyes and the
nose wings, from the template's landmarks) and the midline; each is a cubic ramp ``feather``
wide, so the memberships vary smoothly over the surface and sum to 1 at every vertex.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from facesynth.errors import InputError
from facesynth.expression.blend import weight_column
from facesynth.expression.model import Subject
from facesynth.geometry import cubic_ramp
from facesynth.template import Template
from facesynth.typing import F64

__all__ = ["REGIONS", "region_memberships", "regional_weights"]

REGIONS = (
    "forehead_left",
    "forehead_right",
    "eyes_left",
    "eyes_right",
    "lower_face_left",
    "lower_face_right",
)
DEFAULT_FEATHER_CM = 2.0


def region_memberships(template: Template, feather: float = DEFAULT_FEATHER_CM) -> F64:
    """(6, V) soft membership of every vertex in each of :data:`REGIONS` (columns sum to 1)."""
    if not feather > 0:
        raise InputError(f"feather: expected a positive width, got {feather}")
    v = template.vertices
    L = template.landmarks68
    brow_y = float(v[L[17:27], 1].mean())
    eye_y = float(v[L[36:48], 1].mean())
    wing_y = float(v[L[[31, 35]], 1].mean())
    upper = 0.5 * (brow_y + eye_y)  # between the brows and the eyes
    lower = 0.5 * (eye_y + wing_y)  # between the eyes and the nose wings
    s_up = cubic_ramp((v[:, 1] - upper) / feather + 0.5)
    s_low = cubic_ramp((v[:, 1] - lower) / feather + 0.5)
    left = cubic_ramp(v[:, 0] / feather + 0.5)  # +x is the subject's left
    # Nested so the three bands sum to 1 even where the two ramps overlap.
    bands = [s_low * s_up, s_low * (1.0 - s_up), 1.0 - s_low]
    rows = []
    for band in bands:
        rows += [band * left, band * (1.0 - left)]
    return np.stack(rows)


def regional_weights(
    subject: Subject,
    template: Template,
    sliders: Mapping[str, Mapping[str, float]],
    *,
    feather: float = DEFAULT_FEATHER_CM,
) -> F64:
    """(E, V) weights: each region's blend (:func:`weight_column`), mixed by the memberships.

    ``sliders``: region name -> expression weights; regions not given stay neutral.
    """
    unknown = [r for r in sliders if r not in REGIONS]
    if unknown:
        raise InputError(f"sliders: unknown region(s) {unknown}; the regions are {list(REGIONS)}")
    if subject.n_vertices != template.n_vertices:
        raise InputError("subject: its meshes are not in the template's topology")
    member = region_memberships(template, feather)
    cols = np.stack([weight_column(subject, sliders.get(r, {})) for r in REGIONS], axis=1)  # (E, 6)
    out: F64 = cols @ member
    return out
