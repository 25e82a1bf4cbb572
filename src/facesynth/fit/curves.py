"""Drawn curves to feature points (§2.3): "stepping along them using an arc-length parametrization".

A curve the user traces in a photograph corresponds to a template feature polyline. Each
polyline vertex is placed on the drawn curve at the arc-length fraction it has along the
polyline, so the curve becomes one 2D mark per polyline vertex. The fractions are measured on
the polyline as the current mesh projects into that photograph (the paper's arc length, taken
where the drawing was made, so foreshortening does not shift the points); the drawing may go in
either direction and is turned to match the polyline's ends.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from facesynth.camera import Camera
from facesynth.errors import InputError
from facesynth.template.polylines import arc_length_fractions, points_along
from facesynth.typing import F64

__all__ = ["closest_points_on_curve", "curve_marks"]


def curve_marks(
    curve: ArrayLike,
    camera: Camera,
    polyline_vertices: ArrayLike,
    *,
    name: str = "curve",
    slide: bool = False,
) -> tuple[NDArray[np.int64], F64]:
    """2D marks for the polyline vertices that a curve drawn in ``camera``'s image covers.

    A drawing may cover only part of its polyline (the far half of a jawline is hidden in a side
    view): its ends are matched to the polyline vertices projecting nearest them, and only the
    run between those gets marks. The drawing may go in either direction. Closed polylines
    (first vertex = last) are matched whole.

    Args:
        curve: (N, 2) the drawn curve, pixels, N >= 2.
        camera: the photograph's camera.
        polyline_vertices: (n, 3) current 3D positions of the polyline's vertices.
        slide: instead of arc length, take the point of the drawn curve nearest each vertex's
            projection. Arc length fixes where along the curve each vertex sits; once a fit
            has placed them, sliding removes what arc length gets wrong (a curve's points slide
            along it differently in each view, and the views' intersection settles them).
    Returns:
        (indices into the polyline (m,), pixel positions (m, 2)), in polyline order.
    """
    c = np.asarray(curve, dtype=np.float64)
    if c.ndim != 2 or c.shape[1] != 2 or len(c) < 2:
        raise InputError(f"{name}: a drawn curve needs at least 2 [x, y] points")
    pv = np.asarray(polyline_vertices, dtype=np.float64)
    projected = camera.project(pv)
    if not np.all(np.isfinite(projected)):
        raise InputError(f"{name}: part of its polyline lies behind the camera of this image")
    n = len(projected)
    closed = n > 2 and np.allclose(pv[0], pv[-1])
    if closed:
        k0, k1 = 0, n - 1
        forward = np.linalg.norm(c[0] - projected[0]) + np.linalg.norm(c[len(c) // 3] - projected[n // 3])
        backward = np.linalg.norm(c[0] - projected[0]) + np.linalg.norm(
            c[-1 - len(c) // 3] - projected[n // 3]
        )
        if backward < forward:
            c = c[::-1]
    else:
        k0 = int(np.argmin(np.linalg.norm(projected - c[0], axis=1)))
        k1 = int(np.argmin(np.linalg.norm(projected - c[-1], axis=1)))
        if k0 > k1:
            c, k0, k1 = c[::-1], k1, k0
        if k0 == k1:
            raise InputError(
                f"{name}: the drawing covers no stretch of its polyline (both ends meet one vertex)"
            )
    run = np.arange(k0, k1 + 1, dtype=np.int64)
    if slide:
        return run, closest_points_on_curve(c, projected[run])
    return run, points_along(c, arc_length_fractions(projected[run]))


def closest_points_on_curve(curve: ArrayLike, points: ArrayLike) -> F64:
    """(n, 2) the point of the polyline ``curve`` (N, 2) nearest each of ``points`` (n, 2)."""
    c = np.asarray(curve, dtype=np.float64)
    q = np.asarray(points, dtype=np.float64)
    a, b = c[:-1], c[1:]
    ab = b - a
    denom = np.maximum(np.sum(ab * ab, axis=1), 1e-300)
    t = np.clip(np.einsum("nsk,sk->ns", q[:, None, :] - a[None], ab) / denom, 0.0, 1.0)
    foot = a[None] + t[:, :, None] * ab[None]
    best = np.argmin(np.sum((foot - q[:, None, :]) ** 2, axis=2), axis=1)
    out: F64 = foot[np.arange(len(q)), best]
    return out
