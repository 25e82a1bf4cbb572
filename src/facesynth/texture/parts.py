"""Parts of the head that need their own photographs and shading (§3.4).

* Eyes and teeth are mostly hidden by lids and lips, and whatever of them a side photograph
  shows is at a grazing angle: they are textured from the single most frontal photograph.
* Ears are seen properly only from the side: each ear is textured from the photographs on its
  own side (azimuth at least 30° toward it), when there are any.
* When eyes close or the mouth closes, less light reaches eyeballs and teeth: their brightness
  is scaled by how open the eyelids and the mouth are (:func:`opening_brightness`).
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from facesynth.errors import InputError
from facesynth.images import Photo
from facesynth.template import Template
from facesynth.template.polylines import EAR_MIN_ABS_X
from facesynth.typing import F64

__all__ = ["frontal_photo", "opening_brightness", "part_photos"]

SIDE_AZIMUTH_DEG = 30.0
# The darkest eyes and teeth get, when fully closed.
MIN_BRIGHTNESS = 0.35


def _directions(photos: Sequence[Photo], centre: F64) -> F64:
    d = np.array([p.camera.centre - centre for p in photos])
    out: F64 = d / np.linalg.norm(d, axis=1, keepdims=True)
    return out


def frontal_photo(photos: Sequence[Photo], centre: F64) -> int:
    """Index of the photograph looking most directly at the face (+z)."""
    if not photos:
        raise InputError("photos: need at least one photograph")
    return int(np.argmax(_directions(photos, centre)[:, 2]))


def part_photos(
    template: Template,
    vertices: F64,
    photos: Sequence[Photo],
    triangles: NDArray[np.integer] | None = None,
) -> NDArray[np.int64]:
    """(T,) bitmask per triangle of the photographs allowed to texture it (§3.4).

    ``triangles`` are vertex-id triples in the template's topology (default: the template's own;
    pass a mesh's when it dropped some, e.g. :meth:`TexturedMesh.from_template`).
    """
    tris = template.triangles if triangles is None else np.asarray(triangles)
    if len(photos) > 62:
        raise InputError("photos: at most 62 photographs can be assigned to parts")
    T = len(tris)
    everything = (1 << len(photos)) - 1
    out = np.full(T, everything, dtype=np.int64)
    face_stop = template.regions["face"][1]
    face = vertices[:face_stop]
    centre = 0.5 * (face.min(axis=0) + face.max(axis=0))
    dirs = _directions(photos, centre)
    front = frontal_photo(photos, centre)
    rigid = np.concatenate(list(template.rigid_groups.values()))
    in_rigid = np.zeros(len(vertices), dtype=bool)
    in_rigid[rigid] = True
    out[in_rigid[tris].all(axis=1)] = 1 << front
    azimuth = np.degrees(np.arctan2(dirs[:, 0], dirs[:, 2]))
    for sign in (-1.0, 1.0):
        side = [k for k in range(len(photos)) if sign * azimuth[k] >= SIDE_AZIMUTH_DEG]
        if not side:
            continue
        mask = sum(1 << k for k in side)
        on_ear = (tris.max(axis=1) < face_stop) & np.all(
            sign * template.vertices[tris, 0] > EAR_MIN_ABS_X, axis=1
        )
        out[on_ear] = mask
    return out


def _midpoint_gap(vertices: F64, upper: NDArray[np.int64], lower: NDArray[np.int64]) -> float:
    a = vertices[upper[len(upper) // 2]]
    b = vertices[lower[len(lower) // 2]]
    return float(np.linalg.norm(a - b))


@functools.cache
def _reference_gaps(template: Template) -> tuple[float, float, float, float]:
    """(eye open, eye closed, mouth closed, mouth open) lid and lip gaps, from the template's
    own neutral, eyeBlink_L and jawOpen shapes."""
    from facesynth.template import load_ict_shape

    neutral = template.vertices
    blink = load_ict_shape("eyeBlink_L")
    jaw = load_ict_shape("jawOpen")
    return (
        _eye_gap(template, neutral, "left"),
        _eye_gap(template, blink, "left"),
        _mouth_gap(template, neutral),
        _mouth_gap(template, jaw),
    )


def _eye_gap(template: Template, v: F64, side: str) -> float:
    return _midpoint_gap(
        v, template.polyline(f"{side}_upper_eyelid"), template.polyline(f"{side}_lower_eyelid")
    )


def _mouth_gap(template: Template, v: F64) -> float:
    return _midpoint_gap(v, template.polyline("inner_upper_lip"), template.polyline("inner_lower_lip"))


def opening_brightness(template: Template, vertices: F64) -> F64:
    """(V,) brightness factor per vertex: 1 everywhere but on eyeballs and teeth, which are
    darkened as their lids or lips close.

    Openness is the gap between the midpoints of the upper and lower eyelid (inner lip)
    polylines, placed between the template's own closed and open shapes (``eyeBlink_L`` and the
    neutral for eyes, the neutral and ``jawOpen`` for the mouth); brightness goes from
    :data:`MIN_BRIGHTNESS` (closed) to 1 (open).
    """
    v = np.asarray(vertices, dtype=np.float64)
    eye_open, eye_closed, mouth_closed, mouth_open = _reference_gaps(template)
    out = np.ones(len(v))
    for side in ("left", "right"):
        openness = (_eye_gap(template, v, side) - eye_closed) / (eye_open - eye_closed)
        out[template.rigid_groups[f"eye_{side}"]] = _factor(openness)
    factor = _factor((_mouth_gap(template, v) - mouth_closed) / (mouth_open - mouth_closed))
    for group in ("teeth_upper", "teeth_lower"):
        out[template.rigid_groups[group]] = factor
    return out


def _factor(openness: float) -> float:
    return float(MIN_BRIGHTNESS + (1.0 - MIN_BRIGHTNESS) * np.clip(openness, 0.0, 1.0))
