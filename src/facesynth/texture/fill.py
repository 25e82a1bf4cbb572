"""Colour for the skin no photograph saw, interpolated over the surface (beyond the paper).

The paper's photographs surround the head (§3); ordinary captures do not. Three photographs from
the front see the face and nothing of the back of the head, behind the ears or under the chin.
Filled in the texture's own layout (push-pull from the nearest seen texels of the same UV
island), such a region takes whatever colour its island's border has, even where that border is
a grazing, outline-ramped view of little weight. The back of the head's island borders the face's
only along seams, so it filled with an average of the shirt and a strip of hair.

Here the fill is made on the mesh instead: each skin vertex that the photographs see well gets its
blended colour (from the photographs' low band, so a vertex is a patch's colour, not one pixel's),
and the colour of every other skin vertex is the harmonic interpolation of those over the
mesh's edges (the discrete Laplace equation with the seen vertices fixed: the smoothest colour
field that agrees with what was seen; Pérez et al. 2003 solve the same equation in the image
plane). It crosses UV seams and materials: the hair seen from the front continues over the
crown, the neck's skin down the neck. In the texture, a texel's colour is
``a C + (1 - a) F``: ``C`` the photographs' blend, ``F`` the fill, and the trust ``a`` ramps
from 0 to 1 as the photographs' total weight ``sum m_k`` goes to :data:`FULL_WEIGHT`
(:func:`fill_trust`). Texels the photographs see well keep their colour, texels no photograph
sees take the fill's, and the grazing, outline-ramped ones in between (where the background's
colour creeps in) lean towards it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.sparse.csgraph import connected_components
from scipy.sparse.linalg import spsolve

from facesynth.errors import InputError
from facesynth.geometry import cubic_ramp
from facesynth.typing import F64

__all__ = [
    "FULL_WEIGHT",
    "KNOWN_WEIGHT",
    "SurfaceFill",
    "fill_trust",
    "harmonic_fill",
    "surface_fill",
    "texel_fill",
]

# Total photograph weight (sum of F_k P_k) at which a vertex's blended colour is taken as known.
# A frontal photograph sees the cheek at about 0.8, the side of the head at 0.1-0.3.
KNOWN_WEIGHT = 0.25
# From this total photograph weight up, a texel's colour is the photographs' alone.
FULL_WEIGHT = 0.3


@dataclass(frozen=True, eq=False)
class SurfaceFill:
    """Per-vertex colour for texels the photographs barely see.

    Attributes:
        colours: (V, 3) float64 colour per vertex; NaN for vertices outside the filled region.
        known: (V,) bool, vertices whose colour came from the photographs (the rest of the
            region's were interpolated).
    """

    colours: F64
    known: NDArray[np.bool_]


def harmonic_fill(
    triangles: NDArray[np.integer], values: F64, known: NDArray[np.bool_], region: NDArray[np.bool_]
) -> F64:
    """(V, C) ``values`` with every vertex of ``region`` that is not ``known`` replaced by the
    harmonic interpolation of the known ones over the edges of ``triangles`` (uniform weights:
    each filled vertex is the mean of its neighbours). Vertices outside ``region`` are NaN; a part
    of the region with no known vertex takes the mean of all known colours, and with no known
    vertex at all the whole region is NaN (nothing to fill from).

    Raises:
        InputError: shapes that disagree.
    """
    tris = np.asarray(triangles, dtype=np.int64)
    vals = np.asarray(values, dtype=np.float64)
    V = len(vals)
    if vals.ndim != 2 or known.shape != (V,) or region.shape != (V,):
        raise InputError(f"values, known, region: expected (V, C), (V,), (V,) with V = {V}")
    if tris.ndim != 2 or tris.shape[1] != 3 or (tris.size and (tris.min() < 0 or tris.max() >= V)):
        raise InputError(f"triangles: expected (T, 3) vertex ids below {V}")
    out = np.full_like(vals, np.nan)
    k_mask = known & region
    out[k_mask] = vals[k_mask]
    if not k_mask.any():
        return out
    inner = tris[region[tris].all(axis=1)]
    edges = np.concatenate([inner[:, [0, 1]], inner[:, [1, 2]], inner[:, [2, 0]]])
    A = sp.coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(V, V)).tocsr()
    A = A + A.T
    A.data[:] = 1.0  # an edge counts once, whichever triangles share it
    unknown = region & ~known
    if not unknown.any():
        return out
    # Unknown vertices with no path to a known one (an island of the mesh nothing saw) would make
    # the system singular: they take the mean colour of what was seen.
    n_comp, label = connected_components(A[region][:, region], directed=False)
    ids = np.nonzero(region)[0]
    has_known = np.zeros(n_comp, dtype=bool)
    has_known[label[k_mask[ids]]] = True
    reachable = np.zeros(V, dtype=bool)
    reachable[ids] = has_known[label]
    out[unknown & ~reachable] = vals[k_mask].mean(axis=0)
    u = np.nonzero(unknown & reachable)[0]
    if len(u) == 0:
        return out
    k = np.nonzero(k_mask)[0]
    degree = np.asarray(A.sum(axis=1)).ravel()
    L_uu = sp.diags(degree[u]) - A[u][:, u]
    rhs = A[u][:, k] @ vals[k]
    solved = spsolve(L_uu.tocsc(), rhs)
    out[u] = np.asarray(solved).reshape(len(u), -1)
    return out


def surface_fill(
    triangles: NDArray[np.integer],
    weights: F64,
    colours: F64,
    region: NDArray[np.bool_],
    known_weight: float = KNOWN_WEIGHT,
) -> SurfaceFill:
    """The fill of the ``region`` (V,) bool: vertices with photograph weight ``weights`` (V,)
    of at least ``known_weight`` keep their blended ``colours`` (V, 3), the rest are interpolated
    (:func:`harmonic_fill`).

    Raises:
        InputError: shapes that disagree, a ``known_weight`` that is not positive.
    """
    w = np.asarray(weights, dtype=np.float64)
    c = np.asarray(colours, dtype=np.float64)
    if w.ndim != 1 or c.shape != (len(w), 3):
        raise InputError(f"weights, colours: expected (V,) and (V, 3), got {w.shape} and {c.shape}")
    if not (np.isfinite(known_weight) and known_weight > 0):
        raise InputError(f"known_weight: expected a positive weight, got {known_weight!r}")
    known = region & (w >= known_weight) & np.all(np.isfinite(c), axis=1)
    filled = harmonic_fill(triangles, np.where(known[:, None], c, 0.0), known, region)
    return SurfaceFill(colours=filled, known=known)


def texel_fill(
    fill: SurfaceFill,
    triangles: NDArray[np.integer],
    texel_tri: NDArray[np.integer],
    bary: NDArray[np.floating],
) -> F64:
    """(N, 3) the fill at texels of triangles ``texel_tri`` with barycentrics ``bary`` (N, 3);
    NaN where a corner has none."""
    corners = np.asarray(triangles, dtype=np.int64)[np.asarray(texel_tri, dtype=np.int64)]
    out: F64 = np.einsum("nk,nkc->nc", np.asarray(bary, dtype=np.float64), fill.colours[corners])
    return out


def fill_trust(weights: F64, full_weight: float = FULL_WEIGHT) -> F64:
    """How much of a texel's colour comes from the photographs rather than the fill, for their
    total weights ``weights`` (N,): the cubic ramp from 0 (unseen) to 1 at ``full_weight``."""
    return cubic_ramp(np.asarray(weights, dtype=np.float64) / full_weight)
