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

The rest of the mouth's inside comes through the lips the same way where the fit thins them or
presses them in: the mouth's socket (the lining behind the lips) and the upper gums showed as a
dark patch in the middle of UTwente's pressed lips and as a dot of gum above the upper lip in
its smile (two-photograph builds). They are not rigid: :func:`seat_mouth_inside` moves each
vertex back behind the skin where its triangles are less than a lip's thickness in front of it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from facesynth.camera import Camera
from facesynth.checks import as_array
from facesynth.errors import InputError
from facesynth.geometry import similarity_align
from facesynth.render.raster import rasterize
from facesynth.template import Template
from facesynth.typing import F64, I64

__all__ = [
    "SEAT_VIEWS_DEG",
    "TEETH_GROUPS",
    "InsideSeating",
    "TeethSeating",
    "mouth_inside_vertices",
    "seat_mouth_inside",
    "seat_teeth",
    "teeth_in_front",
]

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

# The parts of the mouth's inside that :func:`seat_mouth_inside` keeps behind the lips: all of
# the socket, and of the gums and tongue what lies above the teeth's bite (the upper gums; the
# tongue and the lower gums below it may come out through an open mouth, as the tongue-out
# expressions put them).
INSIDE_PARTS = ("mouth_socket", "gums_and_tongue")
# The views it looks from (degrees about the head's up axis): the oblique ones of
# :data:`SEAT_VIEWS_DEG` look through an open mouth onto the far lips' outside, which puts the
# inside "in front of" skin that is not in front of it.
INSIDE_VIEWS_DEG = (-30.0, 0.0, 30.0)
# A point of the inside in front of the skin by less than this (cm, about a lip's thickness)
# has come through the lips; one further out is seen through the mouth's opening.
LIP_THICKNESS_CM = 1.0
# Rounds of moving back (each vertex by how far it is ahead along the views' rays).
INSIDE_ROUNDS = 6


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


def _views(
    forward: F64, up: F64, centre: F64, azimuths_deg: tuple[float, ...] = SEAT_VIEWS_DEG
) -> list[Camera]:
    cams = []
    for az in np.radians(azimuths_deg):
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


def _worst_ahead(cameras: list[Camera], depths: list[F64], points: F64) -> F64:
    """(N,) how far each point is in front of the skin in the view where it is furthest
    (:func:`_ahead`); -inf where no view has skin behind it."""
    out: F64 = np.max([np.nan_to_num(a, nan=-np.inf) for a in _ahead(cameras, depths, points)], axis=0)
    return out


def _depth_ahead(cameras: list[Camera], depths: list[F64], points: F64) -> float:
    """How far the points reach in front of the skin, worst over the views; <= 0 when the skin
    hides them all (-inf when no view has skin behind any of them)."""
    return float(_worst_ahead(cameras, depths, points).max(initial=-np.inf))


def _renders(
    template: Template, vertices: F64, azimuths_deg: tuple[float, ...] = SEAT_VIEWS_DEG
) -> tuple[list[Camera], list[F64], F64]:
    forward, up, centre = _head_axes(template, vertices)
    cameras = _views(forward, up, centre, azimuths_deg)
    skin = _outer_skin(template, vertices, forward, centre)
    # Back faces culled: through the mouth's opening an oblique view would otherwise see the
    # inside of the far cheek, behind the teeth.
    depths = [rasterize(c, vertices, skin, cull_backfaces=True).depth for c in cameras]
    return cameras, depths, forward


def _in_front(template: Template, V: F64, cameras: list[Camera], depths: list[F64]) -> dict[str, float]:
    out = {}
    for name in TEETH_GROUPS:
        if name in template.rigid_groups:
            seen = _worst_ahead(cameras, depths, V[template.rigid_groups[name]]) > TOLERANCE_CM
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


@dataclass(frozen=True)
class InsideSeating:
    """What :func:`seat_mouth_inside` did.

    Attributes:
        vertices: (V, 3) float64 the mesh with the mouth's inside behind the lips.
        moved: part name -> how many of its vertices moved back.
        depth_cm: part name -> how far in front of the skin the worst of its points that had
            come through the lips was (less than :data:`LIP_THICKNESS_CM`; 0 if none had).
        left: part name -> how many of its points were still through the lips after
            :data:`INSIDE_ROUNDS` rounds (0 when seated).
    """

    vertices: F64
    moved: dict[str, int]
    depth_cm: dict[str, float]
    left: dict[str, int] = field(default_factory=dict)


def mouth_inside_vertices(template: Template) -> dict[str, I64]:
    """Part name -> the vertices of :data:`INSIDE_PARTS` that must stay behind the lips: all of
    the mouth's socket; of the gums and tongue those above the bite (half way between the
    upper teeth's lowest vertex and the lower teeth's highest, in the template; none of them in
    a template without both rows of teeth). Empty for a template without those parts."""
    out: dict[str, I64] = {}
    if not all(p in template.parts for p in INSIDE_PARTS):
        return out
    bite = np.inf
    if all(g in template.rigid_groups for g in TEETH_GROUPS):
        upper, lower = (template.vertices[template.rigid_groups[g], 1] for g in TEETH_GROUPS)
        bite = 0.5 * (float(upper.min()) + float(lower.max()))
    for name in INSIDE_PARTS:
        start, stop = template.parts[name]
        ids = np.arange(start, stop, dtype=np.int64)
        if name == "gums_and_tongue":
            ids = ids[template.vertices[ids, 1] > bite]
        out[name] = ids
    return out


def _inside_owners(ids: I64, tri: I64) -> list[I64]:
    """The points to test of a part, as the vertices each is the mean of ((n, k) index arrays,
    one per kind): its vertices, its triangles' centres and their edges' middles."""
    return [ids[:, None], tri, tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]


def seat_mouth_inside(
    template: Template, vertices: F64, *, clearance_cm: float = CLEARANCE_CM
) -> InsideSeating:
    """Move the mouth's inside (:func:`mouth_inside_vertices`) back behind the lips: where a
    point of it (a vertex, a triangle's centre or an edge's middle) is in front of the skin
    around the mouth in a view of :data:`INSIDE_VIEWS_DEG`, by more than :data:`TOLERANCE_CM`
    and less than :data:`LIP_THICKNESS_CM`, its vertices go straight back along the head's
    forward axis until it is about ``clearance_cm`` behind it (a few rounds; the clearance is
    added once). A triangle whose corners are all behind the skin can still cross it at the
    lips' line, a crease: hence the centres and middles, of the part's own triangles and of those
    stitching it to the face. ``vertices``: (V, 3) float64, template topology; only the part's
    vertices move."""
    V = as_array(vertices, "vertices", template.vertices.shape, finite=True).copy()
    if not (np.isfinite(clearance_cm) and clearance_cm >= 0):
        raise InputError(f"clearance_cm: expected a length >= 0, got {clearance_cm!r}")
    parts = mouth_inside_vertices(template)
    moved = dict.fromkeys(parts, 0)
    depth = dict.fromkeys(parts, 0.0)
    left = dict.fromkeys(parts, 0)
    if not parts:
        return InsideSeating(vertices=V, moved=moved, depth_cm=depth, left=left)
    cameras, depths, forward = _renders(template, V, INSIDE_VIEWS_DEG)  # the skin does not move
    triangles = template.triangles.astype(np.int64)
    for name, ids in parts.items():
        member = np.zeros(len(V), dtype=bool)
        member[ids] = True
        # Its own triangles and those that stitch it to the rest (the socket to the lips): the
        # stitches stretch as the part moves, and cross the lips' line as much.
        tri = triangles[member[triangles].any(axis=1)]
        owners = _inside_owners(ids, tri)
        ever = np.zeros(len(V), dtype=bool)
        for round_ in range(INSIDE_ROUNDS + 1):
            points = np.concatenate([V[o].mean(axis=1) for o in owners])
            ahead = _worst_ahead(cameras, depths, points)
            through = (ahead > TOLERANCE_CM) & (ahead < LIP_THICKNESS_CM)
            if not through.any():
                break
            if round_ == INSIDE_ROUNDS:
                left[name] = int(through.sum())
                break
            if round_ == 0:
                depth[name] = float(ahead[through].max())
            need = np.zeros(len(V))
            start = 0
            for owner in owners:
                hit = np.where(through[start : start + len(owner)], ahead[start : start + len(owner)], 0.0)
                for column in owner.T:
                    np.maximum.at(need, column, hit)
                start += len(owner)
            need[~member] = 0.0
            go = need > 0
            # The clearance once: a later round only makes up what an oblique ray still sees.
            V[go] -= (need[go] + np.where(ever[go], 0.0, clearance_cm))[:, None] * forward
            ever |= go
        moved[name] = int(ever.sum())
    return InsideSeating(vertices=V, moved=moved, depth_cm=depth, left=left)
