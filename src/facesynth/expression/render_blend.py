"""Rendering a blend (§4): the blended geometry, textured by blending every expression's texture
per fragment with the interpolated per-vertex weights (Gouraud), eyes turned for gaze."""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import ArrayLike, NDArray

from facesynth.camera import Camera
from facesynth.errors import InputError
from facesynth.expression.blend import blend_vertices
from facesynth.expression.model import Subject
from facesynth.render import TexturedMesh, downsample, rasterize, render_textured
from facesynth.rotation import rodrigues

__all__ = ["gaze_vertices", "render_blend"]

F64 = NDArray[np.float64]


def gaze_vertices(
    vertices: F64, groups: dict[str, NDArray[np.int64]], yaw_deg: float, pitch_deg: float
) -> F64:
    """Turn both eyeballs about their centres: ``yaw`` toward the subject's left, ``pitch`` up."""
    out = vertices.copy()
    R = rodrigues([0.0, np.radians(yaw_deg), 0.0]) @ rodrigues([-np.radians(pitch_deg), 0.0, 0.0])
    for name in ("eye_left", "eye_right"):
        ids = groups[name]
        centre = vertices[ids].mean(axis=0)
        out[ids] = (vertices[ids] - centre) @ R.T + centre
    return out


def render_blend(
    camera: Camera,
    subject: Subject,
    weights: ArrayLike,
    mesh: TexturedMesh,
    *,
    gaze_deg: tuple[float, float] = (0.0, 0.0),
    rigid_groups: dict[str, NDArray[np.int64]] | None = None,
    supersample: int = 2,
    background: float = 0.0,
    head_pose: tuple[ArrayLike, ArrayLike] | None = None,
) -> F64:
    """(H, W, 3) image of the blend ``weights`` ((E,) or (E, V)) of ``subject``.

    ``mesh`` gives the topology, UVs and materials (e.g. :meth:`TexturedMesh.from_template`).
    Each expression with weight anywhere is shaded with its own textures on the blended
    geometry and added in proportion to its interpolated weight (the paper renders the blended
    geometry once per expression texture and blends the images: the same sum); the result is
    clipped to [0, 1], which keeps extrapolated blends in gamut. ``head_pose`` = (rotation_deg
    (3,) as yaw, pitch, roll; translation (3,)) moves the head about the centre of its face.
    """
    W = np.asarray(weights, dtype=np.float64)
    if W.ndim == 1:
        W = np.repeat(W[:, None], subject.n_vertices, axis=1)
    vertices = blend_vertices(subject, W)
    if gaze_deg != (0.0, 0.0):
        if rigid_groups is None:
            raise InputError("gaze: needs the template's rigid groups (eyeballs)")
        vertices = gaze_vertices(vertices, rigid_groups, *gaze_deg)
    if head_pose is not None:
        yaw, pitch, roll = np.radians(np.asarray(head_pose[0], dtype=np.float64))
        R = rodrigues([0.0, yaw, 0.0]) @ rodrigues([-pitch, 0.0, 0.0]) @ rodrigues([0.0, 0.0, roll])
        centre = vertices[: min(len(vertices), 9409)].mean(axis=0)
        vertices = (vertices - centre) @ R.T + centre + np.asarray(head_pose[1], dtype=np.float64)
    blended = dataclasses.replace(mesh, vertices=vertices)
    frag = rasterize(camera, vertices, mesh.triangles, scale=supersample)
    acc = np.zeros((*frag.triangle.shape, 3))
    # Expressions that share their textures (as a synthetic subject's do) are shaded once, with
    # their weights summed: the same sum, fewer passes.
    groups: dict[tuple[tuple[str, int], ...], tuple[str, F64]] = {}
    for e, name in enumerate(subject.names):
        if not np.any(W[e] != 0):
            continue
        textures = subject.expressions[name].textures
        if not textures:
            raise InputError(f"expression {name!r} has no texture to render with")
        key = tuple(sorted((m, id(a)) for m, a in textures.items()))
        first, total = groups.get(key, (name, np.zeros(W.shape[1])))
        groups[key] = (first, total + W[e])
    for name, w_vertex in groups.values():
        textures = subject.expressions[name].textures
        big = dataclasses.replace(
            camera, width=camera.width * supersample, height=camera.height * supersample
        )
        colour, _ = render_textured(
            big,
            blended,
            dict(textures) if len(textures) > 1 else next(iter(textures.values())),
            supersample=1,
            fragments=frag,
        )
        w = frag.interpolate(w_vertex[:, None], mesh.triangles)
        acc += w * colour
    acc = np.where(frag.mask[..., None], acc, background)
    out: F64 = np.clip(downsample(acc, supersample), 0.0, 1.0)
    return out
