"""Leave-one-view-out check of a built expression: render the model into a photograph that took
no part in building it and compare over the face.

The held-out photograph's camera comes from its landmarks alone (:func:`locate_photo`); the
face region is the polygon of its detected jawline and eyebrows (iBUG 0-26), so the region
does not depend on the model being judged. Compared: PSNR and SSIM (:mod:`facesynth.texture
.metrics`) of the render against the photograph there; where the model does not cover a pixel
of the region, the render is black there, which counts against it.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from facesynth.camera import Camera
from facesynth.checks import as_array
from facesynth.errors import InputError
from facesynth.texture.atlas import TextureBlend
from facesynth.texture.metrics import gradient_energy, psnr, ssim
from facesynth.typing import F64

__all__ = [
    "HoldoutResult",
    "HoldoutScore",
    "face_region",
    "holdout_check",
    "inner_face_region",
    "reference_mask",
    "save_side_by_side",
    "score_render",
]


@dataclass(frozen=True)
class HoldoutScore:
    """PSNR (dB) and SSIM over ``pixels`` pixels of the face region; ``coverage``: the share of
    the region the model covered; ``sharpness``: the render's mean gradient magnitude over the
    photograph's in the inner face (:func:`inner_face_region`; 1 is as sharp, NaN without one);
    ``head_iou``: the model's coverage against the photograph's person mask
    (:func:`reference_mask`) above the chin (:func:`facesynth.fit.silhouette_iou`);
    ``psnr_matched_db``: the PSNR once the render's exposure is matched to the photograph's (a
    gain per channel, least squares over the region): a held-out camera's exposure and white
    balance are its own, which no texture can know."""

    psnr_db: float
    ssim: float
    pixels: int
    coverage: float
    sharpness: float = float("nan")
    head_iou: float = float("nan")
    psnr_matched_db: float = float("nan")


def face_region(points68: F64, width: int, height: int) -> NDArray[np.bool_]:
    """(H, W) mask inside the polygon of the jawline (iBUG 0-16) and eyebrows (26 down to 17)."""
    import cv2

    p = as_array(points68, "points68", (68, 2))
    outline = np.concatenate([p[0:17], p[26:16:-1]])
    mask = np.zeros((height, width), dtype=np.uint8)
    cv2.fillPoly(mask, [np.round(outline).astype(np.int32)], 1)
    out: NDArray[np.bool_] = mask.astype(bool)
    return out


def inner_face_region(points68: F64, width: int, height: int) -> NDArray[np.bool_]:
    """(H, W) mask inside the convex hull of the eyebrows, eyes, nose and mouth (iBUG 17-67):
    where a texture's detail shows (and ghosts when photographs are averaged out of register)."""
    from facesynth.masks import marked_face

    return marked_face(as_array(points68, "points68", (68, 2))[17:], width, height, erode=0.0)


def reference_mask(image: F64, points68: F64) -> NDArray[np.bool_]:
    """(H, W) the person in a held-out photograph, cut without any model: GrabCut
    (:func:`facesynth.masks.person_mask`) started from the detected face (the jawline-and-brows
    polygon, :func:`face_region`, certainly the person) and an ellipse around it as large as a
    head (probably the person), so no model being judged shapes the mask it is judged by."""
    import cv2

    from facesynth.masks import person_mask

    h, w = image.shape[:2]
    core = face_region(points68, w, h)
    p = as_array(points68, "points68", (68, 2))
    x0, x1 = p[:, 0].min(), p[:, 0].max()
    y_brow, y_chin = p[17:27, 1].min(), p[8, 1]
    # A head is about 1.5 face widths wide (with the ears) and reaches a face height above the brows.
    centre = (round(0.5 * (x0 + x1)), round(0.5 * (y_brow + y_chin) - 0.25 * (y_chin - y_brow)))
    axes = (round(0.75 * (x1 - x0)), round(0.95 * (y_chin - y_brow)))
    guess = np.zeros((h, w), dtype=np.uint8)
    cv2.ellipse(guess, centre, axes, 0.0, 0.0, 360.0, 1, -1)
    return person_mask(image, guess.astype(bool) | core, core).mask


def score_render(
    render: F64,
    coverage: F64,
    photo: F64,
    region: NDArray[np.bool_],
    inner: NDArray[np.bool_] | None = None,
) -> HoldoutScore:
    """Compare a render with the photograph over ``region`` (and its sharpness over ``inner``)."""
    if render.shape != photo.shape or region.shape != photo.shape[:2]:
        raise InputError(
            f"render, photo, region: shapes differ ({render.shape}, {photo.shape}, {region.shape})"
        )
    sharpness = float("nan")
    if inner is not None and inner.any():
        sharpness = gradient_energy(render, inner) / max(gradient_energy(photo, inner), 1e-12)
    r, p = render[region], photo[region]
    gain = np.sum(r * p, axis=0) / np.maximum(np.sum(r * r, axis=0), 1e-12)
    return HoldoutScore(
        psnr_db=psnr(render, photo, region),
        psnr_matched_db=psnr(np.clip(render * gain, 0.0, 1.0), photo, region),
        ssim=ssim(render, photo, region),
        pixels=int(region.sum()),
        coverage=float(np.mean(coverage[region] > 0.5)),
        sharpness=sharpness,
    )


def save_side_by_side(
    path: str | os.PathLike[str],
    photo: F64,
    renders: dict[str, F64],
    region: NDArray[np.bool_],
    mask: NDArray[np.bool_] | None = None,
) -> None:
    """Photograph | each render, cropped to the face region's box (the person mask's, when
    given), with the region outlined in green and the mask in blue."""
    import cv2

    from facesynth.images import save_image

    ys, xs = np.nonzero(region if mask is None else region | mask)
    pad = 20
    y0, y1 = max(0, ys.min() - pad), min(region.shape[0], ys.max() + pad)
    x0, x1 = max(0, xs.min() - pad), min(region.shape[1], xs.max() + pad)

    def edge(m: NDArray[np.bool_]) -> NDArray[np.bool_]:
        out: NDArray[np.bool_] = (
            cv2.morphologyEx(m.astype(np.uint8), cv2.MORPH_GRADIENT, np.ones((3, 3), np.uint8)) > 0
        )
        return out

    lines = [(edge(region), (0.0, 1.0, 0.0))]
    if mask is not None:
        lines.append((edge(mask), (0.0, 0.3, 1.0)))
    panels = []
    for img in [photo, *renders.values()]:
        p = np.array(img, dtype=np.float64)
        for e, colour in lines:
            p[e] = colour
        panels.append(p[y0:y1, x0:x1])
    save_image(Path(path), np.concatenate(panels, axis=1))


@dataclass(frozen=True)
class HoldoutResult:
    """The held-out photograph, its face region, inner face (where sharpness is measured) and
    person mask (:func:`reference_mask`), and per model (``"fit"``, ``"template"``) the render,
    the located camera's focal length, how it was located (``"features"``, ``"landmarks"`` or
    ``"given"``) and the score."""

    photo: F64
    region: NDArray[np.bool_]
    inner: NDArray[np.bool_]
    mask: NDArray[np.bool_]
    renders: dict[str, F64]
    scores: dict[str, HoldoutScore]
    focal_px: dict[str, float]
    located_by: dict[str, str] = field(default_factory=dict)


def holdout_check(
    root: str | os.PathLike[str],
    expression: str,
    photo_path: str | os.PathLike[str],
    *,
    texture_size: int = 1024,
    blend: TextureBlend = "multiband",
    register: bool = True,
    camera: Camera | None = None,
) -> HoldoutResult:
    """Render the built ``expression`` and, for comparison, the untouched template textured the
    same way (same cameras, same photographs) into a held-out photograph; score both.

    Each model locates the held-out camera from the photograph's landmarks (re-matched from
    the build's nearest photograph where one is close,
    :func:`facesynth.project.locate.rematched_points`, once for both models) against its own
    landmark vertices (``facesynth locate``), then, when the build's cameras were adjusted to
    feature tracks, by feature matches with the photographs it was built from lifted onto its
    own mesh (:func:`facesynth.pose.locate.locate_by_features`), so a model whose shape is
    wrong is also placed worse, as it would be in use. ``camera``, when
    the true one is known (synthetic renders; in the build's frame), is used for both instead.
    ``blend`` and ``register``: how the textures are made
    (:func:`facesynth.texture.materials.template_textures`; the build's defaults).
    """
    from facesynth.fit.silhouette import head_triangles, silhouette_iou
    from facesynth.images import load_image
    from facesynth.landmarks import detect_landmarks
    from facesynth.pose.locate import locate_by_features, locate_camera
    from facesynth.project.locate import model_photos, rematched_points
    from facesynth.project.model import load_project
    from facesynth.render import render_textured
    from facesynth.template import IBUG_POSE, load_template
    from facesynth.texture.materials import template_textures

    project = load_project(root)
    folder = project.folder(expression)
    template = load_template()
    camera_set = folder.load_cameras()
    cams = camera_set.cameras
    # The photographs the build placed by feature matches texture the model too.
    photos = model_photos(project, expression, camera_set)
    annotations = folder.load_annotations()
    image = np.asarray(load_image(photo_path), dtype=np.float64)
    if project.calibration is not None:
        # The model was built from undistorted photographs: the held-out one is seen the same way.
        from facesynth.lens import load_calibration, undistort_image

        calib = load_calibration(project.root / project.calibration)
        stem = Path(photo_path).stem
        if stem in calib.cameras:
            image = np.asarray(
                undistort_image(image.astype(np.float32), calib.cameras[stem]), dtype=np.float64
            )
    h, w = image.shape[:2]
    # The regions measured over are dlib's, whatever the project uses, so that figures of
    # projects built with either landmark model compare; the camera is placed by the project's.
    face = detect_landmarks(image, name=Path(photo_path).name)
    marked = (
        face
        if project.settings.resolved_landmark_model == "dlib"
        else detect_landmarks(
            image, name=Path(photo_path).name, model=project.settings.resolved_landmark_model
        )
    )
    region = face_region(face.points, w, h)
    inner = inner_face_region(face.points, w, h)
    mask = reference_mask(image, face.points)
    head = head_triangles(template)
    ids = np.array(IBUG_POSE)
    shared_f = float(np.median([c.f for c in cams.values()]))
    models = {"fit": folder.read_vertices(), "template": template.vertices}
    # Features lifted onto the model are only as right as the model off the face: one whose
    # cameras the feature tracks fixed (three or more photographs), not one from two views
    # (UTwente from two: tongue-out 28.48 -> 27.99 dB and tongue-side 29.43 -> 28.70 dB located
    # by features).
    by_features = bool(camera_set.extra.get("tracks"))
    renders, scores, focal = {}, {}, {}
    located_by: dict[str, str] = {}
    points = marked.points
    if camera is None:
        # The marks re-matched from the build's nearest photograph, as `facesynth locate` does,
        # once, from the fit's camera, so that both models are located from the same marks.
        fit_marks = models["fit"][template.landmarks68[ids]]
        start = locate_camera(fit_marks, marked.points[ids], w, h, focal_px=shared_f, name="fit").camera
        points = rematched_points(
            annotations, photos, image, marked.points, start, marked.width, fit_marks.mean(axis=0)
        )
    ok = np.all(np.isfinite(points[ids]), axis=1)
    for label, vertices in models.items():
        mesh, textures = template_textures(
            template, vertices, photos, texture_size, blend=blend, register=register
        )
        if camera is None:
            marks = (vertices[template.landmarks68[ids]][ok], points[ids][ok])
            start = locate_camera(*marks, w, h, focal_px=shared_f, name=label).camera
            seen, located_by[label] = start, "landmarks"
            if by_features:
                found = locate_by_features(
                    image, vertices, template.triangles, photos, start, marks=marks, name=label
                )
                seen, located_by[label] = found.camera, found.by
        else:
            seen, located_by[label] = camera, "given"
        render, coverage = render_textured(seen, mesh, {name: t.texture for name, t in textures.items()})
        renders[label] = render
        score = score_render(render, coverage, image, region, inner)
        head_iou = silhouette_iou(seen, vertices, head, mask, vertices[template.landmarks68[8]])
        scores[label] = replace(score, head_iou=head_iou)
        focal[label] = seen.f
    return HoldoutResult(
        photo=image,
        region=region,
        inner=inner,
        mask=mask,
        renders=renders,
        scores=scores,
        focal_px=focal,
        located_by=located_by,
    )
