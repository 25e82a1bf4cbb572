"""Small meshes and a brute-force ray caster to check the rasterizer against."""

from __future__ import annotations

import numpy as np

from facesynth.camera import Camera


def box_scene() -> tuple[np.ndarray, np.ndarray]:
    """A quad in front of a larger quad, plus a slanted triangle crossing both (cm)."""
    v = np.array(
        [
            [-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 1.0, 0.0], [-1.0, 1.0, 0.0],  # near quad, z = 0
            [-3.0, -2.0, -5.0], [3.0, -2.0, -5.0], [3.0, 2.0, -5.0], [-3.0, 2.0, -5.0],  # far quad
            [-2.5, 1.5, -6.0], [2.0, 0.5, 1.0], [0.5, -1.8, -2.0],  # slanted triangle
        ]
    )  # fmt: skip
    t = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7], [8, 9, 10]])
    return v, t


def front_camera(width: int = 80, height: int = 60, distance: float = 20.0, f: float = 90.0) -> Camera:
    R = np.diag([1.0, -1.0, -1.0])  # looking down -z from +z
    return Camera.centred(R, -R @ np.array([0.3, 0.2, distance]), f, width, height)


def ray_cast(camera: Camera, vertices: np.ndarray, triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Brute force: (H, W) nearest triangle id (-1 none) and camera depth per pixel centre."""
    ys, xs = np.mgrid[0 : camera.height, 0 : camera.width]
    px = np.stack([xs.ravel(), ys.ravel()], axis=1).astype(float)
    d = camera.ray_directions(px)
    o = camera.centre
    a, b, c = (vertices[triangles[:, k]] for k in range(3))
    e1, e2 = b - a, c - a
    best_t = np.full(len(px), np.inf)
    best_id = np.full(len(px), -1)
    for k in range(len(triangles)):  # Moller-Trumbore, one triangle at a time
        pvec = np.cross(d, e2[k])
        det = pvec @ e1[k]
        ok = np.abs(det) > 1e-12
        inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        tvec = o - a[k]
        u = (pvec @ tvec) * inv
        q = np.cross(tvec, e1[k])
        v = (q @ d.T) * inv if q.ndim == 1 else np.einsum("j,ij->i", q, d) * inv
        t = (q @ e2[k]) * inv
        hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0) & (t < best_t)
        best_t[hit] = t[hit]
        best_id[hit] = k
    depth = np.where(best_id >= 0, best_t * (d @ camera.optical_axis), np.inf)
    return best_id.reshape(camera.height, camera.width), depth.reshape(camera.height, camera.width)
