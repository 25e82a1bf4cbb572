"""Head silhouettes in the fit (beyond the paper): the model's outline in each photograph is
pulled onto the person mask's outline, so the skull, the hair volume, the ears and the jaw take
the person's shape, not only the marked face.

The paper fits the face to marked points and curves (§2.2, §2.3); outside the face the generic
head stays generic. A person mask (:mod:`facesynth.masks`) says where the head really ends in
every photograph. Each round here:

1. renders the current mesh into each photograph and walks its outer outline every
   ``spacing_px`` pixels;
2. at each step takes the *contour generator* vertex projecting there (a vertex of an edge
   between a face turned towards the camera and one turned away: the points of the surface that
   make the outline), if it lies above the chin (the outline of the neck meets the shoulders and
   the shirt, not the background);
3. looks along the outline's normal, within ``max_shift`` of the head's height, for the nearest
   place where the person mask changes from person to background;
4. makes that a single-view constraint as §2.3 does for a point seen once: the vertex goes to
   the point of that pixel's viewing ray nearest to where it is (it moves across the ray only:
   an outline says nothing about depth);

and adds the displacement the RBF interpolates between these and zero at every vertex already
constrained (marks, stereo points) or held (the inner face), optionally after a change of the
shape modes (:func:`facesynth.fit.prior.fit_shape_change`; off in the build, where it measured
no better). The outline moves over the surface as the mesh moves, so the rounds repeat from
the start's mesh, each finding the contour generator again on the last round's mesh; a round's
outline constraints replace the previous round's.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from facesynth.annotations import Annotations
from facesynth.camera import Camera
from facesynth.errors import InputError
from facesynth.fit.pipeline import FitResult, FitStage, reprojection_rms
from facesynth.fit.prior import fit_shape_change
from facesynth.fit.rbf import KernelName
from facesynth.fit.triangulate import closest_point_on_ray
from facesynth.fit.warp import warp_template
from facesynth.render import rasterize
from facesynth.template import Template
from facesynth.typing import F64, B

__all__ = [
    "SilhouetteMarks",
    "SilhouetteOptions",
    "SilhouetteRefinement",
    "head_triangles",
    "outline_point_targets",
    "refine_with_silhouettes",
    "silhouette_iou",
    "silhouette_marks",
    "silhouette_vertices",
]

# The template's outer head surface: its face and head-and-neck parts (not the eyes, teeth,
# mouth socket or lashes, which never make the head's outline).
HEAD_PARTS = ("face", "head_and_neck")


@dataclass(frozen=True)
class SilhouetteOptions:
    """How :func:`refine_with_silhouettes` pulls the outline.

    Attributes:
        rounds: outline found and the mesh refitted this many times.
        spacing_px: one constraint per this many pixels of outline.
        max_shift: how far the person's outline may lie from the model's, as a fraction of the
            model's height in the photograph; farther, the step is left out (a mask error, a
            hand, the image's edge).
        contour_px: how near an outline step a contour generator vertex must project.
        hold: a template region (:attr:`Template.regions`) whose every ``hold_every``-th vertex
            is held where the start put it (None: only the start's constrained vertices are).
            The marks and stereo points hold the inner face only at their vertices; between
            them the outline's displacement field still moved it by 0.5 mm on average, which
            cost 0.6 dB in a held-out view of UTwente (lips-pressed: 27.80 against 28.38 dB
            fitted to the marks alone; 28.36 with the narrow face held) for an outline IoU of
            0.891 against 0.887.
        prior: shape modes changed first (:func:`facesynth.fit.prior.fit_shape_change`), ``()``
            for the RBF alone (the build's choice: LPS whole head 2.28 mm, 2.32 with the modes).
        smoothing, kernel: as :func:`facesynth.fit.fit_annotations`.
        frame_bound: where the person goes on from the model's outline up to the image's top
            edge (hair cut off by the frame), pull the outline out to the edge: the head ends
            beyond it. Without it the outline there is left as the template has it.
    """

    rounds: int = 3
    spacing_px: float = 6.0
    max_shift: float = 0.08
    contour_px: float = 2.5
    hold: str | None = "narrow_face"
    hold_every: int = 12
    smoothing: float = 0.0
    prior: tuple[str, ...] = ()
    kernel: KernelName = "paper"
    frame_bound: bool = True

    def __post_init__(self) -> None:
        if not (isinstance(self.rounds, int) and 1 <= self.rounds <= 20):
            raise InputError(f"rounds: expected 1..20, got {self.rounds!r}")
        if not 0.5 <= self.spacing_px <= 100.0:
            raise InputError(f"spacing_px: expected 0.5..100 pixels, got {self.spacing_px!r}")
        if not 0.0 < self.max_shift <= 0.5:
            raise InputError(f"max_shift: expected a fraction in (0, 0.5], got {self.max_shift!r}")
        if not 0.5 <= self.contour_px <= 20.0:
            raise InputError(f"contour_px: expected 0.5..20 pixels, got {self.contour_px!r}")
        if not (isinstance(self.hold_every, int) and self.hold_every >= 1):
            raise InputError(f"hold_every: expected a positive count, got {self.hold_every!r}")


@dataclass(frozen=True, eq=False)
class SilhouetteMarks:
    """One photograph's silhouette constraints.

    Attributes:
        vertex: (n,) int64 contour generator vertices.
        model_px: (n, 2) where each projects now (on the model's outline).
        target_px: (n, 2) the person's outline along the model outline's normal.
        steps: outline steps walked; those without a mark found no contour vertex above the
            chin, or no person outline within reach.
    """

    vertex: NDArray[np.int64]
    model_px: F64
    target_px: F64
    steps: int

    @property
    def shift_px(self) -> F64:
        """(n,) how far each vertex is to move in the image."""
        out: F64 = np.linalg.norm(self.target_px - self.model_px, axis=1)
        return out


def head_triangles(template: Template) -> NDArray[np.int64]:
    """(T, 3) the triangles of the template's outer head surface (:data:`HEAD_PARTS`)."""
    end = max(template.regions[p][1] for p in HEAD_PARTS)
    start = min(template.regions[p][0] for p in HEAD_PARTS)
    t = np.asarray(template.triangles, dtype=np.int64)
    keep = np.all((t >= start) & (t < end), axis=1)
    out: NDArray[np.int64] = t[keep]
    return out


def silhouette_vertices(template: Template) -> B:
    """(V,) bool the vertices that may be pulled onto an outline: the outer head surface at or
    above the chin (iBUG 8) in the template's frame (y up)."""
    v = template.vertices
    chin_y = v[template.landmarks68[8], 1]
    allowed = np.zeros(template.n_vertices, dtype=bool)
    allowed[np.unique(head_triangles(template))] = True
    out: B = allowed & (v[:, 1] >= chin_y)
    return out


def _edges(triangles: NDArray[np.int64]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """(E, 2) vertex pairs of the edges shared by exactly two triangles, and (E, 2) those
    triangles."""
    t = triangles
    e = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    owner = np.tile(np.arange(len(t)), 3)
    e.sort(axis=1)
    key = e[:, 0] * (int(t.max()) + 1) + e[:, 1]
    order = np.argsort(key, kind="stable")
    key, e, owner = key[order], e[order], owner[order]
    starts = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
    counts = np.diff(np.r_[starts, len(key)])
    two = starts[counts == 2]
    return e[two], np.stack([owner[two], owner[two + 1]], axis=1)


def _contour_generator(
    camera: Camera,
    vertices: F64,
    triangles: NDArray[np.int64],
    edges: NDArray[np.int64],
    pairs: NDArray[np.int64],
) -> NDArray[np.int64]:
    """Vertices of the edges between a triangle facing ``camera`` and one facing away."""
    p = vertices[triangles]
    normal = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    facing = np.einsum("tk,tk->t", normal, camera.centre - p.mean(axis=1)) > 0
    fold = facing[pairs[:, 0]] != facing[pairs[:, 1]]
    return np.unique(edges[fold])


def _outline(mask: B) -> list[F64]:
    """The outer outlines of a mask's regions, each (N, 2) pixel positions in order."""
    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    return [c.reshape(-1, 2).astype(np.float64) for c in contours if len(c) >= 8]


def _resample(curve: F64, spacing: float) -> tuple[F64, F64]:
    """Points every ``spacing`` pixels along a closed curve, and the unit tangent at each."""
    closed = np.vstack([curve, curve[:1]])
    seg = np.linalg.norm(np.diff(closed, axis=0), axis=1)
    s = np.r_[0.0, np.cumsum(seg)]
    n = max(int(s[-1] // spacing), 1)
    at = np.arange(n) * (s[-1] / n)
    x = np.interp(at, s, closed[:, 0])
    y = np.interp(at, s, closed[:, 1])
    # The tangent over a few pixels either side (the chain's steps are single pixels).
    span = min(3.0, s[-1] / 4)
    ahead = np.stack([np.interp((at + span) % s[-1], s, closed[:, k]) for k in range(2)], axis=1)
    behind = np.stack([np.interp((at - span) % s[-1], s, closed[:, k]) for k in range(2)], axis=1)
    tangent = ahead - behind
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-12)
    return np.stack([x, y], axis=1), tangent


def _outward(mask: B, points: F64, tangent: F64) -> F64:
    """The unit normal of each outline point that points out of ``mask``."""
    normal = np.stack([tangent[:, 1], -tangent[:, 0]], axis=1)
    h, w = mask.shape
    probe = np.round(points + 2.0 * normal).astype(np.int64)
    probe[:, 0] = np.clip(probe[:, 0], 0, w - 1)
    probe[:, 1] = np.clip(probe[:, 1], 0, h - 1)
    inside = mask[probe[:, 1], probe[:, 0]]
    out: F64 = np.where(inside[:, None], -normal, normal)
    return out


def _person_edge(mask: B, start: F64, normal: F64, reach: float, *, frame_bound: bool = False) -> F64:
    """(n,) the signed distance along ``normal`` from each ``start`` to the nearest place where
    ``mask`` goes from person to background walking outward; NaN where there is none within
    ``reach``. A change at the image's edge does not count (the person may go on beyond it);
    with ``frame_bound``, where the person goes on from the start up to the image's top edge
    within ``reach`` and nothing else is found, the distance to that edge."""
    h, w = mask.shape
    step = 0.5
    t = np.arange(-reach, reach + step, step)
    xy = start[:, None, :] + t[None, :, None] * normal[:, None, :]
    xi = np.round(xy[..., 0]).astype(np.int64)
    yi = np.round(xy[..., 1]).astype(np.int64)
    inside_image = (xi >= 0) & (xi < w) & (yi >= 0) & (yi < h)
    person = np.zeros(xi.shape, dtype=bool)
    person[inside_image] = mask[yi[inside_image], xi[inside_image]]
    leaves = person[:, :-1] & ~person[:, 1:] & inside_image[:, 1:] & inside_image[:, :-1]
    mid = 0.5 * (t[:-1] + t[1:])
    dist = np.where(leaves, np.abs(mid)[None, :], np.inf)
    best = np.argmin(dist, axis=1)
    out: F64 = np.where(np.isfinite(dist[np.arange(len(start)), best]), mid[best], np.nan)
    if frame_bound:
        # The person goes on from the start up to the image's top edge: the head (its hair)
        # ends beyond the frame, at least at it (a bound from one side: never a reason to
        # shrink). Only the top: at the sides and the bottom the person going on to the edge is
        # as likely long hair, shoulders or an arm (nersemble-038's hair to the right edge of
        # its left view pulled the cheek 45 px out).
        outward = t >= 0
        inside_out = inside_image[:, outward]
        # The first sample beyond the image must be beyond its top edge, between its sides
        # (near a top corner a ray can leave through a side).
        rows = np.arange(len(start))
        first_out = np.argmin(inside_out, axis=1)
        leaves_image = ~inside_out[rows, first_out]
        x_out, y_out = xi[:, outward][rows, first_out], yi[:, outward][rows, first_out]
        through_top = leaves_image & (y_out < 0) & (x_out >= 0) & (x_out < w)
        person_on = np.all(person[:, outward] | ~inside_out, axis=1)
        last = np.where(inside_out, t[outward][None, :], -np.inf).max(axis=1)
        out = np.where(np.isnan(out) & through_top & person_on & (last > 0), last, out)
    return out


def silhouette_marks(
    camera: Camera,
    vertices: F64,
    triangles: NDArray[np.int64],
    mask: B,
    allowed: B,
    *,
    spacing_px: float = 6.0,
    max_shift: float = 0.08,
    contour_px: float = 2.5,
    edges: tuple[NDArray[np.int64], NDArray[np.int64]] | None = None,
    frame_bound: bool = True,
) -> SilhouetteMarks:
    """Where the model's outline in one photograph should go: see the module's steps 1-3.

    Args:
        camera: the photograph's camera.
        vertices: (V, 3) the current mesh.
        triangles: (T, 3) its outer surface (:func:`head_triangles`).
        mask: (H, W) bool the person mask (camera.height, camera.width).
        allowed: (V,) bool the vertices that may be marked (:func:`silhouette_vertices`).
        edges: ``triangles``' shared edges and their triangle pairs, when already computed.
        frame_bound: see :class:`SilhouetteOptions` (the same default).

    Raises:
        InputError: a mask whose shape is not the camera's image.
    """
    m = np.asarray(mask, dtype=bool)
    if m.shape != (camera.height, camera.width):
        raise InputError(f"mask: expected shape ({camera.height}, {camera.width}), got {m.shape}")
    empty = SilhouetteMarks(np.zeros(0, np.int64), np.zeros((0, 2)), np.zeros((0, 2)), 0)
    model = rasterize(camera, vertices, triangles).mask
    rows = np.flatnonzero(model.any(axis=1))
    if rows.size == 0 or not m.any():
        return empty
    reach = max_shift * float(rows[-1] - rows[0] + 1)
    e, pairs = _edges(triangles) if edges is None else edges
    generator = _contour_generator(camera, vertices, triangles, e, pairs)
    generator = generator[allowed[generator]]
    if generator.size == 0:
        return empty
    projected = camera.project(vertices[generator])
    tree = cKDTree(projected)
    vertex, model_px, target_px = [], [], []
    steps = 0
    for curve in _outline(model):
        points, tangent = _resample(curve, spacing_px)
        steps += len(points)
        dist, hit = tree.query(points, distance_upper_bound=contour_px)
        found = np.isfinite(dist)
        nearest = np.asarray(hit, dtype=np.int64)
        if not found.any():
            continue
        points, tangent, nearest = points[found], tangent[found], nearest[found]
        normal = _outward(model, points, tangent)
        q = projected[nearest]
        shift = _person_edge(m, q, normal, reach, frame_bound=frame_bound)
        ok = np.isfinite(shift)
        vertex.append(generator[nearest[ok]])
        model_px.append(q[ok])
        target_px.append(q[ok] + shift[ok, None] * normal[ok])
    if not vertex:
        return replace(empty, steps=steps)
    ids = np.concatenate(vertex)
    # One mark per vertex: an outline step pair can find the same vertex.
    _, first = np.unique(ids, return_index=True)
    return SilhouetteMarks(
        vertex=ids[first],
        model_px=np.concatenate(model_px)[first],
        target_px=np.concatenate(target_px)[first],
        steps=steps,
    )


def silhouette_iou(camera: Camera, vertices: F64, triangles: NDArray[np.int64], mask: B, chin: F64) -> float:
    """Intersection over union of the model's coverage and the person mask above the chin.

    Args:
        chin: (3,) the chin's position (the row it projects to bounds the region from below:
            the neck and shoulders below it are not the head).
    """
    m = np.asarray(mask, dtype=bool)
    if m.shape != (camera.height, camera.width):
        raise InputError(f"mask: expected shape ({camera.height}, {camera.width}), got {m.shape}")
    model = rasterize(camera, vertices, triangles).mask
    row = camera.project(np.asarray(chin, dtype=np.float64)[None])[0, 1]
    if not np.isfinite(row):
        raise InputError("chin: behind the camera")
    above = np.arange(camera.height)[:, None] < row
    a, b = model & above, m & above
    union = int((a | b).sum())
    return float((a & b).sum()) / union if union else float("nan")


@dataclass(frozen=True, eq=False)
class SilhouetteRefinement:
    """The fit refined with silhouettes.

    Attributes:
        fit: the last round's fit (``stages`` extended by one stage per round).
        marks: view -> the last round's marks (measured on the mesh before that round's refit).
        marks_per_round: the number of silhouette constraints in each round.
        iou_before: view -> :func:`silhouette_iou` of the start.
        iou_after: view -> the same of the result.
    """

    fit: FitResult
    marks: dict[str, SilhouetteMarks]
    marks_per_round: tuple[int, ...]
    iou_before: dict[str, float] = field(default_factory=dict)
    iou_after: dict[str, float] = field(default_factory=dict)


def refine_with_silhouettes(
    annotations: Annotations,
    template: Template,
    cameras: Mapping[str, Camera],
    masks: Mapping[str, B],
    start: FitResult,
    options: SilhouetteOptions | None = None,
    *,
    views: Sequence[str] | None = None,
) -> SilhouetteRefinement:
    """Pull the model's outline onto the person masks' outlines (the module's steps), keeping
    every constraint of ``start`` (landmarks, curves, stereo points) as it is.

    A vertex that ``start`` already constrains, or that ``options.hold`` holds, is not pulled
    (its marks say more than an outline) and stays where it is. A vertex on the outline in two
    photographs gets the mean of its two points.

    Args:
        annotations: the marks ``start`` was fitted to (each stage reports how far they
            reproject from the refitted mesh).
        cameras: view -> camera (held fixed).
        masks: view -> (H, W) bool person mask, for the views to use.
        start: the fit to refine (its ``targets`` are kept).
        views: which views to use (default: every view with a mask and a camera).

    Raises:
        InputError: a mask for a view without a camera, a mask of the wrong size, no views.
    """
    opts = SilhouetteOptions() if options is None else options
    names = list(masks) if views is None else list(views)
    for v in names:
        if v not in cameras:
            raise InputError(f"masks: no camera for view {v!r}")
        if v not in masks:
            raise InputError(f"views: no mask for view {v!r}")
    if not names:
        raise InputError("masks: no views to take silhouettes from")
    if opts.hold is not None and opts.hold not in template.regions:
        raise InputError(
            f"hold: expected one of the template's regions {sorted(template.regions)}, got {opts.hold!r}"
        )
    triangles = head_triangles(template)
    edges = _edges(triangles)
    held_ids = set(start.targets)
    if opts.hold is not None:
        held_ids |= set(template.region(opts.hold)[:: opts.hold_every].tolist())
    allowed = silhouette_vertices(template)
    allowed[list(held_ids)] = False
    chin = int(template.landmarks68[8])

    def iou(vertices: F64) -> dict[str, float]:
        return {v: silhouette_iou(cameras[v], vertices, triangles, masks[v], vertices[chin]) for v in names}

    before = iou(start.vertices)
    vertices = start.vertices
    stages = list(start.stages)
    counts: list[int] = []
    marks: dict[str, SilhouetteMarks] = {}
    warp = start.warp
    targets = dict(start.targets)
    for round_ in range(1, opts.rounds + 1):
        marks = {
            v: silhouette_marks(
                cameras[v],
                vertices,
                triangles,
                masks[v],
                allowed,
                spacing_px=opts.spacing_px,
                max_shift=opts.max_shift,
                contour_px=opts.contour_px,
                edges=edges,
                frame_bound=opts.frame_bound,
            )
            for v in names
        }
        pulled: dict[int, list[F64]] = {}
        for v, mk in marks.items():
            for vid, px in zip(mk.vertex.tolist(), mk.target_px, strict=True):
                pulled.setdefault(vid, []).append(closest_point_on_ray(cameras[v], px, vertices[vid]))
        counts.append(len(pulled))
        targets = dict(start.targets)
        targets.update({vid: np.mean(p, axis=0) for vid, p in pulled.items()})
        # The outline adds a displacement of the start's mesh that is zero at every vertex the
        # start constrains: the marks and stereo points keep what they said.
        held = {vid: start.vertices[vid] for vid in held_ids}
        held.update({vid: np.mean(p, axis=0) for vid, p in pulled.items()})
        base = start.vertices
        if opts.prior:
            base = fit_shape_change(template, start.vertices, held, modes=opts.prior).vertices
        warp = warp_template(template, held, kernel=opts.kernel, smoothing=opts.smoothing, base_vertices=base)
        vertices = warp.vertices
        stages.append(
            FitStage(
                f"silhouettes {round_}",
                len(targets),
                reprojection_rms(vertices, annotations, cameras),
                single_view=len(pulled),
            )
        )
    fit = FitResult(vertices=vertices, targets=targets, stages=stages, warp=warp)
    return SilhouetteRefinement(
        fit=fit,
        marks=marks,
        marks_per_round=tuple(counts),
        iou_before=before,
        iou_after=iou(vertices),
    )


def outline_point_targets(
    template: Template,
    cameras: Mapping[str, Camera],
    vertices: F64,
    points: Mapping[str, F64],
    *,
    radius_px: float = 20.0,
) -> dict[int, F64]:
    """Points known to lie on the face's outline in a photograph (the detected jawline, iBUG
    0-16) as single-view constraints: each goes to the contour generator vertex of the lower
    narrow face (below the template's nose bridge, y < 0) projecting nearest it, within
    ``radius_px``; the vertex's target is the point of the mark's viewing ray nearest to it
    (§2.3). The detected jawline follows the outline as the face turns, so it says where the
    outline is, not which vertex it is. Measured on UTwente (4 expressions, held-out view):
    +0.01 to +0.20 dB, head IoU +0.00 to +0.008, applied before the mask outlines.

    Args:
        cameras: view -> camera.
        vertices: (V, 3) the current mesh.
        points: view -> (n, 2) pixel positions (NaN rows are skipped); views without a camera
            are skipped.
    Returns:
        vertex id -> (3,) target; a vertex marked in two views gets the mean.
    """
    triangles = head_triangles(template)
    edges = _edges(triangles)
    lower_face = np.zeros(template.n_vertices, dtype=bool)
    lower_face[template.region("narrow_face")] = True
    lower_face &= template.vertices[:, 1] < 0.0
    found: dict[int, list[F64]] = {}
    for view, xy in points.items():
        cam = cameras.get(view)
        pts = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        if cam is None or not len(pts):
            continue
        generator = _contour_generator(cam, vertices, triangles, *edges)
        generator = generator[lower_face[generator]]
        if not generator.size:
            continue
        dist, hit = cKDTree(cam.project(vertices[generator])).query(pts, distance_upper_bound=radius_px)
        dists = np.asarray(dist, dtype=np.float64).reshape(-1)
        for d, i, px in zip(dists, np.asarray(hit, dtype=np.int64).reshape(-1), pts, strict=True):
            if np.isfinite(d):
                vid = int(generator[i])
                found.setdefault(vid, []).append(closest_point_on_ray(cam, px, vertices[vid]))
    return {vid: np.mean(p, axis=0) for vid, p in found.items()}
