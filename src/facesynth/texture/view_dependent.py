"""View-dependent texture mapping (§3.3): re-render from the photographs nearest the new view.

For a new viewpoint with direction ``d`` (from the head towards the camera), the two
photographs whose directions ``d_l, d_{l+1}`` are closest to ``d`` are blended with
``m_k = F_k P_k V_k``, ``V_k = d . d_k - d_l . d_{l+1}`` (the paper's blend: a single photograph
when ``d`` matches one exactly, a smooth blend between two otherwise). Beyond the paper, for
cameras not in one plane, ``neighbours=N`` blends the N nearest with
``V_k = d . d_k - d . d_{N+1}`` (continuous as the set of nearest changes). Weights are evaluated
per pixel (the paper interpolated per-vertex weights in hardware). Pixels that the chosen
photographs do not see fall back to every photograph's view-independent weights ``F_k P_k``,
then to ``fallback_texture`` if given.

For a renderer that does the blend itself (the studio's real-time view), :func:`view_tiles` gives
one material's texture from each photograph alone, with its weight ``m_k = F_k P_k`` as alpha,
and each photograph's direction.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from facesynth.camera import Camera
from facesynth.errors import InputError
from facesynth.images import Photo
from facesynth.render import TexturedMesh, downsample, rasterize, render_textured
from facesynth.texture import _kernel
from facesynth.texture.atlas import (
    _contribution,
    blend_points,
    finish_texture,
    prepare_views,
    texel_surface,
)
from facesynth.texture.weights import RAMP_PX, feather_map, mask_feather
from facesynth.typing import F64

__all__ = ["ViewDependentRenderer", "ViewTiles", "view_tiles", "view_weights"]


def view_weights(d: ArrayLike, directions: ArrayLike, neighbours: int = 2) -> F64:
    """(K,) view-similarity weights ``V_k`` for unit view direction ``d`` and (K, 3) photo directions.

    ``neighbours=2`` is the paper's formula; other counts use the (N+1)-th similarity as the zero.
    """
    dv = np.asarray(d, dtype=np.float64)
    dirs = np.asarray(directions, dtype=np.float64)
    K = len(dirs)
    if K == 0:
        raise InputError("photos: need at least one photograph")
    if K == 1:
        return np.ones(1)
    sim = dirs @ dv
    order = np.argsort(-sim)
    n = min(max(neighbours, 1), K)
    out = np.zeros(K)
    if neighbours == 2 and K >= 2:
        a, b = order[0], order[1]
        base = float(dirs[a] @ dirs[b])
        out[a] = max(sim[a] - base, 0.0)
        out[b] = max(sim[b] - base, 0.0)
        if out[a] + out[b] <= 0.0:  # d is farther from both than they are from each other
            out[a] = 1.0
        return out
    floor = sim[order[n]] if n < K else -1.0
    out[order[:n]] = np.maximum(sim[order[:n]] - floor, 0.0)
    if out.sum() <= 0.0:
        out[order[0]] = 1.0
    return out


@dataclass(eq=False)
class ViewDependentRenderer:
    """Prepared photographs of one mesh: z-buffers and feather maps are computed once.

    Attributes:
        mesh: the textured (or untextured) mesh the photographs show.
        photos: the photographs with their cameras.
        neighbours: photographs blended per view (2 = the paper).
        triangle_photos: optional (T,) bitmasks of the photographs allowed per triangle (§3.4,
            :func:`facesynth.texture.parts.part_photos`).
    """

    mesh: TexturedMesh
    photos: Sequence[Photo]
    neighbours: int = 2
    ramp_px: float = RAMP_PX
    triangle_photos: NDArray[np.int64] | None = None

    def __post_init__(self) -> None:
        if not self.photos:
            raise InputError("photos: need at least one photograph")
        self._views = []
        for photo in self.photos:
            frag = rasterize(photo.camera, self.mesh.vertices, self.mesh.triangles)
            if not frag.mask.any():
                raise InputError(f"photo {photo.name!r}: its camera sees nothing of the mesh")
            feather = feather_map(frag, self.ramp_px)
            if photo.mask is not None:  # the background never shows (as in the atlas)
                feather = feather * mask_feather(photo.mask, self.ramp_px)
            self._views.append((photo, frag.depth, np.ascontiguousarray(feather)))
        self._centre = self.mesh.vertices.mean(axis=0)
        dirs = np.array([p.camera.centre - self._centre for p in self.photos])
        self._dirs = dirs / np.linalg.norm(dirs, axis=1, keepdims=True)

    def render(
        self,
        camera: Camera,
        *,
        supersample: int = 2,
        background: float = 0.0,
        fallback_texture: ArrayLike | Mapping[str, ArrayLike] | None = None,
    ) -> tuple[F64, F64]:
        """Render from ``camera``: ((H, W, 3) colour, (H, W) coverage).

        Where the chosen photographs do not see a pixel, every photograph's view-independent
        weights are used; where none sees it (or none may: ``triangle_photos``), the
        view-independent ``fallback_texture`` (one image, or one per material), so a mesh
        with a fallback renders without holes."""
        frag = rasterize(camera, self.mesh.vertices, self.mesh.triangles, scale=supersample)
        covered = frag.mask
        flat = np.flatnonzero(covered)
        pixel_tri = frag.triangle.reshape(-1)[flat]
        allowed = (
            None if self.triangle_photos is None else np.ascontiguousarray(self.triangle_photos[pixel_tri])
        )
        points, normals = _kernel.surface_points(
            pixel_tri,
            frag.bary.reshape(-1, 3)[flat],
            self.mesh.vertices,
            self.mesh.triangles,
            self.mesh.normals,
        )
        d = camera.centre - self._centre
        v = view_weights(d / np.linalg.norm(d), self._dirs, self.neighbours)
        n = len(points)
        acc_w, acc_c = np.zeros(n), np.zeros((n, 3))
        for k, ((photo, zbuf, feather), vk) in enumerate(zip(self._views, v, strict=True)):
            if vk > 0:
                _contribution(
                    photo, zbuf, feather, points, normals, acc=(acc_w, acc_c), view_weight=float(vk),
                    allowed=allowed, bit=k,
                )  # fmt: skip
        missing = np.flatnonzero(acc_w <= 1e-9)
        if len(missing):
            fw, fc = np.zeros(len(missing)), np.zeros((len(missing), 3))
            sub_allowed = None if allowed is None else np.ascontiguousarray(allowed[missing])
            for k, (photo, zbuf, feather) in enumerate(self._views):
                _contribution(
                    photo,
                    zbuf,
                    feather,
                    points[missing],
                    normals[missing],
                    acc=(fw, fc),
                    allowed=sub_allowed,
                    bit=k,
                )
            acc_w[missing], acc_c[missing] = fw, fc
        colour = _kernel.scatter_colour(flat, acc_w, acc_c, covered.size, float(background))
        ok = acc_w > 1e-9
        if fallback_texture is not None and not ok.all():
            tex_colour, _ = render_textured(
                camera, self.mesh, fallback_texture, supersample=1, fragments=frag
            )
            # ``render_textured`` with factor 1 on the supersampled fragments: same grid.
            colour[flat[~ok]] = tex_colour.reshape(-1, 3)[flat[~ok]]
        colour_img = colour.reshape(*covered.shape, 3)
        if supersample == 1:
            return colour_img, covered.astype(np.float64)
        return downsample(colour_img, supersample), downsample(covered.astype(np.float64), supersample)


@dataclass(frozen=True, eq=False)
class ViewTiles:
    """One material's texture from each photograph alone, for view-dependent rendering (§3.3).

    Attributes:
        tiles: per photograph, a (S, S, 4) float64 RGBA tile in the material's UV square: the
            photograph's colours (corrected by the same gains and offsets as the
            view-independent texture, so the two agree where they overlap; unseen texels filled
            as there) and as alpha its blending weight ``m_k = F_k P_k`` (feathering x
            positional certainty, §3.2) clipped to [0, 1], 0 where it does not see the texel.
        views: the photographs' names, in tile order.
        directions: (K, 3) float64 unit directions from the given centre towards each camera
            (for the view weights ``V_k``, :func:`view_weights`).
    """

    tiles: tuple[F64, ...]
    views: tuple[str, ...]
    directions: F64


def view_tiles(
    mesh: TexturedMesh,
    photos: Sequence[Photo],
    *,
    size: int,
    material: str,
    centre: ArrayLike,
) -> ViewTiles:
    """Each photograph's texture of ``material`` alone, with its weight, and its direction.

    A renderer blends the tiles per fragment with the paper's view weights:
    ``sum_k V_k m_k c_k / sum_k V_k m_k`` (§3.3).

    Args:
        mesh: the textured mesh the photographs show (its UVs and materials).
        photos: the photographs with their cameras, in tile order.
        size: side of a tile, texels.
        material: the material whose UV square (UDIM tile) the tiles cover, e.g. ``"M_Face"``.
        centre: (3,) the point the directions are taken from (the face's centre,
            :func:`facesynth.template.regions.face_centre`).

    Raises:
        InputError: no photographs, ``mesh`` has no ``material`` (or no UVs), a photograph that
            sees nothing of the mesh.
    """
    if not photos:
        raise InputError("photos: need at least one photograph")
    groups = {name: (tris, u) for name, tris, u in mesh.texture_groups()}
    if material not in groups:
        raise InputError(f"material: the mesh has no {material!r} material (it has {sorted(groups)})")
    tris, u_offset = groups[material]
    # The texels and their surface points once; then the blend's colour corrections (as the
    # view-independent texture has them) and each photograph's texture alone.
    surface = texel_surface(mesh, size, triangles=tris, uv_offset=u_offset)
    views = prepare_views(mesh, photos)
    _, _, corrections = blend_points(surface.points, surface.normals, views)
    tiles = []
    for k, photo in enumerate(photos):
        acc_w, acc_c, _ = blend_points(
            surface.points, surface.normals, [views[k]], corrections={photo.name: corrections[photo.name]}
        )
        texture, seen, weight = finish_texture(surface.flat, acc_w, acc_c, size)
        alpha = np.clip(weight, 0.0, 1.0) * seen
        tiles.append(np.concatenate([texture, alpha[:, :, None]], axis=2))
    c = np.asarray(centre, dtype=np.float64)
    directions = np.zeros((len(photos), 3))
    for k, photo in enumerate(photos):
        d = photo.camera.centre - c
        directions[k] = d / np.linalg.norm(d)  # one vector at a time: the cached JSON's exact floats
    return ViewTiles(tuple(tiles), tuple(p.name for p in photos), directions)
