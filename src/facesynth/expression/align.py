"""Expressions that move only what the expression moves (beyond the paper).

§4 blends expressions vertex by vertex, and a glTF morph target is an expression's offset from
the neutral. Each expression is fitted on its own (§2), from its own photographs and cameras:
the person's head turned between the photographs (UTwente subject1: 2-5 degrees between the
expressions), the fits' scales differ by a few per cent (the pose's scale is only fixed through
the shape prior), the parts its photographs did not see are the prior's guesses, and its
eyeballs were placed for its own lids. Morphed as they are, the back of the head moved by 2-3
cm and the eyeballs by 2-3 mm (median) on subject1. :func:`align_to_neutral` makes each
expression an expression of the neutral:

1. **Aligned on the face, the expression explained.** The expression is moved by the
   similarity (rotation, translation, scale) that best takes its narrow face (the skin the
   landmarks and the stereo points measure) onto the neutral's plus a combination of
   ICT-FaceKit's 53 expression shapes (weights in [0, 1]), found together by Gauss-Newton
   steps, each a bounded linear least-squares problem, trimmed of the vertices left farthest
   off. The expression's own motion thus does not pull the alignment (on the paper's eight
   synthetic expressions it is exact), which aligning on the least moving skin alone does not
   achieve: on subject1 the sides of the head, fixed by silhouettes and hair, left the faces
   6-13 mm apart and the eyes 7-9 mm; aligned on the face, 2-6 mm and 0.6-1.9 mm.
2. **Only what an expression can move moves.** The shapes say how far any expression can move
   each vertex (its *reach*). A skin vertex keeps none of the expression's offset from the
   neutral below :data:`STILL_CM` (the back of the head), all of it from :data:`MOVING_CM`,
   and from :data:`MEASURED_CM` where the expression's photographs saw it; a smooth share
   between.
3. **What no photograph of the expression saw keeps only that share** (the prior's guess
   there is no better than the neutral's), blended over :data:`SEEN_RINGS` rings of the mesh so
   that no step appears.
4. **The eyeballs are the neutral's** (rigid; the gaze is a separate control,
   :func:`facesynth.expression.gaze_vertices`), and the lids and the sockets' linings are
   seated over them again (:func:`facesynth.fit.seat_eyelids`).

Teeth, gums and tongue, the mouth's lining and the lashes keep the expression's positions (the
fit and the teeth seating placed them for that expression), except that the lining and the upper
gums are seated behind the lips again where the lips moved back towards the neutral's
(:func:`facesynth.fit.teeth.seat_mouth_inside`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from functools import cache

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from facesynth.camera_file import CameraSet
from facesynth.checks import as_array
from facesynth.errors import DegenerateDataError, InputError
from facesynth.expression.model import Expression, Subject
from facesynth.fit.eyelids import seat_eyelids
from facesynth.fit.teeth import seat_mouth_inside
from facesynth.geometry import cubic_ramp, similarity_align
from facesynth.rotation import rodrigues, rotation_angle_deg
from facesynth.template import Template
from facesynth.typing import F64

__all__ = [
    "MOVING_CM",
    "STILL_CM",
    "AlignedExpression",
    "align_subject",
    "align_to_neutral",
    "seen_vertices",
    "still_weights",
]

# Skin the template's expression shapes move by less than this (every shape) is still: the
# back of the head (up to 0.09 cm there: the skin of the neck and the scalp slides a little).
STILL_CM = 0.1
# ... and skin they move by this much or more keeps the expression's own position.
MOVING_CM = 0.3
# ... as does skin they move by this much or more where the expression's photographs saw it
# (the top of the nose, 0.16 cm, is the least moving skin of the face proper).
MEASURED_CM = 0.15
# The alignment is found on this region of the template: the face the photographs measure.
ANCHOR_REGION = "narrow_face"
# Vertices left off by more than this many times the median (the expression shapes cannot
# explain them, or one of the fits is wrong there) do not count in the next step.
TRIM = 2.5
MAX_ROUNDS = 10
# Fewer face vertices seen by both expressions' photographs than this: align on all of them.
MIN_SEEN_ANCHOR = 200
# Rings of the mesh over which "unseen" fades into "seen".
SEEN_RINGS = 6
SKIN_PARTS = ("face", "head_and_neck")
EYEBALL_GROUPS = ("eye_left", "eye_right")


@dataclass(frozen=True, eq=False)
class AlignedExpression:
    """An expression made an expression of the neutral (:func:`align_to_neutral`).

    Attributes:
        vertices: (V, 3) float64 the aligned vertices.
        scale, R, t: the similarity that moved the fitted expression onto the neutral
            (``scale * R @ x + t``; R (3, 3) float64, t (3,) float64 cm).
        rms_cm: RMS distance (cm) of the face vertices used from the neutral plus the
            expression shapes at ``expression_weights``: what the template's shapes cannot
            explain (the fits' disagreement, and what this person does differently).
        used: how many face vertices the alignment used.
        expression_weights: ICT expression shape name -> weight in [0, 1] that explained the
            expression's face.
        kept: (V,) float64 in [0, 1], how much of each vertex's position is the expression's
            (the rest is the neutral's).
        unseen: skin vertices no photograph of the expression saw (None when no photographs
            were given).
    """

    vertices: F64
    scale: float
    R: F64
    t: F64
    rms_cm: float
    used: int
    expression_weights: Mapping[str, float]
    kept: F64
    unseen: int | None

    @property
    def rotation_deg(self) -> float:
        """The alignment's rotation angle (degrees)."""
        return float(rotation_angle_deg(self.R, np.eye(3)))


def still_weights(template: Template) -> F64:
    """(V,) float64 in [0, 1]: the share of an expression's offset from the neutral each vertex
    keeps by how far ICT's expression shapes can move it (0 where every shape moves it less
    than :data:`STILL_CM`, 1 from :data:`MOVING_CM`, a cubic ramp between; on the skin; every
    other part 1, the eyeballs 0)."""
    reach = _expression_reach(template)
    kept = cubic_ramp((reach - STILL_CM) / (MOVING_CM - STILL_CM))
    skin = _skin(template)
    out = np.ones(template.n_vertices)
    out[skin] = kept[skin]
    for group in EYEBALL_GROUPS:
        if group in template.rigid_groups:
            out[template.rigid_groups[group]] = 0.0
    return out


def seen_vertices(template: Template, vertices: F64, cameras: CameraSet) -> NDArray[np.bool_]:
    """(V,) bool: vertices of a front-facing triangle that some camera's z-buffer shows."""
    from facesynth.render import rasterize

    v = as_array(vertices, "vertices", (template.n_vertices, 3), finite=True)
    tris = np.asarray(template.triangles, dtype=np.int64)
    seen = np.zeros(template.n_vertices, bool)
    for cam in cameras.cameras.values():
        # A quarter of the photograph's pixels is plenty to tell which triangles are in front.
        small = cam.replace(
            f=cam.f / 2,
            cx=(cam.cx + 0.5) / 2 - 0.5,
            cy=(cam.cy + 0.5) / 2 - 0.5,
            width=max(cam.width // 2, 1),
            height=max(cam.height // 2, 1),
        )
        frag = rasterize(small, v, tris, cull_backfaces=True)
        shown = np.unique(frag.triangle[frag.triangle >= 0])
        seen[tris[shown].ravel()] = True
    return seen


def align_to_neutral(
    expression: F64,
    neutral: F64,
    template: Template,
    *,
    seen: NDArray[np.bool_] | None = None,
    neutral_seen: NDArray[np.bool_] | None = None,
) -> AlignedExpression:
    """Make the fitted ``expression`` (V, 3) an expression of ``neutral`` (V, 3) (see the
    module's docstring): aligned on the face with the expression explained, its offsets held to
    what an expression can move, its eyeballs the neutral's and, with ``seen`` ((V,) bool, the
    vertices its photographs saw; :func:`seen_vertices`), its unseen skin held further.
    ``neutral_seen``: the neutral's, to align on what both saw.

    Raises:
        InputError: shapes that are not the template's.
        DegenerateDataError: the face region has too few vertices to fix a similarity.
    """
    V = template.n_vertices
    e = as_array(expression, "expression", (V, 3), finite=True)
    n = as_array(neutral, "neutral", (V, 3), finite=True)
    for name, mask in (("seen", seen), ("neutral_seen", neutral_seen)):
        if mask is not None and np.asarray(mask).shape != (V,):
            raise InputError(f"{name}: expected ({V},) bool, got shape {np.asarray(mask).shape}")
    skin = np.zeros(V, bool)
    skin[_skin(template)] = True
    reach = _expression_reach(template)
    face = np.zeros(V, bool)
    face[template.region(ANCHOR_REGION)] = True
    anchor = face.copy()
    if seen is not None and neutral_seen is not None:
        both = face & np.asarray(seen, bool) & np.asarray(neutral_seen, bool)
        if both.sum() >= MIN_SEEN_ANCHOR:
            anchor = both
    ids = np.flatnonzero(anchor)
    if len(ids) < 3:
        raise DegenerateDataError(
            f"the template's {ANCHOR_REGION} has {len(ids)} vertices: nothing to align on"
        )
    scale, R, t, weights, use = _pose_and_expression(e[ids], n[ids], _expression_fields()[:, ids])
    moved = scale * e @ R.T + t
    used = ids[use]
    explained = n[used] + np.tensordot(weights, _expression_fields()[:, used], axes=1)
    rms = float(np.sqrt(np.mean(np.sum((moved[used] - explained) ** 2, axis=1))))

    d = moved - n
    # How much of its offset from the neutral each vertex keeps: all where the template's
    # expressions move it (reach from MOVING_CM) or where they may and the expression's
    # photographs saw it (reach from MEASURED_CM), none where no expression moves it (below
    # STILL_CM), a smooth share between. The fits of two expressions differ by several
    # millimetres all over the face: a mix of the two shapes where both were seen bends the
    # nose and the cheeks (seen in subject1's turntables), so what was seen is the expression's.
    motion = still_weights(template)
    seen_share = np.ones(V)
    unseen = None
    if seen is not None:
        seen_b = np.asarray(seen, bool)
        unseen = int((skin & ~seen_b).sum())
        # Smoothed over the mesh: a few rings inside what was seen it is wholly seen, a few
        # rings outside wholly unseen, and no step between.
        seen_share = cubic_ramp(2.0 * _smooth(seen_b.astype(np.float64), template, SEEN_RINGS) - 0.5)
    measured = seen_share * cubic_ramp((reach - STILL_CM) / (MEASURED_CM - STILL_CM))
    kept = np.where(skin, 1.0 - (1.0 - motion) * (1.0 - measured), motion)
    # The lips moved part way back to the neutral's, the mouth's inside did not: seated again.
    out = seat_eyelids(template, seat_mouth_inside(template, n + kept[:, None] * d).vertices).vertices
    named = dict(zip(_expression_names(), (float(x) for x in weights), strict=True))
    return AlignedExpression(out, scale, R, t, rms, len(used), named, kept, unseen)


def align_subject(
    subject: Subject, template: Template, *, seen: Mapping[str, NDArray[np.bool_]] | None = None
) -> tuple[Subject, dict[str, AlignedExpression]]:
    """Every non-neutral expression of ``subject`` aligned to its neutral
    (:func:`align_to_neutral`). ``seen``: expression name -> (V,) bool seen vertices; by
    default from each expression's cameras (:func:`seen_vertices`) where it has them. Textures
    and photographs are kept; cameras (and their points) move with the alignment, so every
    photograph projects the aligned mesh where it projected the fitted one."""
    neutral = subject.expressions[subject.neutral]
    views: dict[str, NDArray[np.bool_] | None] = {}
    for name, x in subject.expressions.items():
        if seen is not None and name in seen:
            views[name] = np.asarray(seen[name], bool)
        elif x.cameras is not None and x.cameras.cameras:
            views[name] = seen_vertices(template, x.vertices, x.cameras)
        else:
            views[name] = None
    expressions: dict[str, Expression] = {}
    reports: dict[str, AlignedExpression] = {}
    for name, x in subject.expressions.items():
        if name == subject.neutral:
            expressions[name] = x
            continue
        r = align_to_neutral(
            x.vertices, neutral.vertices, template, seen=views[name], neutral_seen=views[subject.neutral]
        )
        reports[name] = r
        cams = x.cameras
        if cams is not None:
            # The cameras move with the head, so each photograph still sees it where it was.
            cams = replace(
                cams,
                cameras={k: c.transformed(r.scale, r.R, r.t) for k, c in cams.cameras.items()},
                points={k: r.scale * r.R @ np.asarray(p, float) + r.t for k, p in cams.points.items()},
            )
        expressions[name] = Expression(name, r.vertices, x.textures, cameras=cams, photos=x.photos)
    return Subject(subject.name, expressions, subject.neutral), reports


def _pose_and_expression(e: F64, n: F64, fields: F64) -> tuple[float, F64, F64, F64, NDArray[np.bool_]]:
    """The similarity taking the expression's face ``e`` (N, 3) onto the neutral's ``n`` (N, 3)
    once the expression is explained by the template's expression shapes ``fields`` (M, N, 3):
    ``scale R e + t = n + sum_m w_m fields_m`` in the least-squares sense with ``w`` in [0, 1],
    by Gauss-Newton steps on the small rotation, scale and translation together with the
    weights (one bounded linear least-squares problem a step), each step trimmed of the vertices
    left farthest off. Returns (scale, R, t, w (M,), the vertices used (N,) bool)."""
    from scipy.optimize import lsq_linear

    M, N = len(fields), len(e)
    sim = similarity_align(e, n)
    scale, R, t = sim.scale, sim.R, sim.t
    w = np.zeros(M)
    use = np.ones(N, bool)
    F = fields.transpose(1, 2, 0).reshape(3 * N, M)  # row 3i + k: vertex i, axis k
    for _ in range(MAX_ROUNDS):
        x = scale * e @ R.T + t
        c = x[use].mean(axis=0)
        xc = x - c
        # d(x) for a small rotation omega, scale sigma and shift tau about c:
        # omega x xc + sigma xc + tau.
        J = np.zeros((N, 3, 7))
        J[:, 0, 1], J[:, 0, 2] = xc[:, 2], -xc[:, 1]
        J[:, 1, 0], J[:, 1, 2] = -xc[:, 2], xc[:, 0]
        J[:, 2, 0], J[:, 2, 1] = xc[:, 1], -xc[:, 0]
        J[:, :, 3] = xc
        J[:, :, 4:] = np.eye(3)
        A = np.concatenate([J.reshape(3 * N, 7), -F], axis=1)
        rows = np.repeat(use, 3)
        lo = np.concatenate([np.full(7, -np.inf), np.zeros(M)])
        hi = np.concatenate([np.full(7, np.inf), np.ones(M)])
        # The same least squares through its normal equations (60 unknowns against thousands
        # of rows): |A s - b|^2 = |U s - U^-T A^T b|^2 + const with A^T A = U^T U.
        Au, bu = A[rows], (n - x).ravel()[rows]
        U = np.linalg.cholesky(Au.T @ Au + 1e-12 * np.eye(M + 7)).T
        sol = lsq_linear(U, np.linalg.solve(U.T, Au.T @ bu), bounds=(lo, hi)).x
        omega, sigma, tau, w = sol[:3], sol[3], sol[4:7], sol[7:]
        dR = rodrigues(omega)
        # x' = (1 + sigma) dR (x - c) + c + tau
        scale, R, t = (1 + sigma) * scale, dR @ R, (1 + sigma) * dR @ (t - c) + c + tau
        x = scale * e @ R.T + t
        off = np.linalg.norm(x - n - np.tensordot(w, fields, axes=1), axis=1)
        keep = off <= TRIM * max(float(np.median(off)), 1e-9)
        step = float(np.linalg.norm(omega)) + abs(sigma) + float(np.linalg.norm(tau)) / 10.0
        if keep.sum() < 3 or (np.array_equal(keep, use) and step < 1e-9):
            break
        use = keep
    return scale, R, t, w, use


def _skin(template: Template) -> NDArray[np.int64]:
    return np.concatenate([template.part_vertices(p) for p in SKIN_PARTS if p in template.parts])


@cache
def _expression_names() -> tuple[str, ...]:
    from facesynth.template.shape_model import mode_fields

    return mode_fields("expression")[0]


@cache
def _expression_fields() -> F64:
    """(53, V, 3) float64 ICT's expression shapes less the neutral (read-only)."""
    from facesynth.template.shape_model import mode_fields

    return mode_fields("expression")[1]


@cache
def _reach() -> F64:
    reach: F64 = np.linalg.norm(_expression_fields(), axis=2).max(axis=0)
    reach.setflags(write=False)
    return reach


def _expression_reach(template: Template) -> F64:
    """(V,) float64 cm: the farthest any of ICT's expression shapes moves each vertex."""
    reach = _reach()
    if reach.shape != (template.n_vertices,):
        raise InputError(f"template: {template.n_vertices} vertices, its expression shapes {reach.shape[0]}")
    return reach


def _smooth(values: F64, template: Template, rings: int) -> F64:
    """``values`` (V,) averaged with their mesh neighbours ``rings`` times."""
    tris = np.asarray(template.triangles, dtype=np.int64)
    V = template.n_vertices
    i = np.concatenate([tris[:, 0], tris[:, 1], tris[:, 2], tris[:, 1], tris[:, 2], tris[:, 0]])
    j = np.concatenate([tris[:, 1], tris[:, 2], tris[:, 0], tris[:, 0], tris[:, 1], tris[:, 2]])
    adjacency = sp.csr_matrix((np.ones(len(i)), (i, j)), shape=(V, V))
    adjacency.data[:] = 1.0  # an edge shared by two triangles counts once
    A = sp.csr_matrix(adjacency + sp.identity(V, format="csr"))
    A = sp.csr_matrix(sp.diags(1.0 / np.asarray(A.sum(axis=1)).ravel()) @ A)
    out = np.asarray(values, dtype=np.float64)
    for _ in range(rings):
        out = np.asarray(A @ out, dtype=np.float64)
    return out
