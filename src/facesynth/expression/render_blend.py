"""Rendering a blend (§4): the blended geometry, textured by blending every expression's texture
per fragment with the interpolated per-vertex weights (Gouraud), eyes turned for gaze."""

from __future__ import annotations

import weakref

import numpy as np
from numpy.typing import ArrayLike, NDArray

from facesynth.camera import Camera
from facesynth.errors import InputError
from facesynth.expression import _kernel
from facesynth.expression.blend import blend_vertices
from facesynth.expression.model import Subject
from facesynth.render import TexturedMesh, rasterize
from facesynth.rotation import rodrigues
from facesynth.template import template_regions
from facesynth.typing import F64

__all__ = [
    "gaze_rotation",
    "gaze_vertices",
    "head_pose_rotation",
    "pose_centre",
    "posed_vertices",
    "render_blend",
    "render_textured_blend",
]


def gaze_vertices(
    vertices: F64, groups: dict[str, NDArray[np.int64]], yaw_deg: float, pitch_deg: float
) -> F64:
    """Turn both eyeballs about their centres: ``yaw`` toward the subject's left, ``pitch`` up."""
    out = vertices.copy()
    R = gaze_rotation(yaw_deg, pitch_deg)
    for name in ("eye_left", "eye_right"):
        ids = groups[name]
        centre = vertices[ids].mean(axis=0)
        out[ids] = (vertices[ids] - centre) @ R.T + centre
    return out


def head_pose_rotation(rotation_deg: ArrayLike) -> F64:
    """(3, 3) rotation of a timeline's head pose (yaw, pitch, roll in degrees): yaw about +y
    toward the subject's left, pitch up, roll about the view axis, applied in that order
    (``R = R_y(yaw) R_x(-pitch) R_z(roll)``)."""
    yaw, pitch, roll = np.radians(np.asarray(rotation_deg, dtype=np.float64))
    R: F64 = rodrigues([0.0, yaw, 0.0]) @ rodrigues([-pitch, 0.0, 0.0]) @ rodrigues([0.0, 0.0, roll])
    return R


def gaze_rotation(yaw_deg: float, pitch_deg: float) -> F64:
    """(3, 3) rotation of both eyeballs for a gaze (yaw toward the subject's left, pitch up)."""
    R: F64 = rodrigues([0.0, np.radians(yaw_deg), 0.0]) @ rodrigues([-np.radians(pitch_deg), 0.0, 0.0])
    return R


def pose_centre(vertices: F64) -> F64:
    """(3,) the point a head pose turns about: the mean of the face part's vertices."""
    face_stop = template_regions()["face"][1]
    centre: F64 = vertices[: min(len(vertices), face_stop)].mean(axis=0)
    return centre


def posed_vertices(
    subject: Subject,
    weights: ArrayLike,
    *,
    gaze_deg: tuple[float, float] = (0.0, 0.0),
    rigid_groups: dict[str, NDArray[np.int64]] | None = None,
    head_pose: tuple[ArrayLike, ArrayLike] | None = None,
) -> F64:
    """(V, 3) the blend ``weights`` ((E,) or (E, V)) of ``subject`` with the eyes turned for
    ``gaze_deg`` about their centres and the head moved by ``head_pose`` = (rotation_deg (3,)
    yaw, pitch, roll; translation (3,)) about :func:`pose_centre`: what :func:`render_blend`
    draws and a GLB export's skin reproduces."""
    W = np.asarray(weights, dtype=np.float64)
    if W.ndim == 1:
        W = np.repeat(W[:, None], subject.n_vertices, axis=1)
    vertices = blend_vertices(subject, W)
    if gaze_deg != (0.0, 0.0):
        if rigid_groups is None:
            raise InputError("gaze: needs the template's rigid groups (eyeballs)")
        vertices = gaze_vertices(vertices, rigid_groups, *gaze_deg)
    if head_pose is not None:
        R = head_pose_rotation(head_pose[0])
        centre = pose_centre(vertices)
        vertices = (vertices - centre) @ R.T + centre + np.asarray(head_pose[1], dtype=np.float64)
    return vertices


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
    (3,) as yaw, pitch, roll; translation (3,)) moves the head about the centre of its face
    (the template's face part).
    """
    W = np.asarray(weights, dtype=np.float64)
    if W.ndim == 1:
        W = np.repeat(W[:, None], subject.n_vertices, axis=1)
    vertices = posed_vertices(subject, W, gaze_deg=gaze_deg, rigid_groups=rigid_groups, head_pose=head_pose)
    return render_textured_blend(
        camera, vertices, subject, W, mesh, supersample=supersample, background=background
    )


def render_textured_blend(
    camera: Camera,
    vertices: ArrayLike,
    subject: Subject,
    weights: ArrayLike,
    mesh: TexturedMesh,
    *,
    supersample: int = 2,
    background: float = 0.0,
) -> F64:
    """(H, W, 3) image of the geometry ``vertices`` (V, 3) shaded with ``subject``'s textures
    blended by ``weights`` ((E,) or (E, V), one per expression in ``subject.names``): the
    shading half of :func:`render_blend`, for geometry made otherwise (a rig's,
    :func:`facesynth.rig.render_rig`)."""
    W = np.asarray(weights, dtype=np.float64)
    if W.ndim == 1:
        W = np.repeat(W[:, None], subject.n_vertices, axis=1)
    if W.shape != (len(subject.names), subject.n_vertices):
        raise InputError(
            f"weights: expected one per expression ({len(subject.names)}) or one per expression and "
            f"vertex, got {W.shape}"
        )
    vertices = np.asarray(vertices, dtype=np.float64)
    frag = rasterize(camera, vertices, mesh.triangles, scale=supersample)
    texels, offset, shape, tri_group, corner_uvs = _packed(subject, mesh)
    out: F64 = _kernel.shade_blend(
        frag.triangle, frag.bary, np.ascontiguousarray(mesh.triangles), corner_uvs, tri_group,
        np.ascontiguousarray(W), texels, offset, shape, supersample, float(background),
    )  # fmt: skip
    return out


_PACKED: weakref.WeakKeyDictionary[
    Subject,
    dict[int, tuple[NDArray[np.float32], NDArray[np.int64], NDArray[np.int64], NDArray[np.int64], F64]],
] = weakref.WeakKeyDictionary()


def _packed(
    subject: Subject, mesh: TexturedMesh
) -> tuple[NDArray[np.float32], NDArray[np.int64], NDArray[np.int64], NDArray[np.int64], F64]:
    """The subject's textures in one flat buffer for :func:`_kernel.shade_blend` (cached).

    Returns (texels, offset (G, E), shape (G, E, 2), triangle -> texture group (T,), corner UVs
    shifted into each group's [0, 1] tile). Identical arrays shared by several expressions are
    stored once.
    """
    per_mesh = _PACKED.setdefault(subject, {})
    key = id(mesh)
    if key in per_mesh:
        return per_mesh[key]
    groups = mesh.texture_groups()
    E = len(subject.names)
    offset = np.full((len(groups), E), -1, dtype=np.int64)
    shape = np.zeros((len(groups), E, 2), dtype=np.int64)
    tri_group = np.zeros(len(mesh.triangles), dtype=np.int64)
    corner_uvs = mesh.corner_uvs().copy()
    chunks: list[NDArray[np.float32]] = []
    placed: dict[int, int] = {}
    size = 0
    for g, (name, tris, u_offset) in enumerate(groups):
        tri_group[tris] = g
        corner_uvs[tris, :, 0] -= u_offset
        for e, expr_name in enumerate(subject.names):
            textures = subject.expressions[expr_name].textures
            if not textures:
                raise InputError(f"expression {expr_name!r} has no texture to render with")
            image = textures.get(name) if len(textures) > 1 else next(iter(textures.values()))
            if image is None:
                continue
            if id(image) not in placed:
                arr = np.ascontiguousarray(image, dtype=np.float32)
                placed[id(image)] = size
                chunks.append(arr.reshape(-1))
                size += arr.size
            offset[g, e] = placed[id(image)]
            shape[g, e] = image.shape[:2]
    texels = np.concatenate(chunks) if chunks else np.zeros(3, dtype=np.float32)
    packed = (texels, offset, shape, tri_group, np.ascontiguousarray(corner_uvs))
    per_mesh[key] = packed
    return packed
