"""Feature polylines of the template (§2.3): ordered vertex chains along facial features.

Derived from the mesh, not drawn by hand: eyelids and inner lips are the boundary loops of the
eye and mouth openings split at the corners; eyebrows, outer lips, jawline and nose are
shortest paths (along mesh edges) through the iBUG-68 landmarks; the hairline is the upper part
of the face part's outer border; each ear outline is the side-view convex hull of the ear. Every
chain runs from the subject's right to left (−x to +x) or, for the nose ridge, top to bottom.
The result is stored in ``data/ict_facekit.json`` by :mod:`facesynth.template.derive`.

Also stepping along a polyline by arc length (§2.3, "stepping along them using an arc-length
parametrization"), as :mod:`facesynth.fit.curves` does with drawn curves and
:mod:`facesynth.synth` with the projected polylines it draws.
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np
import scipy.sparse
from numpy.typing import ArrayLike, NDArray
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import ConvexHull

from facesynth.errors import InputError
from facesynth.typing import F64, I64

__all__ = ["POLYLINE_NAMES", "arc_length_fractions", "derive_polylines", "points_along"]

# iBUG-68 landmark chains traced by shortest paths.
LANDMARK_CHAINS: dict[str, list[int]] = {
    "right_eyebrow": [17, 18, 19, 20, 21],
    "left_eyebrow": [22, 23, 24, 25, 26],
    "outer_upper_lip": [48, 49, 50, 51, 52, 53, 54],
    "outer_lower_lip": [48, 59, 58, 57, 56, 55, 54],
    "jawline": list(range(17)),
    "nose_ridge": [27, 28, 29, 30],
    "nose_wings": [31, 32, 33, 34, 35],
}
# Opening loops split at two landmark corners: (landmark at -x end, landmark at +x end).
OPENINGS: dict[str, tuple[int, int]] = {"right_eye": (36, 39), "left_eye": (42, 45), "inner_lip": (60, 64)}
HAIRLINE_MIN_Y = 8.0  # cm: the face border above the temples
EAR_MIN_ABS_X = 8.0  # cm: what sticks out of the head's side

POLYLINE_NAMES = (
    "right_eyebrow",
    "left_eyebrow",
    "right_upper_eyelid",
    "right_lower_eyelid",
    "left_upper_eyelid",
    "left_lower_eyelid",
    "outer_upper_lip",
    "outer_lower_lip",
    "inner_upper_lip",
    "inner_lower_lip",
    "jawline",
    "nose_ridge",
    "nose_wings",
    "hairline",
    "right_ear",
    "left_ear",
)


def _face_triangles(triangles: NDArray[np.int32], face_stop: int) -> NDArray[np.int32]:
    face: NDArray[np.int32] = triangles[triangles.max(axis=1) < face_stop]
    return face


def _edge_graph(vertices: F64, triangles: NDArray[np.int32]) -> scipy.sparse.csr_matrix:
    e = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    w = np.linalg.norm(vertices[e[:, 0]] - vertices[e[:, 1]], axis=1)
    n = len(vertices)
    g = scipy.sparse.coo_matrix((w, (e[:, 0], e[:, 1])), shape=(n, n)).tocsr()
    return g.maximum(g.T)


def _shortest_chain(graph: scipy.sparse.csr_matrix, stops: list[int]) -> list[int]:
    _, pred = dijkstra(graph, directed=False, indices=stops[:-1], return_predecessors=True)
    chain = [stops[0]]
    for k in range(len(stops) - 1):
        path = []
        cur = stops[k + 1]
        while cur != stops[k]:
            path.append(int(cur))
            cur = pred[k, cur]
            if cur < 0:
                raise ValueError(f"no mesh path between vertices {stops[k]} and {stops[k + 1]}")
        chain.extend(reversed(path))
    return chain


def _boundary_loops(triangles: NDArray[np.int32]) -> list[list[int]]:
    e = np.sort(np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]]), axis=1)
    uniq, count = np.unique(e, axis=0, return_counts=True)
    adj: dict[int, list[int]] = defaultdict(list)
    for a, b in uniq[count == 1]:
        adj[int(a)].append(int(b))
        adj[int(b)].append(int(a))
    seen: set[int] = set()
    loops = []
    for start in sorted(adj):
        if start in seen:
            continue
        loop, prev, cur = [start], -1, start
        seen.add(start)
        while True:
            nxt = [n for n in adj[cur] if n != prev and n not in seen]
            if not nxt:
                break
            prev, cur = cur, nxt[0]
            loop.append(cur)
            seen.add(cur)
        loops.append(loop)
    return loops


def _split_loop(vertices: F64, loop: list[int], a: int, b: int) -> tuple[list[int], list[int]]:
    """Split a closed loop at its vertices nearest ``a`` and ``b``: (upper, lower), both -x -> +x."""
    pts = vertices[loop]
    ia = int(np.argmin(np.linalg.norm(pts - vertices[a], axis=1)))
    ib = int(np.argmin(np.linalg.norm(pts - vertices[b], axis=1)))
    n = len(loop)
    one = [loop[(ia + k) % n] for k in range((ib - ia) % n + 1)]
    two = [loop[(ib + k) % n] for k in range((ia - ib) % n + 1)]
    halves = []
    for half in (one, two):
        if vertices[half[0], 0] > vertices[half[-1], 0]:
            half = half[::-1]
        halves.append(half)
    halves.sort(key=lambda h: -float(np.mean(vertices[h, 1])))
    return halves[0], halves[1]


def derive_polylines(
    vertices: F64, triangles: NDArray[np.int32], landmarks68: I64, face_stop: int
) -> dict[str, list[int]]:
    """All feature polylines of :data:`POLYLINE_NAMES`, as ordered template vertex ids.

    ``face_stop`` is the end of the template's face part (vertices [0, face_stop)), on which
    every polyline lies.
    """
    face = _face_triangles(triangles, face_stop)
    graph = _edge_graph(vertices, face)
    lines: dict[str, list[int]] = {}
    for name, chain in LANDMARK_CHAINS.items():
        lines[name] = _shortest_chain(graph, [int(landmarks68[i]) for i in chain])
    loops = _boundary_loops(face)
    outer = max(loops, key=len)
    openings = [lp for lp in loops if lp is not outer]
    for name, (ia, ib) in OPENINGS.items():
        centre = 0.5 * (vertices[landmarks68[ia]] + vertices[landmarks68[ib]])
        loop = min(openings, key=lambda lp: float(np.linalg.norm(vertices[lp].mean(axis=0) - centre)))
        upper, lower = _split_loop(vertices, loop, int(landmarks68[ia]), int(landmarks68[ib]))
        if name == "inner_lip":
            lines["inner_upper_lip"], lines["inner_lower_lip"] = upper, lower
        else:
            side = name.split("_")[0]
            lines[f"{side}_upper_eyelid"], lines[f"{side}_lower_eyelid"] = upper, lower
    # Hairline: the run of the outer border above HAIRLINE_MIN_Y, from -x to +x.
    high = np.array([vertices[v, 1] > HAIRLINE_MIN_Y for v in outer])
    start = int(np.argmin(high))  # a low vertex: the high run does not wrap past it
    rolled = outer[start:] + outer[:start]
    run = [v for v, h in zip(rolled, np.roll(high, -start), strict=True) if h]
    lines["hairline"] = run if vertices[run[0], 0] < vertices[run[-1], 0] else run[::-1]
    for side, sign in (("right", -1.0), ("left", 1.0)):
        ids = np.nonzero(sign * vertices[:face_stop, 0] > EAR_MIN_ABS_X)[0]
        hull = ConvexHull(vertices[ids][:, [2, 1]])  # side view: (z, y)
        ring = [int(ids[k]) for k in hull.vertices]
        top = int(np.argmax(vertices[ring, 1]))
        lines[f"{side}_ear"] = ring[top:] + ring[: top + 1]  # closed, starting at the top
    return {name: lines[name] for name in POLYLINE_NAMES}


def arc_length_fractions(points: ArrayLike) -> F64:
    """(N,) cumulative arc length of a polyline divided by its total, from 0 to 1."""
    p = np.asarray(points, dtype=np.float64)
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    total = float(seg.sum())
    if not total > 0:
        raise InputError("curve: all its points coincide; it has no length to step along")
    out: F64 = np.concatenate([[0.0], np.cumsum(seg) / total])
    return out


def points_along(curve: ArrayLike, fractions: ArrayLike) -> F64:
    """(n, 2) points at the given arc-length fractions (0 = first point, 1 = last) of ``curve``."""
    c = np.asarray(curve, dtype=np.float64)
    if c.ndim != 2 or len(c) < 2:
        raise InputError(f"curve: expected at least 2 points, got {len(c) if c.ndim == 2 else 0}")
    s = arc_length_fractions(c)
    f = np.clip(np.asarray(fractions, dtype=np.float64), 0.0, 1.0)
    out: F64 = np.stack([np.interp(f, s, c[:, k]) for k in range(c.shape[1])], axis=1)
    return out
