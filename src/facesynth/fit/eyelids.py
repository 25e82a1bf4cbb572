"""The eyelids stay over the eyeballs (beyond the paper, which has no eyeballs).

The fit moves the lids wherever the marks and stereo points say and each eyeball as one
similarity transform of the warp (:func:`facesynth.fit.rigid.rigidify`); nothing keeps the two
apart. Where the photographs put a lid a few millimetres deeper than the warp puts the eyeball
(closed eyes, a squint, a noisy stereo point on a lid) the eyeball pokes through the skin, and a
user sees the white of the eye on a closed lid, with the lid's colour painted on it by the
frontal photograph. Measured: the LPS scan (eyes closed) built from 3 or 16 renders had 76-139
lid vertices per eye inside its eyeball, up to 3.5 mm deep; UTwente ``subject1`` (eyes open)
34-85, up to 2.5 mm in the smile; the template's own blink and squint shapes at most 0.6 mm.

:func:`seat_eyelids` pushes every lid vertex that the template has outside its eyeball back out
along the ray from the eyeball's centre, to the eyeball's surface (plus a clearance), and
spreads the push smoothly over the skin, lid lining and lashes around it, so no crease marks
where it stops. The eyeballs stay where the fit put them (their depth is seen by no photograph;
placing them by the eye corners instead made as many lids cut through them as it mended).

The eye socket's lining (ICT's conjunctiva, a shell 0.2-2 mm around the eyeball, joined to the
lids' margins) is warped with the lids too, and the fit lifted it off its eyeball: by 0.7-1.0
cm on the LPS scan's closed eyes (3 renders), 0.3-0.4 cm on UTwente's open ones, out through the
lids, where a user sees a dark crescent at the eye's outer corner (the LPS held-out render's
sharpest "detail"). It is put back, vertex by vertex along the ray from the eyeball's centre,
at the template's distance from the eyeball; the lids themselves stay where the photographs put
them. Socket pixels seen from -30, 0 and +30 degrees (800 px renders): LPS 3 renders 317, 417,
531 -> 88, 93, 79; 16 renders 78, 0, 0 -> 31, 9, 1; UTwente smile 29, 1, 18 -> 2, 6, 5.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from facesynth.checks import as_array
from facesynth.errors import InputError
from facesynth.template import Template
from facesynth.texture.fill import harmonic_fill
from facesynth.typing import F64, I64

__all__ = ["EYE_GROUPS", "LidSeating", "lids_inside", "seat_eyelids"]

EYE_GROUPS = ("eye_left", "eye_right")
# The lids and the skin around them: vertices of the template this near an eyeball's centre (cm).
LID_RADIUS_CM = 2.5
# A pushed lid ends this far outside its eyeball (cm); a vertex counts as inside when it is
# deeper than TOLERANCE_CM below the least of this clearance and the template's own distance (a
# lid of the template touches its eyeball at the lid's margin).
CLEARANCE_CM = 0.02
TOLERANCE_CM = 0.01
# The eyeball's surface along a direction: the farthest of this many eyeball vertices nearest
# in direction (the eyeball is a sphere with a cornea bulging 2-3 mm out of it).
_NEIGHBOURS = 6
# A lash vertex moves as the inverse-square-distance mean of this many skin vertices nearest it.
_CARRIERS = 4
# The socket's lining is put back onto its eyeball when it stands farther off than this beyond
# the template's distance (cm). (ICT's own blink lifts it by up to 0.28 cm, following the lid it
# closes; put back, it is as hidden. The fit lifted it by 0.3-1.0 cm on the LPS scan's closed
# eyes and UTwente's open ones, through the lids: a dark crescent at the eye's corner.)
LINING_TOLERANCE_CM = 0.01
# Rounds of pushing the lid vertices still inside and solving for the smooth field.
_ROUNDS = 6


@dataclass(frozen=True)
class LidSeating:
    """What :func:`seat_eyelids` did.

    Attributes:
        vertices: (V, 3) float64 the mesh with the lids outside the eyeballs.
        inside_before: eye group -> how many lid vertices were inside it.
        depth_cm: eye group -> how deep the deepest of them was (0 when none).
        lining_lift_cm: eye group -> how far the socket's lining stood farthest off its
            eyeball (beyond the template's distance) before.
    """

    vertices: F64
    inside_before: dict[str, int]
    depth_cm: dict[str, float]
    lining_lift_cm: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True, eq=False)
class _Eye:
    """One eyeball's lids, from the template.

    Attributes:
        ball: (B,) the eyeball's vertices.
        lids: (L,) the face vertices near it that the template has outside it.
        required: (L,) how far outside it each must stay (cm).
        moving: (M,) the skin near it (face, lids' lining, sockets), which the push spreads
            over.
        ring: (R,) the skin vertices next to ``moving`` but beyond it, where the push is zero.
        lining: (S,) the eye socket's vertices (the lining around the eyeball, inside the lids).
        gap: (S,) how far outside the eyeball each lies in the template (cm).
        followers: (F,) the lashes and the like near it (meshes of their own), each moved as
            the weighted mean ``leader_weights`` (F, K) of its nearest skin vertices
            ``leaders`` (F, K).
    """

    ball: I64
    lids: I64
    required: F64
    moving: I64
    ring: I64
    lining: I64
    gap: F64
    followers: I64
    leaders: NDArray[np.int64]
    leader_weights: F64


def _scale(template: Template, vertices: F64, ball: I64) -> float:
    """How much larger the mesh's eyeball is than the template's (the mesh's units may differ)."""

    def size(v: F64) -> float:
        return float(np.linalg.norm(v[ball] - v[ball].mean(axis=0), axis=1).mean())

    return size(vertices) / size(template.vertices)


class _Surface:
    """A fitted eyeball's surface seen from its centre (built once per mesh and eyeball).

    ``excess(points)``: (N,) how far each point lies outside the eyeball (the mesh's units;
    negative inside) along the ray from its centre, and (N, 3) that ray's unit direction.
    """

    def __init__(self, vertices: F64, ball: I64) -> None:
        self.centre = vertices[ball].mean(axis=0)
        d = vertices[ball] - self.centre
        self.radius = np.linalg.norm(d, axis=1)
        self.tree = cKDTree(d / self.radius[:, None])
        self.k = min(_NEIGHBOURS, len(ball))

    def excess(self, points: F64) -> tuple[F64, F64]:
        q = points - self.centre
        rq = np.linalg.norm(q, axis=1)
        u = q / np.maximum(rq, 1e-12)[:, None]
        _, idx = self.tree.query(u, k=self.k)
        surface = self.radius[np.atleast_2d(idx)].max(axis=1) if idx.ndim > 1 else self.radius[idx]
        out: F64 = rq - surface
        return out, u


@functools.cache
def _eyes(template: Template) -> tuple[tuple[str, _Eye], ...]:
    V = template.vertices
    face_start, face_stop = template.parts["face"]
    # The skin of the face, the head and the eye and mouth sockets are one connected mesh (the
    # push spreads over it); lashes and the like are meshes of their own, carried along.
    component = _components(template)
    skin = component == component[face_start]
    out = []
    for name in EYE_GROUPS:
        if name not in template.rigid_groups:
            continue
        ball = np.asarray(template.rigid_groups[name], dtype=np.int64)
        centre = V[ball].mean(axis=0)
        near = np.linalg.norm(V - centre, axis=1) < LID_RADIUS_CM
        for group in template.rigid_groups.values():
            near[group] = False
        moving = np.nonzero(near & skin)[0].astype(np.int64)
        in_moving = np.zeros(len(V), dtype=bool)
        in_moving[moving] = True
        touching = template.triangles[in_moving[template.triangles].any(axis=1)]
        ring = np.setdiff1d(np.unique(touching), moving).astype(np.int64)
        face = moving[(moving >= face_start) & (moving < face_stop)]
        followers = np.nonzero(near & ~skin)[0].astype(np.int64)
        socket_start, socket_stop = template.parts.get("eye_sockets", (0, 0))
        lining = moving[(moving >= socket_start) & (moving < socket_stop)]
        surface = _Surface(V, ball)
        gap, _ = surface.excess(V[lining])
        excess, _ = surface.excess(V[face])
        outside = excess >= 0
        dist, nearest = cKDTree(V[moving]).query(V[followers], k=_CARRIERS)
        weights = 1.0 / np.maximum(np.asarray(dist), 1e-3) ** 2
        eye = _Eye(
            ball=ball,
            lids=face[outside],
            required=np.minimum(excess[outside], CLEARANCE_CM),
            moving=moving,
            ring=ring,
            lining=lining,
            gap=gap,
            followers=followers,
            leaders=moving[np.asarray(nearest, dtype=np.int64)],
            leader_weights=weights / weights.sum(axis=1, keepdims=True),
        )
        out.append((name, eye))
    return tuple(out)


def _components(template: Template) -> NDArray[np.int64]:
    """(V,) the connected part of the template's mesh each vertex belongs to."""
    t = template.triangles.astype(np.int64)
    n = len(template.vertices)
    edges = sp.coo_matrix(
        (np.ones(2 * len(t)), (np.r_[t[:, 0], t[:, 1]], np.r_[t[:, 1], t[:, 2]])), shape=(n, n)
    )
    _, label = connected_components(edges, directed=False)
    out: NDArray[np.int64] = label.astype(np.int64)
    return out


def lids_inside(template: Template, vertices: F64) -> dict[str, tuple[int, float]]:
    """Eye group -> (how many of its lid vertices lie inside the eyeball, how deep the deepest
    is in the template's cm): the white of the eye a user would see through a lid. (0, 0) for
    the template."""
    V = as_array(vertices, "vertices", template.vertices.shape, finite=True)
    return {name: _inside(template, V, eye, _Surface(V, eye.ball)) for name, eye in _eyes(template)}


def _inside(template: Template, V: F64, eye: _Eye, surface: _Surface) -> tuple[int, float]:
    """(how many of ``eye``'s lid vertices of ``V`` are inside its eyeball, the deepest's depth
    in the template's cm)."""
    scale = _scale(template, V, eye.ball)
    excess, _ = surface.excess(V[eye.lids])
    bad = scale * eye.required - excess > scale * TOLERANCE_CM
    return int(bad.sum()), float(max(0.0, -excess[bad].min() / scale)) if bad.any() else 0.0


def seat_eyelids(template: Template, vertices: F64) -> LidSeating:
    """The fitted mesh ``vertices`` ((V, 3) float64, template topology) with every lid vertex
    back outside its eyeball and the eye socket's lining back around it (see the module's
    docstring). Vertices far from the eyes, and the eyeballs, do not move."""
    V = as_array(vertices, "vertices", template.vertices.shape, finite=True).copy()
    if not template.rigid_groups:
        raise InputError("template: it has no eyeballs (rigid_groups) to keep the lids over")
    inside_before: dict[str, int] = {}
    depth: dict[str, float] = {}
    lifted: dict[str, float] = {}
    for name, eye in _eyes(template):
        surface = _Surface(V, eye.ball)  # the eyeballs do not move
        inside_before[name], depth[name] = _inside(template, V, eye, surface)
        scale = _scale(template, V, eye.ball)
        lining_excess, lining_u = surface.excess(V[eye.lining])
        off = lining_excess - scale * eye.gap
        lifted[name] = float(max(0.0, off.max() / scale)) if off.size else 0.0
        off = np.where(off > scale * LINING_TOLERANCE_CM, off, 0.0)
        if not inside_before[name] and not off.any():
            continue
        required = scale * eye.required
        # The push as a displacement field over the face near the eye: the vertices that must
        # come out get their push, the field is harmonic (each vertex its neighbours' mean; the
        # texture fill's solver) over the rest and zero beyond, so it fades out smoothly and a
        # lid keeps its thickness (the lid's lining follows its skin). Vertices the smooth field
        # left inside join the pushed ones and it is solved again. The socket's lining is first
        # put back at the template's distance from the eyeball, on its own: spread over the
        # skin, its pull would move the lids the photographs placed (UTwente: a tenth less of
        # the open eyes seen).
        V[eye.lining] -= off[:, None] * lining_u
        D = np.zeros_like(V)
        fixed = np.zeros(len(V), dtype=bool)
        fixed[eye.ring] = True  # zero there
        fixed[eye.lining] = True
        region = fixed.copy()
        region[eye.moving] = True
        for _ in range(_ROUNDS):
            excess, u = surface.excess(V[eye.lids] + D[eye.lids])
            short = required - excess
            need = short > 0.1 * scale * TOLERANCE_CM
            if not need.any():
                break
            ids = eye.lids[need]
            D[ids] += short[need, None] * u[need]
            fixed[ids] = True
            D = np.nan_to_num(harmonic_fill(template.triangles, D, fixed, region))
        excess, u = surface.excess(V[eye.lids] + D[eye.lids])
        D[eye.lids] += np.maximum(required - excess, 0.0)[:, None] * u
        D[eye.followers] = np.einsum("fk,fkc->fc", eye.leader_weights, D[eye.leaders])
        V[eye.moving] += D[eye.moving]
        V[eye.followers] += D[eye.followers]
    return LidSeating(vertices=V, inside_before=inside_before, depth_cm=depth, lining_lift_cm=lifted)
