"""A procedural skin for the synthetic subject: renders look like a face, not a grey blob.

Drawn in the template's own UV layout, per material (ICT keeps one texture per material): skin
with low-frequency tone variation and pores, redder lips inside the outer lip contour, darker
brows along the eyebrow polylines; white sclera with a coloured iris, ivory teeth, pink gums.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import gaussian_filter
from scipy.spatial import cKDTree

from facesynth.render import TexturedMesh, rasterize_uv
from facesynth.texture import _kernel
from facesynth.texture.atlas import push_pull_fill
from facesynth.typing import F32

__all__ = ["procedural_skin"]

SKIN = np.array([0.80, 0.62, 0.52])
LIPS = np.array([0.68, 0.36, 0.36])
BROWS = np.array([0.30, 0.22, 0.18])
FLAT = {
    "M_BackHead": SKIN * 0.95,
    "M_Teeth": np.array([0.90, 0.88, 0.80]),
    "M_GumsTongue": np.array([0.75, 0.40, 0.42]),
    "M_IrisLeft": np.array([0.25, 0.35, 0.50]),
    "M_IrisRight": np.array([0.25, 0.35, 0.50]),
    "M_EyeLashes": np.array([0.35, 0.27, 0.22]),
}


def _surface(mesh: TexturedMesh, tris: NDArray[np.int64], offset: float, size: int):  # type: ignore[no-untyped-def]
    frag = rasterize_uv(mesh.uvs - np.array([offset, 0.0]), mesh.triangle_uvs[tris], (size, size))
    flat, tri, bary, inside = _kernel.gather_texels(frag.triangle, frag.bary, tris)
    points, _ = _kernel.surface_points(tri, bary, mesh.vertices, mesh.triangles, mesh.normals)
    return flat, points, inside


def procedural_skin(
    mesh: TexturedMesh, polylines: dict[str, NDArray[np.int64]], size: int = 512, seed: int = 0
) -> dict[str, F32]:
    """Material name -> (size, size, 3) float32 texture for a mesh in the template's topology."""
    rng = np.random.default_rng(seed)
    v = mesh.vertices
    out: dict[str, F32] = {}
    lip_outer = np.concatenate([polylines["outer_upper_lip"], polylines["outer_lower_lip"]])
    # Brows: distance to the eyebrow polylines, densely resampled so the stroke is continuous.
    dense = []
    for side in ("right_eyebrow", "left_eyebrow"):
        p = v[polylines[side]]
        t = np.linspace(0.0, 1.0, 10, endpoint=False)
        dense.append((p[:-1, None] * (1 - t[None, :, None]) + p[1:, None] * t[None, :, None]).reshape(-1, 3))
    brow_tree = cKDTree(np.concatenate(dense))
    upper, lower = v[polylines["outer_upper_lip"]], v[polylines["outer_lower_lip"]]
    for name, tris, offset in mesh.texture_groups():
        flat, points, inside = _surface(mesh, tris, offset, size)
        tex = np.zeros((size * size, 3), dtype=np.float32)
        if name in FLAT:
            tex[flat] = FLAT[name]
        elif name.startswith("M_Sclera"):
            tex[flat] = (0.92, 0.90, 0.88)
            # An iris disc around the eyeball's front pole.
            centre = points.mean(axis=0)
            front = points[np.argmax(points[:, 2])]
            axis = (front - centre) / np.linalg.norm(front - centre)
            cos = ((points - centre) @ axis) / np.linalg.norm(points - centre, axis=1)
            tex[flat[cos > 0.93]] = (0.25, 0.35, 0.50)
            tex[flat[cos > 0.985]] = (0.05, 0.05, 0.06)
        else:
            tone = gaussian_filter(rng.normal(0, 1, (size, size)), size / 40).ravel()
            pores = rng.normal(0, 1, size * size)
            colour = (
                SKIN[None] * (1.0 + 0.04 * tone[flat, None] / max(tone.std(), 1e-9))
                + 0.015 * pores[flat, None]
            )
            # Lips: inside the outer contour's box and close to the lip polylines.
            # Lips: between the outer lower and upper lip contours (as curves y(x)), in front.
            top = np.interp(points[:, 0], upper[:, 0], upper[:, 1], left=np.inf, right=np.inf)
            bottom = np.interp(points[:, 0], lower[:, 0], lower[:, 1], left=np.inf, right=np.inf)
            in_lips = (points[:, 1] <= top) & (points[:, 1] >= bottom) & np.isfinite(top)
            in_lips &= points[:, 2] > v[lip_outer, 2].min() - 0.3
            colour[in_lips] = LIPS
            d, _ = brow_tree.query(points)
            brow = np.clip(1.4 - d / 0.35, 0.0, 1.0)[:, None]
            colour = (1 - brow) * colour + brow * BROWS
            tex[flat] = colour
        img = tex.reshape(size, size, 3)
        seen = np.zeros(size * size, dtype=bool)
        seen[flat] = True
        push_pull_fill(img, seen.reshape(size, size))
        out[name] = np.clip(img, 0.0, 1.0).astype(np.float32)
        del inside
    return out
