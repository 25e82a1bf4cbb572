"""The teeth stay behind the lips (beyond the paper, which leaves the teeth's geometry alone).

The fit moves each row of teeth as one similarity transform of the RBF warp at its vertices
(:func:`facesynth.fit.rigid.rigidify`). The teeth sit 1-3 cm inside the head, where the warp is
only an extrapolation of what the targets on the skin say; with many noisy targets around the
mouth (stereo points on the cheeks and chin, lips that the marks leave closed in a smile) it can
carry a row forward through the lips. Measured on UTwente ``subject1`` built from two
photographs: up to 11 % of the upper teeth's vertices in front of the skin seen from -60 to +60
degrees, against 0.4 % for the untouched template; from the side, a user sees the teeth float
in front of the lips. :func:`seat_teeth` moves each row straight back, along the head's forward
axis, until no vertex of it is in front of the skin in any of a few views around the face. A row
the skin already covers does not move.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from facesynth.camera import Camera
from facesynth.checks import as_array
from facesynth.errors import InputError
from facesynth.geometry import similarity_align
from facesynth.render.raster import rasterize
from facesynth.template import Template
from facesynth.typing import F64, I64

__all__ = ["SEAT_VIEWS_DEG", "TEETH_GROUPS", "TeethSeating", "seat_teeth", "teeth_in_front"]

# Rigid groups that must stay inside the mouth (the eyeballs show through the eye openings
# by design, and the tongue may be put out).
TEETH_GROUPS = ("teeth_upper", "teeth_lower")
# Directions the skin must hide the teeth from: azimuths about the head's up axis, degrees.
SEAT_VIEWS_DEG = (-60.0, -30.0, 0.0, 30.0, 60.0)
# How far behind the skin a row ends up (cm), and how close in front of it a vertex may be
# before it counts (the rasterised depth is exact only to a fraction of a pixel).
CLEARANCE_CM = 0.05
TOLERANCE_CM = 0.02
# The bisection for the least shift: its steps, and the most it tries (cm).
BISECTIONS = 12
MAX_SHIFT_CM = 6.0
# The views: this far from the mouth (cm), an image this many pixels across this many cm.
_DISTANCE_CM = 60.0
# A point this far behind the mouth is inside the head (cm): the skin faces away from it.
INSIDE_CM = 8.0
# The skin that hides the teeth: the face within this distance of the mouth's centre (cm).
MOUTH_RADIUS_CM = 4.5
_SIZE_PX = 512
_SPAN_CM = 14.0


@dataclass(frozen=True)
class TeethSeating:
    """What :func:`seat_teeth` did.

    Attributes:
        vertices: (V, 3) float64 the mesh with the teeth moved back.
        shift_cm: group name -> how far it moved back along the head's forward axis (0 when
            the skin already covered it).
        in_front_before: group name -> the share of its vertices in front of the skin before
            (:func:`teeth_in_front`).
        unseated: the groups that even :data:`MAX_SHIFT_CM` back would not hide, left where
            they were.
    """

    vertices: F64
    shift_cm: dict[str, float]
    in_front_before: dict[str, float]
    unseated: tuple[str, ...] = ()


def _head_axes(template: Template, vertices: F64) -> tuple[F64, F64, F64]:
    """(forward, up, mouth centre) of the mesh: the template's +z and +y turned by the similarity
    that takes the template's landmarks onto the mesh's."""
    ids = template.landmarks68
    sim = similarity_align(template.vertices[ids], vertices[ids])
    forward = sim.R @ np.array([0.0, 0.0, 1.0])
    up = sim.R @ np.array([0.0, 1.0, 0.0])
    centre = vertices[ids[48:68]].mean(axis=0)
    return forward, up, centre


def _views(forward: F64, up: F64, centre: F64) -> list[Camera]:
    cams = []
    for az in np.radians(SEAT_VIEWS_DEG):
        side = np.cross(up, forward)
        d = np.cos(az) * forward + np.sin(az) * side  # unit: camera direction from the mouth
        z_cam = -d
        x_cam = np.cross(-up, z_cam)
        x_cam /= np.linalg.norm(x_cam)
        y_cam = np.cross(z_cam, x_cam)
        R = np.stack([x_cam, y_cam, z_cam])
        position = centre + _DISTANCE_CM * d
        f = _SIZE_PX * _DISTANCE_CM / _SPAN_CM
        cams.append(Camera.centred(R, -R @ position, f, _SIZE_PX, _SIZE_PX))
    return cams


def _outer_skin(template: Template, vertices: F64, forward: F64, centre: F64) -> I64:
    """The face's triangles around the mouth (within :data:`MOUTH_RADIUS_CM` of ``centre``) that
    face away from the inside of the head: the skin the teeth must stay behind. The inner sides
    of the lips face the mouth (and the teeth, seen through an open mouth, are rightly in front
    of them), and so does the far cheek seen through it: neither counts."""
    start, stop = template.parts["face"]
    tri = template.triangles.astype(np.int64)
    tri = tri[np.all((tri >= start) & (tri < stop), axis=1)]
    a, b, c = vertices[tri[:, 0]], vertices[tri[:, 1]], vertices[tri[:, 2]]
    normal = np.cross(b - a, c - a)
    inside = centre - INSIDE_CM * forward  # a point well inside the head, behind the mouth
    middle = (a + b + c) / 3.0
    outward = np.einsum("ij,ij->i", normal, middle - inside) > 0
    near = np.linalg.norm(middle - centre, axis=1) < MOUTH_RADIUS_CM
    out: I64 = tri[outward & near]
    return out


def _ahead(cameras: list[Camera], depths: list[F64], points: F64) -> list[F64]:
    """Per view, (N,) how far (cm, along the viewing rays) each point is in front of the skin;
    NaN where its pixel has no skin (the mouth's opening hides nothing and reveals nothing)."""
    out = []
    for cam, depth in zip(cameras, depths, strict=True):
        z = cam.to_camera_frame(points)[:, 2]
        xy = np.round(cam.project(points)).astype(np.int64)
        ok = (xy[:, 0] >= 0) & (xy[:, 0] < cam.width) & (xy[:, 1] >= 0) & (xy[:, 1] < cam.height)
        skin = np.full(len(points), np.inf)
        skin[ok] = depth[xy[ok, 1], xy[ok, 0]]
        out.append(np.where(np.isfinite(skin), skin - z, np.nan))
    return out


def _depth_ahead(cameras: list[Camera], depths: list[F64], points: F64) -> float:
    """How far the points reach in front of the skin, worst over the views; <= 0 when the skin
    hides them all (-inf when no view has skin behind any of them)."""
    worst = [float(np.nanmax(a)) for a in _ahead(cameras, depths, points) if not np.all(np.isnan(a))]
    return max(worst, default=-np.inf)


def _renders(template: Template, vertices: F64) -> tuple[list[Camera], list[F64], F64]:
    forward, up, centre = _head_axes(template, vertices)
    cameras = _views(forward, up, centre)
    skin = _outer_skin(template, vertices, forward, centre)
    # Back faces culled: through the mouth's opening an oblique view would otherwise see the
    # inside of the far cheek, behind the teeth.
    depths = [rasterize(c, vertices, skin, cull_backfaces=True).depth for c in cameras]
    return cameras, depths, forward


def _in_front(template: Template, V: F64, cameras: list[Camera], depths: list[F64]) -> dict[str, float]:
    out = {}
    for name in TEETH_GROUPS:
        if name in template.rigid_groups:
            ahead = _ahead(cameras, depths, V[template.rigid_groups[name]])
            seen = np.any([np.nan_to_num(a, nan=-np.inf) > TOLERANCE_CM for a in ahead], axis=0)
            out[name] = float(seen.mean())
    return out


def teeth_in_front(template: Template, vertices: F64) -> dict[str, float]:
    """Group name -> the share of its vertices in front of the skin (by more than
    :data:`TOLERANCE_CM`) in at least one of the :data:`SEAT_VIEWS_DEG` views: the teeth a
    user would see through the lips. 0 for the untouched ICT template."""
    V = as_array(vertices, "vertices", template.vertices.shape, finite=True)
    cameras, depths, _ = _renders(template, V)
    return _in_front(template, V, cameras, depths)


def seat_teeth(template: Template, vertices: F64, *, clearance_cm: float = CLEARANCE_CM) -> TeethSeating:
    """Move each row of teeth of the fitted mesh ``vertices`` ((V, 3) float64, template
    topology) straight back until the skin hides it from every view of
    :data:`SEAT_VIEWS_DEG`, ``clearance_cm`` behind the skin where it had to move.

    The lips, the rest of the face and the gums and tongue stay where the fit put them; only the
    teeth groups of ``template.rigid_groups`` move, each by one translation (they stay rigid).
    """
    V = as_array(vertices, "vertices", template.vertices.shape, finite=True).copy()
    if not (np.isfinite(clearance_cm) and clearance_cm >= 0):
        raise InputError(f"clearance_cm: expected a length >= 0, got {clearance_cm!r}")
    cameras, depths, forward = _renders(template, V)  # the skin does not move: rendered once
    before = _in_front(template, V, cameras, depths)
    shifts: dict[str, float] = {}
    unseated: list[str] = []
    for name in TEETH_GROUPS:
        if name not in template.rigid_groups:
            continue
        ids = template.rigid_groups[name]
        pts = V[ids]

        def hidden(back: float, pts: F64 = pts) -> bool:
            return _depth_ahead(cameras, depths, pts - back * forward) <= TOLERANCE_CM

        total = 0.0
        if not hidden(0.0):
            # The depth ahead along an oblique ray overstates how far the row must go back
            # (the ray grazes the lips), so the least shift that hides it is bisected for.
            lo, hi = 0.0, min(max(_depth_ahead(cameras, depths, pts), TOLERANCE_CM), MAX_SHIFT_CM)
            while not hidden(hi) and hi < MAX_SHIFT_CM:
                lo, hi = hi, min(2.0 * hi, MAX_SHIFT_CM)
            if not hidden(hi):
                # Not even MAX_SHIFT_CM back hides it: the lips are not where a mouth's are.
                # The row stays where the fit put it, and the result says so.
                unseated.append(name)
                shifts[name] = 0.0
                continue
            for _ in range(BISECTIONS):
                mid = 0.5 * (lo + hi)
                lo, hi = (lo, mid) if hidden(mid) else (mid, hi)
            total = hi + clearance_cm
            V[ids] = pts - total * forward
        shifts[name] = total
    return TeethSeating(vertices=V, shift_cm=shifts, in_front_before=before, unseated=tuple(unseated))
