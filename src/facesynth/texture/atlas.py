"""View-independent texture in the mesh's own UV layout (§3.2, with a UV atlas for the cylinder)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Literal, get_args

import numpy as np
from numpy.typing import NDArray

from facesynth.errors import InputError
from facesynth.images import Photo
from facesynth.masks.colour import colour_trust
from facesynth.render import TexturedMesh, rasterize, rasterize_uv
from facesynth.texture import _kernel
from facesynth.texture.consistency import colour_corrections
from facesynth.texture.fill import SurfaceFill, fill_trust, texel_fill
from facesynth.texture.weights import DEPTH_TOLERANCE, RAMP_PX, feather_map, mask_feather
from facesynth.typing import F32, F64

__all__ = ["BLENDS", "AtlasTexture", "TextureBlend", "extract_atlas"]

TextureBlend = Literal["multiband", "select", "paper"]
BLENDS: tuple[TextureBlend, ...] = get_args(TextureBlend)

# The multi-band blend (Burt & Adelson 1983; for textures from photographs, Baumberg 2002): each
# surface point's colour from the photographs weighted by m_k ** DETAIL_POWER (nearly all from
# the best-placed one), its low band, a Gaussian over the surface of this standard deviation in
# the best photograph's pixels, replaced by the low band of the paper's blend (§3.2). Cameras
# and shape err by a few pixels between photographs: averaged, the detail of the eyes and mouth
# ghosts; taken from one photograph it stays sharp, while the low band still hides the seams.
# The bands are split on the surface, not in each photograph: a Gaussian of a few pixels covers
# more of the surface in an oblique photograph than in a frontal one, so photograph-space bands
# of different views did not add back up. Measured with the true shape and cameras (the LPS
# scan's own mesh, benchmarks/accuracy_many_views.py's 16 views, 2048² texture, held-out view;
# PSNR / sharpness): paper 43.01 dB / 0.955, photograph-space bands 41.81 / 0.933, surface
# bands 43.41 / 0.965. On the builds (cameras and shape recovered, held-out camera located):
# 16 views 26.49 dB / 0.897 -> 26.49 / 0.926, 3 views 24.77 / 0.924 -> 24.69 / 0.949 (the paper's
# blend 26.62 / 0.899 and 24.59 / 0.922). Earlier, with photograph-space bands, sigma 2, 4 and 8
# with powers 8, 32 and 64 were tried on these builds: 4, 32 was the compromise kept.
BAND_SIGMA_PX = 4.0
DETAIL_POWER = 32.0
# The low band's Gaussian is sampled on a voxel grid of at most this many cells: for photographs
# of 1024² the band's 4 px is about a millimetre on the face, and a finer grid costs seconds
# (benchmarks/bench_texture.py, 2048² from 5 photographs: 7.2 s at 2^26 cells, 4.3 s at 2^24;
# 3.2 s with the photograph-space bands) for a band that is only ever low.
BAND_MAX_VOXELS = 2**24

# The selection blend (view selection as in Lempitsky & Ivanov 2007 and Waechter et al. 2014,
# without their Markov random field): every band of a surface point from the photograph with the
# largest weight m_k there, the regions of one photograph cross-faded over a Gaussian of this
# standard deviation (centimetres on the surface) at their borders. m_k varies smoothly over
# the surface, so the regions are whole patches and their borders lie where two photographs see
# equally well. The low band of the multi-band blend still averages the photographs' coarse
# structure (brows, lid creases), which misregistration blurs too; here nothing is averaged but
# at the borders. Measured (benchmarks/accuracy_many_views.py, landmarks-located held-out camera,
# sharpness / PSNR; the multi-band's bands then split in each photograph): 16 views multiband
# 0.897 / 26.49 dB, select 0.930 / 26.42 (a 0.6 cm fade: 0.924 / 26.43); 3 views 0.924 / 24.77,
# select 0.947 / 24.75. With the bands split on the surface the two are near (16 views, true
# held-out camera: multiband 0.955 / 28.17 dB, select 0.961 / 28.04). On real photographs (UTwente
# subject1 from two views, the third held out, and nersemble-038) sharper by -0.005 to +0.011
# but 0.02-0.42 dB further from the held-out photograph (mean 27.23 against 27.39 dB): where two
# photographs disagree in light and register, a border shows what an average would hide. So it
# is a choice, not the default.
SELECT_FADE_CM = 0.3

CONSISTENCY_SAMPLES = 60000

# Texels outside every UV island are padded this far (texels) with their nearest island colour,
# so mip-mapping and bilinear lookups at island borders do not bleed the background in.
PAD_TEXELS = 8


@dataclass(frozen=True, eq=False)
class AtlasTexture:
    """An extracted texture.

    Attributes:
        texture: (S, S, 3) float32 colour, padded beyond the UV islands.
        seen: (S, S) bool, texels some photograph saw (the rest were filled from neighbours).
        inside: (S, S) bool, texels inside a UV triangle.
        weight: (S, S) float64 the blend's total weight ``sum_k m_k``.
        corrections: photo name -> (gain (3,), offset (3,)) applied before blending.
        occluded: photo name -> how many of the mesh's triangles it was left out of, seeing
            something else in front of the skin there
            (:func:`facesynth.texture.occluders.reject_occluders`; the same for every material
            of one :func:`facesynth.texture.materials.extract_material_textures`).
    """

    texture: F32
    seen: NDArray[np.bool_]
    inside: NDArray[np.bool_]
    weight: F64
    corrections: dict[str, tuple[F64, F64]]
    occluded: dict[str, int] = field(default_factory=dict)

    @property
    def unseen_fraction(self) -> float:
        """Fraction of the UV islands no photograph saw."""
        return float(1.0 - self.seen[self.inside].mean()) if self.inside.any() else 0.0


def _contribution(
    photo: Photo,
    zbuf: F64,
    feather: F64,
    points: F64,
    normals: F64,
    *,
    gain: F64 | None = None,
    offset: F64 | None = None,
    acc: tuple[F64, F64] | None = None,
    store: bool = False,
    view_weight: float = 1.0,
    allowed: NDArray[np.int64] | None = None,
    bit: int = 0,
) -> tuple[F32, F32]:
    """Run :func:`facesynth.texture._kernel.accumulate_photo` for one photograph."""
    cam = photo.camera
    n = len(points)
    acc_w, acc_c = acc if acc is not None else (np.zeros(n), np.zeros((n, 3)))
    out_w = np.zeros(n if store else 0, dtype=np.float32)
    out_c = np.zeros((n if store else 0, 3), dtype=np.float32)
    _kernel.accumulate_photo(
        np.ascontiguousarray(points), np.ascontiguousarray(normals), np.ascontiguousarray(cam.R),
        np.ascontiguousarray(cam.t), cam.f, cam.cx, cam.cy, zbuf, np.ascontiguousarray(feather),
        np.ascontiguousarray(photo.image, dtype=np.float32), DEPTH_TOLERANCE, view_weight,
        np.zeros(0, dtype=np.int64) if allowed is None else allowed, bit,
        np.ones(3) if gain is None else gain, np.zeros(3) if offset is None else offset,
        acc_w, acc_c, out_w, out_c, store,
    )  # fmt: skip
    return out_w, out_c


PreparedView = tuple[Photo, F64, F64]


def push_pull_fill(image: NDArray[np.floating], known: NDArray[np.bool_]) -> NDArray[np.floating]:
    """Fill the unknown pixels of an (H, W, C) image from the known ones, in place (push-pull,
    Gortler et al. 1996): average the known pixels down an image pyramid, then fill each unknown
    pixel from the finest level that knows its area. Known pixels are unchanged."""
    return _kernel.push_pull(image, known)


def prepare_views(
    mesh: TexturedMesh,
    photos: Sequence[Photo],
    ramp_px: float = RAMP_PX,
    tick: Callable[[str], None] | None = None,
) -> list[PreparedView]:
    """Each photograph with its camera's z-buffer of the whole mesh and its feather map (times
    its person mask's, :func:`facesynth.texture.weights.mask_feather`, and the trust in its
    colours near the outline, :func:`facesynth.masks.colour.colour_trust`, when it has one)."""
    views = []
    for photo in photos:
        frag = rasterize(photo.camera, mesh.vertices, mesh.triangles)
        if not frag.mask.any():
            raise InputError(f"photo {photo.name!r}: its camera sees nothing of the mesh")
        feather = feather_map(frag, ramp_px)
        if photo.mask is not None:
            # A sliver of background the cut kept near the outline keeps its colour: doubted too.
            feather = feather * mask_feather(photo.mask, ramp_px) * colour_trust(photo.image, photo.mask)
        views.append((photo, frag.depth, feather))
        if tick:
            tick(f"weights {photo.name}")
    return views


def blend_points(
    points: F64,
    normals: F64,
    views: Sequence[PreparedView],
    *,
    colour_consistency: bool = True,
    corrections: dict[str, tuple[F64, F64]] | None = None,
    allowed: NDArray[np.int64] | None = None,
    tick: Callable[[str], None] | None = None,
    blend: TextureBlend = "paper",
) -> tuple[F64, F64, dict[str, tuple[F64, F64]]]:
    """Sums ``sum m_k`` (N,) and ``sum m_k (g_k I_k + o_k)`` (N, 3) over the photographs, for
    surface points with unit normals, and the colour corrections used (estimated from a random
    subset of the points unless given). With ``blend="multiband"`` the colour sums are those of
    the multi-band blend (:data:`BAND_SIGMA_PX`): ``acc_c / acc_w`` is still the texel's colour."""
    if blend not in BLENDS:
        raise InputError(f"blend: expected one of {BLENDS}, got {blend!r}")
    N = len(points)
    names = [view[0].name for view in views]
    if corrections is None:
        corrections = {n: (np.ones(3), np.zeros(3)) for n in names}
        if colour_consistency and len(views) > 1 and N > 0:
            # Gains and offsets from a random subset of the points: plenty for 6 numbers a photo.
            sub = np.unique(np.random.default_rng(0).integers(0, N, min(N, CONSISTENCY_SAMPLES)))
            W = np.zeros((len(views), len(sub)))
            C = np.zeros((len(views), len(sub), 3))
            sub_allowed = None if allowed is None else np.ascontiguousarray(allowed[sub])
            for k, (photo, zbuf, feather) in enumerate(views):
                W[k], C[k] = _contribution(
                    photo, zbuf, feather, points[sub], normals[sub], store=True, allowed=sub_allowed, bit=k
                )
            corrections = colour_corrections(names, W, C)
    acc_w = np.zeros(N)
    acc_c = np.zeros((N, 3))
    if blend == "multiband":
        _blend_bands(points, normals, views, corrections, allowed, acc_w, acc_c, tick)
        return acc_w, acc_c, corrections
    if blend == "select":
        _blend_select(points, normals, views, corrections, allowed, acc_w, acc_c, tick)
        return acc_w, acc_c, corrections
    for k, (photo, zbuf, feather) in enumerate(views):
        gain, offset = corrections[photo.name]
        _contribution(
            photo, zbuf, feather, points, normals, gain=gain, offset=offset, acc=(acc_w, acc_c),
            allowed=allowed, bit=k,
        )  # fmt: skip
        if tick:
            tick(f"blend {photo.name}")
    return acc_w, acc_c, corrections


def split_bands(image: F32, sigma_px: float = BAND_SIGMA_PX) -> tuple[F32, F32]:
    """(low, detail) of an (H, W, 3) image: its Gaussian blur of ``sigma_px`` and the rest."""
    import cv2

    low: F32 = np.asarray(
        cv2.GaussianBlur(np.ascontiguousarray(image, dtype=np.float32), (0, 0), sigma_px), dtype=np.float32
    )
    return low, (image - low).astype(np.float32)


def _blend_bands(
    points: F64,
    normals: F64,
    views: Sequence[PreparedView],
    corrections: dict[str, tuple[F64, F64]],
    allowed: NDArray[np.int64] | None,
    acc_w: F64,
    acc_c: F64,
    tick: Callable[[str], None] | None,
    sigma_px: float = BAND_SIGMA_PX,
) -> None:
    """The multi-band blend into ``acc_w``, ``acc_c`` (see :data:`BAND_SIGMA_PX`): on return
    ``acc_w`` is the paper's ``sum_k m_k`` and ``acc_c / acc_w`` the colour of the best views
    (``m_k ** DETAIL_POWER``) with its low band, a Gaussian over the surface, replaced by that of
    the paper's blend. The bands are split on the surface, not in each photograph: a Gaussian
    of a few pixels covers more of the surface in an oblique photograph than in a frontal one,
    so photograph-space bands of different views do not add back up to the surface's colour."""
    N = len(points)
    if N == 0:
        return
    sharp_w = np.zeros(N)
    sharp_c = np.zeros((N, 3))
    best = np.zeros(N)
    footprint = np.zeros(N)  # centimetres per pixel of the best-placed photograph
    for k, (photo, zbuf, feather) in enumerate(views):
        gain, offset = corrections[photo.name]
        w, c = _contribution(photo, zbuf, feather, points, normals, store=True, allowed=allowed, bit=k)
        w64 = w.astype(np.float64)
        colour = c * gain + offset
        acc_w += w64
        acc_c += w64[:, None] * colour
        sharp = w64**DETAIL_POWER
        sharp_w += sharp
        sharp_c += sharp[:, None] * colour
        better = w64 > best
        cam = photo.camera
        footprint[better] = (points[better] @ cam.R[2] + cam.t[2]) / cam.f
        best[better] = w64[better]
        if tick:
            tick(f"blend {photo.name}")
    seen = sharp_w > 0
    if not seen.any():
        return
    sharp_colour = sharp_c[seen] / sharp_w[seen, None]
    mean_colour = acc_c[seen] / acc_w[seen, None]
    sigma_cm = sigma_px * float(np.median(footprint[seen]))
    low = _SurfaceSmoother(points[seen], sigma_cm, BAND_MAX_VOXELS).mean(mean_colour - sharp_colour)
    acc_c[seen] = acc_w[seen, None] * (sharp_colour + low)


def _blend_select(
    points: F64,
    normals: F64,
    views: Sequence[PreparedView],
    corrections: dict[str, tuple[F64, F64]],
    allowed: NDArray[np.int64] | None,
    acc_w: F64,
    acc_c: F64,
    tick: Callable[[str], None] | None,
    fade_cm: float = SELECT_FADE_CM,
) -> None:
    """The selection blend into ``acc_w``, ``acc_c`` (see :data:`SELECT_FADE_CM`): on return
    ``acc_w`` is the paper's ``sum_k m_k`` and ``acc_c / acc_w`` the colour of each point's best
    photograph, cross-faded with its neighbours' best at the regions' borders. Two passes over
    the photographs (weights, then colours), so that memory stays that of one photograph's
    samples whatever their number."""
    N = len(points)
    if N == 0:
        return
    best = np.zeros(N)
    label = np.full(N, -1, dtype=np.int64)
    for k, (photo, zbuf, feather) in enumerate(views):
        w, _ = _contribution(photo, zbuf, feather, points, normals, store=True, allowed=allowed, bit=k)
        acc_w += w
        better = w > best
        best[better] = w[better]
        label[better] = k
    share = _SurfaceSmoother(points, fade_cm)
    sel_w = np.zeros(N)
    sel_c = np.zeros((N, 3))
    for k, (photo, zbuf, feather) in enumerate(views):
        if tick:
            tick(f"blend {photo.name}")
        if not (label == k).any():
            continue
        gain, offset = corrections[photo.name]
        w, c = _contribution(photo, zbuf, feather, points, normals, store=True, allowed=allowed, bit=k)
        m = w * share(label == k)
        sel_w += m
        sel_c += m[:, None] * (c * gain + offset)
    seen = sel_w > 0
    acc_c[seen] = acc_w[seen, None] * (sel_c[seen] / sel_w[seen, None])


class _SurfaceSmoother:
    """Gaussian smoothing of a per-point indicator over surface points ((N, 3), centimetres),
    by splatting into a voxel grid of half the Gaussian's width (coarser where that would
    exceed :attr:`MAX_VOXELS`), blurring (normalised by the points' own density, so the border
    of the point set is not darkened) and reading back trilinearly. 3D neighbourhoods stand in
    for the surface's: the Gaussian is cut at 3 widths (9 mm at the blend's 3 mm), far below
    the head's curvature radius but more than the gap between closed lips or a lid and its
    eyeball, whose two sides then share their mix (both mostly take the same photograph).
    ``points``: (N, 3), N >= 1."""

    CELLS_PER_SIGMA = 2.0
    MAX_VOXELS = 2**26

    def __init__(self, points: F64, sigma_cm: float, max_voxels: int = MAX_VOXELS) -> None:
        lo = points.min(axis=0) - 3 * sigma_cm
        extent = points.max(axis=0) + 3 * sigma_cm - lo
        cell = sigma_cm / self.CELLS_PER_SIGMA
        cell = max(cell, float(np.prod(extent + cell) / max_voxels) ** (1 / 3))
        self._sigma_cells = sigma_cm / cell
        self._coords = ((points - lo) / cell).T
        self._index = tuple(np.rint(self._coords).astype(np.int64))
        self._shape = tuple(int(i.max()) + 1 + int(np.ceil(3 * self._sigma_cells)) for i in self._index)
        self._density = self._blur(np.ones(len(points)))

    def _blur(self, values: F64) -> F64:
        from scipy.ndimage import gaussian_filter, map_coordinates

        grid = np.zeros(self._shape, dtype=np.float32)
        np.add.at(grid, self._index, values.astype(np.float32))
        grid = gaussian_filter(grid, self._sigma_cells, mode="constant", truncate=3.0)
        return np.asarray(map_coordinates(grid, self._coords, order=1, mode="nearest"), dtype=np.float64)

    def mean(self, values: F64) -> F64:
        """(N, C) each point's Gaussian-weighted mean of the points' (N, C) ``values``."""
        density = np.maximum(self._density, 1e-12)
        return np.stack([self._blur(values[:, j]) / density for j in range(values.shape[1])], axis=1)

    def __call__(self, indicator: NDArray[np.bool_]) -> F64:
        """(N,) the indicator's share among the points around each point, in [0, 1]."""
        return np.clip(self.mean(indicator.astype(np.float64)[:, None])[:, 0], 0.0, 1.0)


def finish_texture(
    flat: NDArray[np.int64], acc_w: F64, acc_c: F64, size: int, min_weight: float = 1e-3
) -> tuple[F32, NDArray[np.bool_], F64]:
    """(S, S, 3) texture, seen mask and weight from per-texel sums at flat indices ``flat``, with
    unseen texels and everything beyond the islands filled by push-pull (so lookups and mip-maps
    at island borders do not bleed)."""
    texture, seen, weight = _kernel.scatter_texels(flat, acc_w, acc_c, min_weight, size)
    np.clip(texture, 0.0, 1.0, out=texture)
    if seen.any():
        push_pull_fill(texture, seen)
    return texture, seen, weight


@dataclass(frozen=True)
class TexelSurface:
    """The texels of a texture in a mesh's UVs that some triangle covers, with their 3D points.

    Attributes:
        flat: (N,) flat index of each covered texel in the (S, S) texture.
        triangle: (N,) the triangle covering it.
        inside: (S, S) bool, texels inside a UV triangle.
        points, normals: (N, 3) its surface point and unit normal.
        bary: (N, 3) float32 its barycentrics in ``triangle``.
    """

    flat: NDArray[np.int64]
    triangle: NDArray[np.int32]
    inside: NDArray[np.bool_]
    points: F64
    normals: F64
    bary: F32


def texel_surface(
    mesh: TexturedMesh, size: int, *, triangles: NDArray[np.int64] | None = None, uv_offset: float = 0.0
) -> TexelSurface:
    """Rasterize ``mesh``'s UVs (of ``triangles``, shifted by ``-uv_offset`` in u) into a
    ``size`` x ``size`` texture and find each covered texel's surface point (see
    :func:`extract_atlas`; reusable when several textures share the same texels)."""
    mesh.corner_uvs()  # raises when the mesh has no UVs
    subset = np.arange(len(mesh.triangles)) if triangles is None else np.asarray(triangles, dtype=np.int64)
    shifted = mesh.uvs - np.array([uv_offset, 0.0])
    uv_frag = rasterize_uv(shifted, mesh.triangle_uvs[subset], (size, size))
    flat, texel_tri, texel_bary, inside = _kernel.gather_texels(uv_frag.triangle, uv_frag.bary, subset)
    points, normals = _kernel.surface_points(
        texel_tri, texel_bary, mesh.vertices, mesh.triangles, mesh.normals
    )
    return TexelSurface(flat, texel_tri, inside, points, normals, texel_bary)


def extract_atlas(
    mesh: TexturedMesh,
    photos: Sequence[Photo],
    *,
    size: int = 2048,
    colour_consistency: bool = True,
    ramp_px: float = RAMP_PX,
    min_weight: float = 1e-3,
    triangle_photos: NDArray[np.int64] | None = None,
    progress: Callable[[str], None] | None = None,
    triangles: NDArray[np.int64] | None = None,
    uv_offset: float = 0.0,
    views: list[PreparedView] | None = None,
    corrections: dict[str, tuple[F64, F64]] | None = None,
    blend: TextureBlend = "multiband",
    fill: SurfaceFill | None = None,
) -> AtlasTexture:
    """Blend the photographs into a texture in ``mesh``'s UVs: ``T = sum m_k I_k / sum m_k``.

    For each texel: its 3D point and normal (from the UV rasterization), each photograph's
    weight ``m_k = F_k P_k`` (:mod:`facesynth.texture.weights`) and colour (bilinear). With
    ``colour_consistency`` each photograph's colours are first corrected by the gain and offset
    that make overlapping regions agree (:func:`facesynth.texture.consistency.colour_corrections`).
    Texels no photograph sees are filled with the nearest seen texel's colour (and reported in
    ``seen``); everything beyond the islands is padded the same way. ``triangle_photos`` (T,)
    bitmasks restrict which photographs texture each triangle (bit k = ``photos[k]``; see
    :func:`facesynth.texture.parts.part_photos`). ``progress`` is called with a short label
    after each step (for a progress bar: 2 + 2 per photograph steps).

    For meshes whose parts have their own textures (:func:`extract_material_textures`):
    ``triangles`` restricts the texture to a subset of triangles whose UVs are shifted by
    ``-uv_offset`` in u (a UDIM tile); ``views`` (:func:`prepare_views`) and ``corrections``
    reuse work done for another part.

    ``fill`` (:func:`facesynth.texture.fill.surface_fill`): colour on the mesh for what the
    photographs barely see, mixed in by :func:`facesynth.texture.fill.fill_trust` wherever it is
    defined (so texels seen head-on keep their colour, unseen ones take the fill's rather than
    their UV island's border's).

    ``blend``: ``"multiband"`` (default; beyond the paper: the low frequencies blended with the
    paper's weights, the detail from the best-placed photographs, so that many photographs give a
    sharper texture, not a blurrier one; :data:`BAND_SIGMA_PX`), ``"select"`` (beyond the paper:
    each patch of the surface from its best photograph alone, cross-faded at the patches'
    borders; :data:`SELECT_FADE_CM`) or ``"paper"`` (§3.2's weighted average of the colours).

    Raises:
        InputError: no photographs, no UVs, a bad size, a photograph that sees nothing of the mesh.
    """
    if not photos:
        raise InputError("photos: need at least one photograph")
    if not (isinstance(size, int) and 16 <= size <= 16384):
        raise InputError(f"size: expected a texture size between 16 and 16384, got {size!r}")
    if blend not in BLENDS:
        raise InputError(f"blend: expected one of {BLENDS}, got {blend!r}")
    surface = texel_surface(mesh, size, triangles=triangles, uv_offset=uv_offset)
    flat, texel_tri, inside, points, normals = (
        surface.flat, surface.triangle, surface.inside, surface.points, surface.normals
    )  # fmt: skip
    tick = progress or (lambda _label: None)
    tick("surface points")
    allowed = None
    if triangle_photos is not None:
        tp = np.asarray(triangle_photos, dtype=np.int64)
        if tp.shape != (len(mesh.triangles),):
            raise InputError(f"triangle_photos: expected one bitmask per triangle ({len(mesh.triangles)})")
        allowed = np.ascontiguousarray(tp[texel_tri])
    if views is None:
        views = prepare_views(mesh, photos, ramp_px, tick)
    else:
        for photo in photos:
            tick(f"weights {photo.name}")

    acc_w, acc_c, corrections = blend_points(
        points, normals, views, colour_consistency=colour_consistency, corrections=corrections,
        allowed=allowed, tick=tick, blend=blend,
    )  # fmt: skip
    if fill is None:
        texture, seen, weight = finish_texture(flat, acc_w, acc_c, size, min_weight)
    else:
        fc = texel_fill(fill, mesh.triangles, texel_tri, surface.bary)
        ok = np.all(np.isfinite(fc), axis=1)
        trust = fill_trust(acc_w)[:, None]
        colour = acc_c / np.maximum(acc_w, 1e-12)[:, None]
        mixed = np.where(ok[:, None], trust * colour + (1.0 - trust) * np.nan_to_num(fc), acc_c)
        texture, _, _ = finish_texture(flat, np.where(ok, 1.0, acc_w), mixed, size, min_weight)
        weight = np.zeros(size * size)
        weight[flat] = acc_w  # the photographs' own, not the fill's
        weight = weight.reshape(size, size)
        seen = weight > min_weight
    tick("fill")
    return AtlasTexture(
        texture=texture,
        seen=seen,
        inside=inside,
        weight=weight,
        corrections=corrections,
    )
