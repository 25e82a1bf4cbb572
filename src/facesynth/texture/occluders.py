"""Hair in front of the skin in some photographs and not in others (beyond the paper).

The model has no hair hanging beside the face. Where a bob or a fringe hangs in front of the
cheek, the jaw or the neck in one photograph, the paper's blend (§3.2) paints the hair's colour
onto the skin under it, although another photograph sees that skin bare: nersemble-038 built
from its three views showed dark streaks down the jaw and the neck from every side. Occluders
that only some photographs see are what photo-consistency checks in texture mapping remove
(Waechter, Moehrle and Goesele 2014, "Let there be color!", §4.1: the colours a face takes in
the views that see it are compared, and views far from the consensus are dropped).

With two or three photographs there is rarely a majority to vote with, but there is a prior:
these triangles are skin. Each photograph's typical skin colour is the median of the colours it
gives the candidate triangles (most of them are bare skin in most photographs), its spread the
median distance from that colour; a photograph is dropped from a triangle when its colour
there lies more than :data:`FAR` spreads from its own skin colour while another photograph that
sees the triangle well puts it within :data:`NEAR` of its own. Each photograph is compared with
itself, so exposure and white balance do not matter. Where every photograph sees the same
thing (a beard, a shadow under the jaw, a mole seen by all) nothing is dropped; where only one
photograph sees a triangle, it keeps it.

Only skin away from the features can be a candidate: below the eyebrows (a fringe over the
forehead is the forehead's look from every side), above the collar (:data:`NECK_CM`) and at
least :data:`FEATURE_CLEARANCE_CM` from the marked eyes, eyebrows, nose and lips, whose colours
are not skin's and whose edges a few pixels of misregistration would move.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from facesynth.errors import InputError
from facesynth.render import TexturedMesh
from facesynth.template import Template
from facesynth.texture.atlas import PreparedView, _contribution, split_bands
from facesynth.typing import B

__all__ = [
    "FAR",
    "FEATURE_CLEARANCE_CM",
    "NEAR",
    "NECK_CM",
    "OccluderRejection",
    "occluder_candidates",
    "reject_occluders",
]

# A photograph's colour this many spreads from its own skin colour is not skin ...
FAR = 4.0
# ... when another photograph puts the triangle within this many of its own.
NEAR = 2.0
# The photograph seeing skin must weigh at least this share of the one dropped (a grazing view's
# colour is a smear of its neighbourhood).
MIN_SHARE = 0.15
# Photographs see a triangle well from this share of their largest weight on the candidates.
WELL_SEEN = 0.3
# The colours compared are each photograph's blurred by this Gaussian (pixels): a triangle's
# patch, not a pore.
BLUR_PX = 2.0
# Rings of neighbouring triangles the drop spreads over (see reject_occluders).
EDGE_RINGS = 2
# Candidates end this far (template cm) below the chin: lower, the neck is often the collar's
# (UTwente subject1's plaid shirt starts 1-9 cm below the chin, its colours no skin's), while a
# bob's ends hang beside the jaw and the upper neck (nersemble-038: down to 3.6 cm below it).
NECK_CM = 4.0
# Candidates stay this far (template cm) from the landmarks of the eyes, eyebrows, nose and lips.
FEATURE_CLEARANCE_CM = 1.0
# iBUG-68 points of the eyebrows, nose, eyes and lips (17-67).
_FEATURES = tuple(range(17, 68))
_BROWS = tuple(range(17, 27))


@dataclass(frozen=True)
class OccluderRejection:
    """What :func:`reject_occluders` did.

    Attributes:
        triangle_photos: (T,) int64 bitmask per triangle of the photographs still allowed.
        dropped: photograph name -> how many candidate triangles it was dropped from.
        candidates: how many triangles were candidates.
    """

    triangle_photos: NDArray[np.int64]
    dropped: dict[str, int]
    candidates: int


def occluder_candidates(template: Template, triangles: NDArray[np.integer]) -> B:
    """(T,) bool the triangles (vertex-id triples in the template's topology) that are skin below
    the eyebrows and above the collar, away from the marked features (see the module): those
    where hair hanging in front of the face can be told from the face."""
    tris = np.asarray(triangles, dtype=np.int64)
    out_of_range = tris.size > 0 and (tris.min() < 0 or tris.max() >= template.n_vertices)
    if tris.ndim != 2 or tris.shape[1] != 3 or out_of_range:
        raise InputError(f"triangles: expected (T, 3) vertex ids below {template.n_vertices}")
    v = template.vertices
    skin = np.zeros(template.n_vertices, dtype=bool)
    skin[template.region("face")] = True
    skin[template.region("head_and_neck")] = True
    marks = np.asarray(template.landmarks68)
    brow_y = float(v[marks[list(_BROWS)], 1].min())
    chin_y = float(v[marks[8], 1])
    dist, _ = cKDTree(v[marks[list(_FEATURES)]]).query(v)
    ok = skin & (v[:, 1] < brow_y) & (v[:, 1] > chin_y - NECK_CM) & (dist > FEATURE_CLEARANCE_CM)
    out: B = np.all(ok[tris], axis=1)
    return out


def reject_occluders(
    mesh: TexturedMesh,
    views: Sequence[PreparedView],
    candidates: NDArray[np.bool_],
    triangle_photos: NDArray[np.int64] | None = None,
) -> OccluderRejection:
    """Drop each photograph from the candidate triangles where it sees something other than the
    skin that another photograph sees there (the module's rule).

    Args:
        mesh: the mesh being textured.
        views: its photographs' :func:`facesynth.texture.atlas.prepare_views`.
        candidates: (T,) bool the triangles that may be judged (:func:`occluder_candidates`).
        triangle_photos: (T,) bitmask of the photographs allowed per triangle (default: all).

    Raises:
        InputError: arrays that do not match the mesh's triangles; more than 62 photographs.
    """
    T = len(mesh.triangles)
    K = len(views)
    if K > 62:
        raise InputError("views: at most 62 photographs can be assigned to triangles")
    cand = np.asarray(candidates, dtype=bool)
    if cand.shape != (T,):
        raise InputError(f"candidates: expected ({T},) bool, got shape {cand.shape}")
    everything = (1 << K) - 1
    allowed = (
        np.full(T, everything, dtype=np.int64)
        if triangle_photos is None
        else np.array(triangle_photos, dtype=np.int64)
    )
    if allowed.shape != (T,):
        raise InputError(f"triangle_photos: expected ({T},) bitmasks, got shape {allowed.shape}")
    idx = np.flatnonzero(cand)
    dropped = {view[0].name: 0 for view in views}
    if K < 2 or idx.size == 0:
        return OccluderRejection(allowed, dropped, int(idx.size))
    p = mesh.vertices[mesh.triangles[idx]]
    centres = np.ascontiguousarray(p.mean(axis=1))
    normals = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
    sub_allowed = np.ascontiguousarray(allowed[idx])
    W = np.zeros((K, idx.size))
    C = np.zeros((K, idx.size, 3))
    for k, (photo, zbuf, feather) in enumerate(views):
        blurred = replace(photo, image=split_bands(photo.image, BLUR_PX)[0])
        W[k], C[k] = _contribution(
            blurred, zbuf, feather, centres, normals, store=True, allowed=sub_allowed, bit=k
        )
    spread = np.full((K, idx.size), np.nan)  # each photograph's distance from its own skin colour
    for k in range(K):
        top = W[k].max()
        well = W[k] > WELL_SEEN * top if top > 0 else np.zeros(idx.size, dtype=bool)
        if well.sum() < 10:
            continue
        centre = np.median(C[k, well], axis=0)
        r = np.linalg.norm(C[k] - centre, axis=1)
        scale = float(np.median(r[well]))
        if scale > 0:
            spread[k] = np.where(W[k] > 0, r / scale, np.nan)
    skin_seen = (spread < NEAR) & (W > 0)
    for j in range(K):
        far = (spread[j] > FAR) & (W[j] > 0)
        if not far.any():
            continue
        others = [k for k in range(K) if k != j]
        backed = np.any(skin_seen[others] & (W[others] >= MIN_SHARE * W[j]), axis=0)
        hit = far & backed
        # The hair's edge crosses triangles, and one half in it can still look like skin at its
        # centre: the ring of triangles around the dropped ones goes too wherever another
        # photograph sees skin (left, they drew a thin dark line along the hair's edge down
        # nersemble-038's neck), and a second ring where this photograph's colour is not
        # clearly skin either.
        seen_backed = backed & (W[j] > 0)
        for ring in range(EDGE_RINGS):
            edge = seen_backed if ring == 0 else seen_backed & ~(spread[j] < NEAR)
            near_hit = np.zeros(len(mesh.vertices), dtype=bool)
            near_hit[mesh.triangles[idx[hit]].ravel()] = True
            hit |= near_hit[mesh.triangles[idx]].any(axis=1) & edge
        allowed[idx[hit]] &= ~np.int64(1 << j)
        dropped[views[j][0].name] = int(hit.sum())
    return OccluderRejection(allowed, dropped, int(idx.size))
