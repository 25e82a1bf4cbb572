"""The generic rig's expression shapes carried onto a person's neutral (beyond the paper):
deformation transfer (Sumner and Popović, SIGGRAPH 2004) on the shared topology.

The paper animates a person by blending the expressions that were photographed (§4). The
ICT-FaceKit template ships 53 ARKit-named expression shapes on the same topology as every
fitted mesh; each says how the *generic* face deforms. Adding the generic displacement to the
person's neutral would move a narrow jaw as far as a wide one and along the generic face's
directions; deformation transfer instead moves every triangle of the person's neutral by the
same local deformation (the 3x3 deformation gradient) that the generic triangle undergoes:

    minimise  sum_t A_t || [x_j - x_i]_{edges of t} - S_t [y_j - y_i]_{edges of t} ||^2
              + eps * sum_v || x_v - (y_v + d_v) ||^2

with ``y`` the person's neutral, ``S_t`` the generic triangle's deformation gradient (its two
edges and its unit normal, before and after, Sumner and Popović §3), ``A_t`` the person's
triangle area and ``d`` the generic displacement. The small ``eps`` term anchors every
separate piece of the mesh (lashes, gums, the lacrimal blend), which the edges alone leave free
to translate, at the place the plain displacement would put it; the edge term decides the
shape. The system's matrix does not depend on the expression, so it is factored once and every
shape is three back-substitutions. Where the generic shape does not move a vertex
(below :data:`STILL_CM`), the person's shape moves it as the generic does.

Rigid parts stay rigid: the eyeballs and each row of teeth (:attr:`Template.rigid_groups`) are
left out of the system and moved by the rotation and the translation (scaled by the person's
size) that the generic part's best rigid fit makes.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.sparse.linalg import factorized

from facesynth.checks import as_array
from facesynth.errors import DegenerateDataError, InputError
from facesynth.geometry import cubic_ramp, similarity_align
from facesynth.template import Template
from facesynth.typing import F64

__all__ = ["ANCHOR_WEIGHT", "STILL_CM", "DeformationTransfer", "TransferResult"]

# eps of the module's objective, relative to the mean edge term per vertex: small enough that
# the edges decide the shape (the generic shapes transferred onto the generic neutral come back
# to 1e-12 cm off the rigid parts, whose generic motion is not quite rigid: 0.23 mm in jawOpen),
# large enough that the factorisation is well conditioned.
ANCHOR_WEIGHT = 1e-3
# Where the generic shape moves a vertex less than this (cm), the person's moves it as the
# generic does (not at all where the generic does not); as transferred from twice this.
STILL_CM = 0.005
# A triangle whose area is below this fraction of the median is left out of the edge term.
DEGENERATE_AREA = 1e-8


@dataclass(frozen=True, eq=False)
class TransferResult:
    """Transferred shapes.

    Attributes:
        names: the shapes, in order.
        vertices: (S, V, 3) float64 the person's mesh making each shape.
        scale: the person's size over the generic's (the rigid parts' translations are scaled
            by it).
    """

    names: tuple[str, ...]
    vertices: F64
    scale: float

    def deltas(self, neutral: F64) -> F64:
        """(S, V, 3) each shape minus ``neutral``."""
        out: F64 = self.vertices - np.asarray(neutral, dtype=np.float64)[None]
        return out


def _frames(vertices: F64, triangles: NDArray[np.int64]) -> F64:
    """(T, 3, 3) per triangle the columns (edge 1, edge 2, unit normal) of Sumner and Popović's
    local frame."""
    p = vertices[triangles]
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    n = np.cross(e1, e2)
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    return np.stack([e1, e2, n], axis=2)


class DeformationTransfer:
    """Deformation transfer from the template onto one person's neutral (the module's method),
    the system factored once for all shapes.

    Args:
        template: the generic neutral (its vertices) and topology.
        neutral: (V, 3) the person's neutral, the template's topology.
    Raises:
        InputError: ``neutral`` not (V, 3) finite.
        DegenerateDataError: the person's mesh has no triangle of positive area.
    """

    def __init__(self, template: Template, neutral: F64) -> None:
        self.template = template
        self.neutral = as_array(neutral, "neutral", template.vertices.shape, finite=True)
        V = template.n_vertices
        rigid = np.zeros(V, dtype=bool)
        for ids in template.rigid_groups.values():
            rigid[ids] = True
        tris = np.asarray(template.triangles, dtype=np.int64)
        tris = tris[~np.any(rigid[tris], axis=1)]
        frames = _frames(self.neutral, tris)
        area = 0.5 * np.linalg.norm(np.cross(frames[:, :, 0], frames[:, :, 1]), axis=1)
        if not np.any(area > 0):
            raise DegenerateDataError("neutral: no triangle has a positive area")
        generic = _frames(np.asarray(template.vertices, dtype=np.float64), tris)
        generic_area = 0.5 * np.linalg.norm(np.cross(generic[:, :, 0], generic[:, :, 1]), axis=1)
        keep = (area > DEGENERATE_AREA * float(np.median(area[area > 0]))) & (
            generic_area > DEGENERATE_AREA * float(np.median(generic_area))
        )
        tris, area, generic = tris[keep], area[keep], generic[keep]
        self._generic_inv = np.linalg.inv(generic)
        self._tris = tris
        self._person_edges = np.stack(
            [
                self.neutral[tris[:, 1]] - self.neutral[tris[:, 0]],
                self.neutral[tris[:, 2]] - self.neutral[tris[:, 0]],
            ],
            axis=1,
        )  # (T, 2, 3)
        # The free vertices: those in the system (not a rigid part).
        free = np.flatnonzero(~rigid)
        index = np.full(V, -1, dtype=np.int64)
        index[free] = np.arange(len(free))
        self._free, self._index = free, index
        T = len(tris)
        w = np.sqrt(area)
        rows = np.repeat(np.arange(2 * T), 2)
        cols = np.empty(4 * T, dtype=np.int64)
        vals = np.empty(4 * T)
        # Edge rows: row 2t + k is (x_{t,j} - x_{t,0}) for j = k + 1.
        cols[0::4] = index[tris[:, 1]]
        cols[1::4] = index[tris[:, 0]]
        cols[2::4] = index[tris[:, 2]]
        cols[3::4] = index[tris[:, 0]]
        vals[0::4], vals[1::4] = w, -w
        vals[2::4], vals[3::4] = w, -w
        D = sp.csr_matrix((vals, (rows, cols)), shape=(2 * T, len(free)))
        self._D = D
        self._w = w
        normal = (D.T @ D).tocsc()
        eps = ANCHOR_WEIGHT * float(normal.diagonal().mean())
        self._eps = eps
        self._solve = factorized((normal + eps * sp.identity(len(free), format="csc")).tocsc())
        tv = np.asarray(template.vertices, dtype=np.float64)
        self.scale = float(
            np.sqrt(((self.neutral - self.neutral.mean(0)) ** 2).sum(1).mean())
            / np.sqrt(((tv - tv.mean(0)) ** 2).sum(1).mean())
        )

    def transfer(self, shape: F64) -> F64:
        """(V, 3) the person's mesh making the generic ``shape`` ((V, 3), the template's
        topology: e.g. :func:`facesynth.template.load_ict_shape`'s)."""
        tmpl = self.template
        generic_neutral = np.asarray(tmpl.vertices, dtype=np.float64)
        target = as_array(shape, "shape", generic_neutral.shape, finite=True)
        S = _frames(target, self._tris) @ self._generic_inv  # (T, 3, 3) deformation gradients
        edges = np.einsum("tij,tkj->tki", S, self._person_edges)  # (T, 2, 3)
        b = (edges * self._w[:, None, None]).reshape(-1, 3)
        anchor = self.neutral[self._free] + (target - generic_neutral)[self._free]
        rhs = self._D.T @ b + self._eps * anchor
        out = self.neutral.copy()
        solved = np.stack([self._solve(rhs[:, k]) for k in range(3)], axis=1)
        # The least squares spreads what the person's gradients cannot all satisfy over the
        # whole piece (jawOpen moved the back of the head by 0.66 mm): where the generic shape
        # barely moves, the person's moves as the generic does (not at all where it does not).
        generic_d = (target - generic_neutral)[self._free]
        motion = np.linalg.norm(generic_d, axis=1)
        keep = cubic_ramp((motion - STILL_CM) / STILL_CM)[:, None]
        out[self._free] = (
            self.neutral[self._free] + keep * (solved - self.neutral[self._free]) + (1.0 - keep) * generic_d
        )
        for ids in tmpl.rigid_groups.values():
            out[ids] = self._rigid(generic_neutral[ids], target[ids], self.neutral[ids])
        return out

    def _rigid(self, generic: F64, moved: F64, person: F64) -> F64:
        """A rigid part of the person moved as the generic part moves: its rotation about the
        part's centre, its centre's translation scaled to the person."""
        if np.allclose(generic, moved, atol=1e-9):
            return person.copy()
        fit = similarity_align(generic, moved, allow_scale=False)
        centre_g, centre_p = generic.mean(axis=0), person.mean(axis=0)
        shift = fit.R @ centre_g + fit.t - centre_g
        out: F64 = (person - centre_p) @ fit.R.T + centre_p + self.scale * shift
        return out

    def transfer_all(self, names: Sequence[str], shapes: F64) -> TransferResult:
        """Every shape of ``shapes`` ((S, V, 3)) transferred, named ``names``."""
        arr = np.asarray(shapes, dtype=np.float64)
        if arr.ndim != 3 or len(arr) != len(names):
            raise InputError(f"shapes: expected ({len(names)}, V, 3) for {len(names)} names, got {arr.shape}")
        out = np.stack([self.transfer(s) for s in arr])
        return TransferResult(names=tuple(names), vertices=out, scale=self.scale)
