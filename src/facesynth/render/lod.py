"""A lighter level of detail for real-time views: fewer triangles over the same vertices.

Software rasterizers (headless Chromium's SwiftShader, weak laptops) pay per triangle, and the
template has 51k of them. :func:`coarser_triangles` decimates a triangle list by quadric edge
collapses (Garland & Heckbert 1997, through ``fast-simplification``) but keeps only *half-edge*
collapses' outcome: every remaining vertex is one of the original vertices, at its original
position. The coarse triangles therefore index the same vertex buffer, so blending, UVs and
textures stay exactly those of the full mesh; borders (UV seams, holes) are kept, so no cracks
open between texture islands.
"""

from __future__ import annotations

import threading

import numpy as np
from numpy.typing import ArrayLike, NDArray

from facesynth.checks import as_array
from facesynth.errors import InputError

__all__ = ["coarser_triangles"]

# fast-simplification is not safe to call from two threads at once (concurrent calls raised
# IndexError in the studio's server): one simplification at a time.
_SIMPLIFY = threading.Lock()


def coarser_triangles(vertices: ArrayLike, triangles: ArrayLike, keep: float) -> NDArray[np.int64]:
    """(T', 3) triangles over the same vertex ids as ``triangles`` ((T, 3)), about ``keep`` x T
    of them (0 < keep <= 1), none degenerate; ``vertices``: (V, 3) positions."""
    import fast_simplification

    if not 0.0 < keep <= 1.0:
        raise InputError(f"keep: expected a fraction in (0, 1], got {keep}")
    tris = as_array(triangles, "triangles", ("T", 3), dtype=np.int64)
    pts = np.asarray(vertices, dtype=np.float64)
    if keep == 1.0 or len(tris) < 16:
        return tris.copy()
    used, local = np.unique(tris, return_inverse=True)
    local = local.reshape(-1, 3)
    with _SIMPLIFY:
        _, _, collapses = fast_simplification.simplify(
            pts[used], local, target_reduction=1.0 - keep, return_collapses=True, preserve_border=True
        )
    # collapses[i] = [i0, i1]: i1 merged into i0. Follow the chains to each survivor.
    survivor = np.arange(len(used), dtype=np.int64)
    c = np.asarray(collapses, dtype=np.int64).reshape(-1, 2)
    survivor[c[:, 1]] = c[:, 0]
    while True:
        nxt = survivor[survivor]
        if np.array_equal(nxt, survivor):
            break
        survivor = nxt
    out = survivor[local]
    ok = (out[:, 0] != out[:, 1]) & (out[:, 1] != out[:, 2]) & (out[:, 0] != out[:, 2])
    out = out[ok]
    _, first = np.unique(np.sort(out, axis=1), axis=0, return_index=True)
    out = out[np.sort(first)]
    result: NDArray[np.int64] = used[out]
    return result
