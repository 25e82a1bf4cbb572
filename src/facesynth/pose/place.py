"""Placing a photograph that has no readable face (a profile, a back view) against the model
built from the others (beyond the paper, whose every photograph was marked by hand).

Such a photograph still shows the ears, the side and the back of the head, which no frontal
photograph does. It is placed by what it shares with its neighbours:

1. SIFT features (Lowe 2004; OpenCV's ``cv2.SIFT``) in it and in every placed photograph, the
   latter only where the fitted model covers the photograph;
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

from collections.abc import Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import NDArray

from facesynth.camera import Camera
from facesynth.errors import InputError
from facesynth.images import Photo
from facesynth.render import rasterize
from facesynth.typing import F64

__all__ = ["PlaceOptions", "Placement", "place_photo"]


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
    """

    ratio: float = 0.8
    features: int = 6000
    threshold: float = 0.008
    min_inliers: int = 20
    min_inlier_share: float = 0.2
    work_side: int = 1024
    contrast: float = 0.01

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
    """

    camera: Camera | None
    matches: int
    inliers: int
    rms_px: float
    per_view: dict[str, int] = field(default_factory=dict)
    failure: str | None = None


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


def place_photo(
    image: NDArray[np.floating],
    vertices: F64,
    triangles: NDArray[np.integer],
    placed: Sequence[Photo],
    *,
    focal_px: float,
    options: PlaceOptions | None = None,
    name: str = "photograph",
) -> Placement:
    """Recover the camera of ``image`` from its feature matches with ``placed`` lifted onto
    the mesh (the module's steps).

    Args:
        image: (H, W, 3) float RGB in [0, 1], the photograph to place.
        vertices: (V, 3) the model fitted to the placed photographs, their frame.
        triangles: (T, 3) its surface.
        placed: the photographs with cameras (masks, where given, limit their features further).
        focal_px: the photograph's focal length in its own pixels.
        name: how messages refer to the photograph.

    Raises:
        InputError: no placed photographs, a focal length that is not positive, a bad image.
    """
    opts = PlaceOptions() if options is None else options
    img = np.asarray(image)
    if img.ndim != 3 or img.shape[2] != 3:
        raise InputError(f"{name}: expected an (H, W, 3) image, got shape {img.shape}")
    if not placed:
        raise InputError(f"{name}: no placed photographs to match with")
    if not (np.isfinite(focal_px) and focal_px > 0):
        raise InputError(f"focal_px: expected a positive focal length, got {focal_px!r}")
    h, w = img.shape[:2]
    sift = cv2.SIFT_create(nfeatures=opts.features, contrastThreshold=opts.contrast)  # type: ignore[attr-defined]
    scale = opts.work_side / max(h, w)
    kp, desc = sift.detectAndCompute(_grey(img, scale), None)
    if desc is None or len(kp) < opts.min_inliers:
        return Placement(None, 0, 0, float("nan"), failure=f"{len(kp)} features in it: too plain to match")
    xy_new = _unscaled(np.array([k.pt for k in kp], dtype=np.float64), scale)
    matcher = cv2.BFMatcher(cv2.NORM_L2)
    obj: list[F64] = []
    pix: list[F64] = []
    source: list[str] = []
    for photo in placed:
        cam = photo.camera
        # Back faces culled: a feature seen through the eyes' or mouth's opening of the head
        # surface would otherwise be lifted onto the inside of the skull.
        frag = rasterize(cam, vertices, triangles, cull_backfaces=True)
        cover = frag.mask if photo.mask is None else frag.mask & photo.mask
        s = opts.work_side / max(cam.width, cam.height)
        small = cv2.resize(cover.astype(np.uint8), None, fx=s, fy=s, interpolation=cv2.INTER_NEAREST)
        small = cv2.erode(small, np.ones((3, 3), np.uint8))
        kp_o, desc_o = sift.detectAndCompute(_grey(photo.image, s), small * 255)
        if desc_o is None or len(kp_o) < 2:
            continue
        pairs = matcher.knnMatch(desc, desc_o, k=2)
        good = [m[0] for m in pairs if len(m) == 2 and m[0].distance < opts.ratio * m[1].distance]
        if not good:
            continue
        xy_o = _unscaled(np.array([kp_o[m.trainIdx].pt for m in good], dtype=np.float64), s)
        col = np.clip(np.round(xy_o[:, 0]).astype(np.int64), 0, cam.width - 1)
        row = np.clip(np.round(xy_o[:, 1]).astype(np.int64), 0, cam.height - 1)
        tri = frag.triangle[row, col]
        ok = tri >= 0
        if not ok.any():
            continue
        t = np.asarray(triangles)[tri[ok]]
        bary = frag.bary[row[ok], col[ok]].astype(np.float64)
        obj.append(np.einsum("nk,nkd->nd", bary, vertices[t]))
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
