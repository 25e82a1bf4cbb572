"""Placing a photograph that has no readable face (a profile, a back view) against the model
built from the others (beyond the paper, whose every photograph was marked by hand).

Such a photograph still shows the ears, the side and the back of the head, which no frontal
photograph does. It is placed by what it shares with its neighbours:

1. SIFT features (Lowe 2004; OpenCV's ``cv2.SIFT``) in it and in every placed photograph, the
   latter only where the fitted model covers the photograph. Where plain SIFT finds too few
   matches (a back view, 90 degrees from its nearest neighbours), the build tries again with
   ASIFT (Morel and Yu 2009, *ASIFT: a new framework for fully affine invariant image
   comparison*; ``cv2.AffineFeature``), which also matches SIFT features of views of the
   photographs tilted by up to ``affine_tilts`` steps of sqrt(2): a patch of hair seen at 45
   degrees by a profile and by the back view looks compressed by 1.4 in each;
2. matches by Lowe's ratio test;
3. each match *lifted onto the mesh*: the placed photograph's pixel is a 3D point of the
   fitted surface (its z-buffer);
4. a resection from those 2D-3D pairs (RANSAC over minimal P3P solutions, then Levenberg-
   Marquardt on the inliers: ``cv2.solvePnPRansac``, ``cv2.solvePnPRefineLM``) with the focal
   length of the others (one camera moved around the person, or a rig of identical cameras).

The photometric refinement is the texture stage's registration
(:func:`facesynth.texture.registration.register_photos`), which every photograph goes through.
A photograph that shares too little with the others is not placed, with the reason.
"""

from __future__ import annotations

from collections.abc import MutableMapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from facesynth.camera import Camera
from facesynth.errors import InputError
from facesynth.images import Photo
from facesynth.render import rasterize
from facesynth.typing import F64

__all__ = [
    "AFFINE_PLACE_OPTIONS",
    "PLACE_TRIES",
    "FeatureCache",
    "PlaceOptions",
    "Placement",
    "place_photo",
]


@dataclass(frozen=True)
class PlaceOptions:
    """How :func:`place_photo` matches and resects.

    Attributes:
        ratio: Lowe's ratio test (best match's distance over the second best's).
        features: at most this many SIFT features per photograph.
        threshold: RANSAC's inlier distance, as a fraction of the image's longer side.
        min_inliers: fewer inliers than this: not placed.
        min_inlier_share: a smaller share of the matches agreeing: not placed.
        work_side: the photographs are matched at this longer side (pixels), scaled down or up
            (skin has little texture: a small photograph's pores are found only enlarged).
        contrast: SIFT's contrast threshold (OpenCV's default 0.04 finds next to nothing on
            smooth skin and a bald head).
        affine_tilts: 0 for plain SIFT; n > 0 for ASIFT, which also detects in views of each
            photograph tilted by sqrt(2)^k, k = 1..n, each at several rotations (``maxTilt``
            of ``cv2.AffineFeature``). About 6x the features, and 6x the time.
    """

    ratio: float = 0.8
    features: int = 6000
    threshold: float = 0.008
    min_inliers: int = 20
    min_inlier_share: float = 0.2
    work_side: int = 1024
    contrast: float = 0.01
    affine_tilts: int = 0

    def __post_init__(self) -> None:
        if not 0.0 < self.ratio < 1.0:
            raise InputError(f"ratio: expected a number in (0, 1), got {self.ratio!r}")
        if not (isinstance(self.features, int) and self.features >= 50):
            raise InputError(f"features: expected at least 50, got {self.features!r}")
        if not 0.0 < self.threshold < 0.1:
            raise InputError(f"threshold: expected a fraction in (0, 0.1), got {self.threshold!r}")
        if not (isinstance(self.min_inliers, int) and self.min_inliers >= 6):
            raise InputError(f"min_inliers: expected at least 6, got {self.min_inliers!r}")
        if not 0.0 < self.min_inlier_share <= 1.0:
            raise InputError(
                f"min_inlier_share: expected a fraction in (0, 1], got {self.min_inlier_share!r}"
            )
        if not (isinstance(self.work_side, int) and self.work_side >= 128):
            raise InputError(f"work_side: expected at least 128 pixels, got {self.work_side!r}")
        if not (isinstance(self.affine_tilts, int) and 0 <= self.affine_tilts <= 5):
            raise InputError(f"affine_tilts: expected an integer in 0..5, got {self.affine_tilts!r}")


# The second try for a photograph plain SIFT cannot place. Tilts up to 2 cover two views 90
# degrees apart (LPS scan, back view against the profiles: 77 of 495 matches agree, the camera
# 0.4 degrees from the truth; tilts up to 2.8 gave 102 of 643 at 1.5x the time). Its matches
# are noisier, so a smaller share of them agreeing is enough (random matches agree on no
# camera: a photograph of noise still gets none).
AFFINE_PLACE_OPTIONS = PlaceOptions(affine_tilts=2, min_inlier_share=0.1)
# What a build tries, in order: plain SIFT, then ASIFT (6x the time) for what SIFT cannot place.
PLACE_TRIES: tuple[PlaceOptions, ...] = (PlaceOptions(), AFFINE_PLACE_OPTIONS)

# Features of a placed photograph lifted onto the mesh, kept between calls for one mesh and
# camera: name and affine_tilts -> (points (N, 3), NaN where a feature is off the mesh;
# descriptors (N, 128)).
FeatureCache = MutableMapping[tuple[str, int], tuple[F64, NDArray[np.float32]]]


@dataclass(frozen=True, eq=False)
class Placement:
    """Where a photograph was placed, or why it was not.

    Attributes:
        camera: the recovered camera, None when not placed.
        matches: matches lifted onto the mesh, from all placed photographs.
        inliers: those the resection agrees with.
        rms_px: the inliers' reprojection RMS (pixels of the photograph).
        per_view: placed photograph -> its inlier matches.
        failure: why it was not placed (None when it was).
        features: ``"sift"`` or ``"asift"``, the features it was matched by.
    """

    camera: Camera | None
    matches: int
    inliers: int
    rms_px: float
    per_view: dict[str, int] = field(default_factory=dict)
    failure: str | None = None
    features: str = "sift"

    def report(self) -> dict[str, Any]:
        """What it measured, for ``placed.json``."""
        return {
            "matches": self.matches,
            "inliers": self.inliers,
            "rms_px": round(self.rms_px, 3),
            "per_view": self.per_view,
            "features": self.features,
        }


def _grey(image: NDArray[np.floating], scale: float) -> NDArray[np.uint8]:
    g = cv2.cvtColor(np.clip(np.asarray(image, dtype=np.float32), 0.0, 1.0), cv2.COLOR_RGB2GRAY)
    if scale != 1.0:
        shrink = cv2.INTER_AREA if scale < 1.0 else cv2.INTER_CUBIC
        g = cv2.resize(g, None, fx=scale, fy=scale, interpolation=shrink)
    out: NDArray[np.uint8] = np.round(g * 255.0).astype(np.uint8)
    return out


def _unscaled(xy: F64, scale: float) -> F64:
    """Pixel positions in an image resized by ``scale`` (cv2.resize's pixel-centre mapping)
    back in the original image."""
    out: F64 = (xy + 0.5) / scale - 0.5
    return out


def _detector(opts: PlaceOptions) -> cv2.Feature2D:
    sift: cv2.Feature2D = cv2.SIFT_create(nfeatures=opts.features, contrastThreshold=opts.contrast)  # type: ignore[attr-defined]
    if opts.affine_tilts == 0:
        return sift
    # rotateStepBase 72 (the paper's) and tilt step sqrt(2): Morel and Yu's sampling.
    affine: cv2.Feature2D = cv2.AffineFeature.create(sift, maxTilt=opts.affine_tilts, minTilt=0)
    return affine


def _features(
    detector: cv2.Feature2D,
    image: NDArray[np.floating],
    mask: NDArray[np.bool_] | None,
    work_side: int,
) -> tuple[F64, NDArray[np.float32] | None]:
    """Features of ``image`` (inside ``mask`` when given) detected at ``work_side``: (N, 2)
    positions in the image's own pixels and their descriptors (None when there are none).

    With a mask, the image is cropped to the mask's bounding box (plus a margin of 16 working
    pixels, so that descriptors and coarse scales near it see the photograph, not a reflected
    border) first: the detector's cost is the pixels it sees. It also means that the
    ``features`` best responses are kept inside the crop, not over the whole photograph (OpenCV
    keeps its best before it applies the mask): more features on the head."""
    h, w = image.shape[:2]
    scale = work_side / max(h, w)
    x0 = y0 = 0
    crop = np.asarray(image)
    small_mask = None
    if mask is not None:
        rows, cols = np.nonzero(mask)
        if rows.size == 0:
            return np.zeros((0, 2)), None
        pad = int(np.ceil(16 / scale))
        y0, y1 = max(int(rows.min()) - pad, 0), min(int(rows.max()) + pad + 1, h)
        x0, x1 = max(int(cols.min()) - pad, 0), min(int(cols.max()) + pad + 1, w)
        crop = crop[y0:y1, x0:x1]
        m = cv2.resize(
            mask[y0:y1, x0:x1].astype(np.uint8), None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST
        )
        small_mask = cv2.erode(m, np.ones((3, 3), np.uint8)) * 255
    kp, desc = detector.detectAndCompute(_grey(crop, scale), small_mask)
    if desc is None or not kp:
        return np.zeros((0, 2)), None
    xy = _unscaled(np.array([k.pt for k in kp], dtype=np.float64), scale) + np.array([x0, y0], float)
    return xy, np.asarray(desc, dtype=np.float32)


def _lifted_features(
    detector: cv2.Feature2D, photo: Photo, vertices: F64, triangles: NDArray[np.integer], work_side: int
) -> tuple[F64, NDArray[np.float32]]:
    """The features of a placed photograph where the model covers it (and its mask, if any),
    each lifted onto the mesh: (N, 3) points, NaN where a feature's pixel is off the surface,
    and their (N, 128) descriptors."""
    # Back faces culled: a feature seen through the eyes' or mouth's opening of the head
    # surface would otherwise be lifted onto the inside of the skull.
    cam = photo.camera
    frag = rasterize(cam, vertices, triangles, cull_backfaces=True)
    cover = frag.mask if photo.mask is None else frag.mask & photo.mask
    xy, desc = _features(detector, photo.image, cover, work_side)
    if desc is None:
        return np.zeros((0, 3)), np.zeros((0, 128), np.float32)
    col = np.clip(np.round(xy[:, 0]).astype(np.int64), 0, cam.width - 1)
    row = np.clip(np.round(xy[:, 1]).astype(np.int64), 0, cam.height - 1)
    tri = frag.triangle[row, col]
    ok = tri >= 0
    points = np.full((len(xy), 3), np.nan)
    corners = np.asarray(triangles)[tri[ok]]
    bary = frag.bary[row[ok], col[ok]].astype(np.float64)
    points[ok] = np.einsum("nk,nkd->nd", bary, vertices[corners])
    return points, desc


def place_photo(
    image: NDArray[np.floating],
    vertices: F64,
    triangles: NDArray[np.integer],
    placed: Sequence[Photo],
    *,
    focal_px: float,
    options: PlaceOptions | None = None,
    name: str = "photograph",
    cache: FeatureCache | None = None,
) -> Placement:
    """Recover the camera of ``image`` from its feature matches with ``placed`` lifted onto
    the mesh (the module's steps).

    Args:
        image: (H, W, 3) float RGB in [0, 1], the photograph to place.
        vertices: (V, 3) the model fitted to the placed photographs, their frame.
        triangles: (T, 3) its surface.
        placed: the photographs with cameras (masks, where given, limit their features further).
        focal_px: the photograph's focal length in its own pixels.
        options: how to match (plain SIFT by default; :data:`AFFINE_PLACE_OPTIONS` for ASIFT).
        name: how messages refer to the photograph.
        cache: features of the placed photographs kept between calls with the same
            ``vertices`` (filled as it goes; the placed photographs' names are the keys).

    Raises:
        InputError: no placed photographs, a focal length that is not positive, a bad image.
    """
    opts = PlaceOptions() if options is None else options
    found = _place(image, vertices, triangles, placed, focal_px=focal_px, opts=opts, name=name, cache=cache)
    return replace(found, features="asift" if opts.affine_tilts else "sift")


def _place(
    image: NDArray[np.floating],
    vertices: F64,
    triangles: NDArray[np.integer],
    placed: Sequence[Photo],
    *,
    focal_px: float,
    opts: PlaceOptions,
    name: str = "photograph",
    cache: FeatureCache | None = None,
) -> Placement:
    """:func:`place_photo` with its options resolved."""
    img = np.asarray(image)
    if img.ndim != 3 or img.shape[2] != 3:
        raise InputError(f"{name}: expected an (H, W, 3) image, got shape {img.shape}")
    if not placed:
        raise InputError(f"{name}: no placed photographs to match with")
    if not (np.isfinite(focal_px) and focal_px > 0):
        raise InputError(f"focal_px: expected a positive focal length, got {focal_px!r}")
    h, w = img.shape[:2]
    detector = _detector(opts)
    xy_new, desc = _features(detector, img, None, opts.work_side)
    if desc is None or len(xy_new) < opts.min_inliers:
        return Placement(
            None, 0, 0, float("nan"), failure=f"{len(xy_new)} features in it: too plain to match"
        )
    matcher = cv2.BFMatcher(cv2.NORM_L2)
    obj: list[F64] = []
    pix: list[F64] = []
    source: list[str] = []
    for photo in placed:
        key = (photo.name, opts.affine_tilts)
        if cache is not None and key in cache:
            lifted, desc_o = cache[key]
        else:
            lifted, desc_o = _lifted_features(detector, photo, vertices, triangles, opts.work_side)
            if cache is not None:
                cache[key] = (lifted, desc_o)
        if len(desc_o) < 2:
            continue
        pairs = matcher.knnMatch(desc, desc_o, k=2)
        good = [m[0] for m in pairs if len(m) == 2 and m[0].distance < opts.ratio * m[1].distance]
        pts = lifted[[m.trainIdx for m in good]].reshape(-1, 3)
        ok = np.isfinite(pts[:, 0])
        if not ok.any():
            continue
        obj.append(pts[ok])
        pix.append(xy_new[[m.queryIdx for m, keep in zip(good, ok, strict=True) if keep]])
        source += [photo.name] * int(ok.sum())
    n = sum(len(p) for p in pix)
    if n < opts.min_inliers:
        return Placement(
            None, n, 0, float("nan"), failure=f"{n} matches with the placed photographs: too few"
        )
    points, pixels, names = np.concatenate(obj), np.concatenate(pix), np.array(source)
    K = np.array([[focal_px, 0.0, (w - 1) / 2.0], [0.0, focal_px, (h - 1) / 2.0], [0.0, 0.0, 1.0]])
    threshold = opts.threshold * max(h, w)
    found, rvec, tvec, inl = cv2.solvePnPRansac(
        points, pixels, K, None, iterationsCount=5000, reprojectionError=threshold, confidence=0.9999,
        flags=cv2.SOLVEPNP_AP3P,
    )  # fmt: skip
    if not found or inl is None or len(inl) < opts.min_inliers:
        k = 0 if inl is None else len(inl)
        return Placement(None, n, k, float("nan"), failure=f"{k} of {n} matches agree on a camera: too few")
    idx = inl.ravel()
    rvec, tvec = cv2.solvePnPRefineLM(points[idx], pixels[idx], K, None, rvec, tvec)
    R = cv2.Rodrigues(rvec)[0]
    camera = Camera.centred(R, tvec.ravel(), focal_px, w, h)
    err = np.linalg.norm(camera.project(points) - pixels, axis=1)
    keep = np.isfinite(err) & (err <= threshold)
    k = int(keep.sum())
    rms = float(np.sqrt(np.mean(err[keep] ** 2))) if k else float("nan")
    per_view = {v: int(np.sum(keep & (names == v))) for v in dict.fromkeys(source)}
    if k < opts.min_inliers or k < opts.min_inlier_share * n:
        return Placement(
            None, n, k, rms, per_view, failure=f"{k} of {n} matches agree on a camera: too few to trust"
        )
    if not np.all(camera.depth(vertices[np.unique(np.asarray(triangles))]) > 0):
        return Placement(None, n, k, rms, per_view, failure="the camera found is inside the head")
    return Placement(camera, n, k, rms, per_view)
