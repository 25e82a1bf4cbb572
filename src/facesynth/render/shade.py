"""Textured and Lambert-shaded rendering on top of the rasterizer."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import ArrayLike

from facesynth.camera import Camera
from facesynth.checks import as_array
from facesynth.errors import InputError
from facesynth.render import _sample_kernel
from facesynth.render.mesh import TexturedMesh
from facesynth.render.raster import Fragments, rasterize
from facesynth.typing import F32, F64

__all__ = ["downsample", "render_lambert", "render_textured", "sample_texture"]


def sample_texture(texture: ArrayLike, uv: ArrayLike) -> F32:
    """Bilinear texture lookup at (N, 2) UVs (v up; texel row = (1 - v)(H - 1))."""
    tex = np.ascontiguousarray(texture, dtype=np.float32)
    if tex.ndim == 2:
        tex = tex[:, :, None]
    u = np.asarray(uv, dtype=np.float64)
    H, W = tex.shape[:2]
    return _sample_kernel.bilinear(
        tex, np.ascontiguousarray(u[:, 0] * (W - 1)), np.ascontiguousarray((1.0 - u[:, 1]) * (H - 1))
    )


def downsample(image: F64, factor: int) -> F64:
    """Box-filter an (H*f, W*f, ...) image down by ``factor``."""
    if factor == 1:
        return image
    H, W = image.shape[0] // factor, image.shape[1] // factor
    out: F64 = image.reshape(H, factor, W, factor, *image.shape[2:]).mean(axis=(1, 3))
    return out


def render_textured(
    camera: Camera,
    mesh: TexturedMesh,
    texture: ArrayLike | Mapping[str, ArrayLike],
    *,
    supersample: int = 2,
    background: float = 0.0,
    fragments: Fragments | None = None,
    vertex_brightness: ArrayLike | None = None,
) -> tuple[F64, F64]:
    """Render the textured mesh: returns ((H, W, 3) colour, (H, W) coverage in [0, 1]).

    Each pixel is the mean of ``supersample``² samples, so edges and minified textures do not
    alias. Pass precomputed ``fragments`` (at ``supersample`` times the resolution) to reuse them.
    ``vertex_brightness`` (V,) scales the colour, interpolated over the triangles (§3.4: eyes and
    teeth darkened as lids and lips close; :func:`facesynth.texture.parts.opening_brightness`).
    """
    frag = fragments or rasterize(camera, mesh.vertices, mesh.triangles, scale=supersample)
    corner_uvs = mesh.corner_uvs()
    if isinstance(texture, Mapping):
        # One texture per material: shade each material's fragments with its own texture.
        # The output grid is the fragments' over ``supersample`` (given fragments may be finer
        # than the camera: the view-dependent renderer's fallback shades its supersampled grid).
        shape = (frag.triangle.shape[0] // supersample, frag.triangle.shape[1] // supersample)
        colour = np.zeros((*shape, 3))
        coverage = np.zeros(shape)
        for name, tris, u_offset in mesh.texture_groups():
            if name not in texture:
                raise InputError(f"texture: no image for material {name!r} (have {sorted(texture)})")
            mask = np.zeros(len(mesh.triangles), dtype=np.uint8)
            mask[tris] = 1
            shifted = corner_uvs - np.array([u_offset, 0.0])
            c, cov = _sample_kernel.shade_textured(
                frag.triangle, frag.bary, np.ascontiguousarray(shifted), _texture_array(texture[name]),
                supersample, 0.0, mask,
            )  # fmt: skip
            colour += c
            coverage += cov
        colour += background * (1.0 - coverage)[..., None]
    else:
        colour, coverage = _sample_kernel.shade_textured(
            frag.triangle, frag.bary, np.ascontiguousarray(corner_uvs), _texture_array(texture),
            supersample, float(background), np.zeros(0, dtype=np.uint8),
        )  # fmt: skip
    if vertex_brightness is not None:
        b = np.asarray(vertex_brightness, dtype=np.float64).reshape(-1, 1)
        if len(b) != len(mesh.vertices):
            raise InputError(f"vertex_brightness: expected {len(mesh.vertices)} values, got {len(b)}")
        scale = frag.interpolate(b, mesh.triangles)[..., 0]
        scale = np.where(frag.mask, scale, 1.0)
        colour = colour * downsample(scale, supersample)[..., None]
    return colour, coverage


def _texture_array(texture: ArrayLike) -> F32:
    return as_array(texture, "texture", ("H", "W", 3), dtype=np.float32, contiguous=True)


def render_lambert(
    camera: Camera,
    vertices: ArrayLike,
    triangles: ArrayLike,
    *,
    light: ArrayLike | None = None,
    albedo: float = 0.8,
    ambient: float = 0.15,
    supersample: int = 2,
) -> F64:
    """A grey Lambert-shaded preview (H, W); the light defaults to coming from the camera."""
    from facesynth.template.model import vertex_normals

    v = np.asarray(vertices, dtype=np.float64)
    t = np.asarray(triangles, dtype=np.int64)
    frag = rasterize(camera, v, t, scale=supersample)
    n = frag.interpolate(vertex_normals(v, t.astype(np.int32)), t)
    n /= np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-12)
    to_light = -camera.optical_axis if light is None else np.asarray(light, dtype=np.float64)
    to_light = to_light / np.linalg.norm(to_light)
    shade = np.where(frag.mask, ambient + albedo * np.clip(np.abs(n @ to_light), 0.0, 1.0), 0.0)
    return downsample(shade, supersample)
