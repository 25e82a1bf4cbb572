"""Synthetic scenes for tests, benchmarks and the demo: a random subject seen by random cameras.

A subject is the template plus random identity modes (ICT-FaceKit's ``identity*.obj`` minus the
neutral) and optionally an expression shape; 2-8 cameras with different focal lengths look at
it from across the front hemisphere; the chosen vertices are projected, perturbed with Gaussian
pixel noise, and dropped where back-facing or outside the image. The result is an
:class:`~facesynth.annotations.Annotations` (what a user would mark) and the truth.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from facesynth.annotations import (
    Annotations,
    CurveAnnotation,
    ImageInfo,
    PointAnnotation,
    save_annotations,
)
from facesynth.camera import Camera
from facesynth.camera_file import CameraSet, save_cameras
from facesynth.errors import InputError
from facesynth.project.layout import ExpressionFolder
from facesynth.rotation import view_direction, view_rotation
from facesynth.template import Template, load_template, vertex_normals
from facesynth.template.polylines import points_along
from facesynth.template.shape_model import IDENTITY_MODES, compose_shape, random_identity
from facesynth.typing import F64

__all__ = [
    "MILD_EXPRESSIONS",
    "SceneTruth",
    "SyntheticScene",
    "make_scene",
    "make_subject",
    "write_scene",
]

# Mild expressions for fitting tests, as ICT shape weights: a smile, a brow raise, a slight
# jaw drop.
MILD_EXPRESSIONS: dict[str, dict[str, float]] = {
    "smile": {"mouthSmile_L": 0.5, "mouthSmile_R": 0.5, "cheekSquint_L": 0.2, "cheekSquint_R": 0.2},
    "brow_raise": {"browInnerUp_L": 0.6, "browInnerUp_R": 0.6, "browOuterUp_L": 0.6, "browOuterUp_R": 0.6},
    "jaw_drop": {"jawOpen": 0.25},
}

Expression = Mapping[str, float] | tuple[str, float]


def _weights(expression: Expression | None) -> dict[str, float]:
    if expression is None:
        return {}
    if isinstance(expression, tuple):
        name, weight = expression
        return {name: float(weight)}
    return {k: float(v) for k, v in expression.items()}


@dataclass(frozen=True, eq=False)
class SceneTruth:
    """Ground truth of a synthetic scene.

    Attributes:
        cameras: image name -> true Camera.
        subject_vertices: (V, 3) float64 the subject's mesh (template topology).
        points: vertex id -> (3,) true 3D position, for every chosen vertex.
        identity: (n_modes,) float64 identity coefficients.
        expression: ICT expression shape -> weight (empty for a neutral face).
    """

    cameras: dict[str, Camera]
    subject_vertices: F64
    points: dict[int, F64]
    identity: F64
    expression: dict[str, float]

    def camera_set(self) -> CameraSet:
        extra: dict[str, Any] = {"identity": self.identity.tolist(), "expression": self.expression}
        return CameraSet(cameras=self.cameras, points=self.points, rms_px=0.0, extra=extra)


@dataclass(frozen=True, eq=False)
class SyntheticScene:
    """Annotations a user would have made, and the truth behind them."""

    annotations: Annotations
    truth: SceneTruth


def make_subject(
    rng: np.random.Generator,
    template: Template,
    *,
    identity_sigma: float = 1.0,
    n_modes: int = IDENTITY_MODES,
    expression: Expression | None = None,
) -> tuple[F64, F64]:
    """A random subject: ``neutral + sum_j c_j (identity_j - neutral) + sum_e w_e (expr_e - neutral)``
    (:func:`facesynth.template.shape_model.compose_shape`).

    Returns:
        vertices: (V, 3) float64; coefficients: (n_modes,) float64, ``c_j ~ N(0, identity_sigma^2)``.
    """
    coeffs = random_identity(rng, n_modes=n_modes, sigma=identity_sigma)
    return compose_shape(template, coeffs, _weights(expression)), coeffs


def _landmark_vertices(template: Template, landmarks: str | ArrayLike) -> NDArray[np.int64]:
    if isinstance(landmarks, str):
        return template.landmark_set(landmarks).vertices
    ids = np.asarray(landmarks, dtype=np.int64).reshape(-1)
    if ids.size == 0 or ids.min() < 0 or ids.max() >= template.n_vertices:
        raise InputError(f"landmarks: vertex ids must lie in [0, {template.n_vertices})")
    return ids


def make_scene(
    seed: int = 0,
    *,
    n_cameras: int = 5,
    landmarks: str | ArrayLike = "pose13",
    refine: str | ArrayLike | None = None,
    curves: Sequence[str] = (),
    curve_views: int = 3,
    sigma_px: float = 0.5,
    image_size: tuple[int, int] = (1024, 1024),
    focal_range: tuple[float, float] = (800.0, 4000.0),
    azimuth_range: tuple[float, float] = (-70.0, 70.0),
    elevation_range: tuple[float, float] = (-20.0, 20.0),
    fill_range: tuple[float, float] = (0.45, 0.75),
    hint_error_deg: float = 10.0,
    roll_deg: float = 5.0,
    identity_sigma: float = 1.0,
    expression: Expression | None = None,
    template: Template | None = None,
) -> SyntheticScene:
    """Generate a random scene.

    Args:
        seed: random seed; the same seed gives the same scene.
        n_cameras: number of views, 2-8.
        landmarks: a landmark set name (``"pose13"``, ``"ibug68"``, ``"dense112"``) or vertex ids,
            marked with ``use="pose"``.
        refine: further vertices (set name or ids) marked with ``use="refine"`` (§2.3); those
            already in ``landmarks`` are skipped.
        curves: template polylines to trace as drawn curves (§2.3), each in the ``curve_views``
            views that see all of it most frontally; a traced curve is the projected polyline
            resampled every 4 px, each sample perturbed by the pixel noise.
        sigma_px: standard deviation of the Gaussian pixel noise added to every mark.
        image_size: (width, height) in pixels.
        focal_range: focal lengths are drawn log-uniformly from this range (pixels).
        azimuth_range: camera azimuths spread evenly over this range, each jittered by up to a
            quarter of the spacing (degrees).
        elevation_range: elevations drawn uniformly (degrees).
        fill_range: the head's width covers this fraction of the image width; it sets the
            distance given the focal length.
        hint_error_deg: the view hints written to the annotations are the true azimuth and
            elevation plus a uniform error of up to this much, rounded to 5 degrees.
        roll_deg: each camera is rolled by up to this much about its optical axis.
        identity_sigma: standard deviation of the identity coefficients.
        expression: optional ICT expression weights (a mapping, or one (name, weight) pair),
            e.g. one of :data:`MILD_EXPRESSIONS`.
    """
    if not 2 <= n_cameras <= 8:
        raise InputError(f"n_cameras: expected 2 to 8 views, got {n_cameras}")
    if sigma_px < 0:
        raise InputError(f"sigma_px: expected a non-negative noise level, got {sigma_px}")
    rng = np.random.default_rng(seed)
    tmpl = load_template() if template is None else template
    pose_ids = _landmark_vertices(tmpl, landmarks)
    refine_ids = np.zeros(0, dtype=np.int64) if refine is None else _landmark_vertices(tmpl, refine)
    refine_ids = np.array([v for v in refine_ids if v not in set(pose_ids.tolist())], dtype=np.int64)
    vids = np.concatenate([pose_ids, refine_ids])
    verts, coeffs = make_subject(rng, tmpl, identity_sigma=identity_sigma, expression=expression)
    normals = vertex_normals(verts, tmpl.triangles)
    face = tmpl.part_vertices("face")
    centre = 0.5 * (verts[face].min(axis=0) + verts[face].max(axis=0))
    head_width = float(np.ptp(verts[face, 0]))
    W, H = image_size

    lo, hi = azimuth_range
    spacing = (hi - lo) / max(n_cameras - 1, 1)
    azimuths = np.linspace(lo, hi, n_cameras) + rng.uniform(-0.25, 0.25, n_cameras) * spacing
    azimuths = np.clip(azimuths, lo, hi)
    elevations = rng.uniform(*elevation_range, size=n_cameras)
    focals = np.exp(rng.uniform(np.log(focal_range[0]), np.log(focal_range[1]), n_cameras))
    fills = rng.uniform(*fill_range, size=n_cameras)

    cameras: dict[str, Camera] = {}
    images: dict[str, ImageInfo] = {}
    marks: dict[int, dict[str, NDArray[np.float64]]] = {int(v): {} for v in vids}
    for k in range(n_cameras):
        name = f"view{k}"
        R = view_rotation(azimuths[k], elevations[k], rng.uniform(-roll_deg, roll_deg))
        distance = focals[k] * head_width / (fills[k] * W)
        # Aim a little off the head's centre so the face is not always mid-frame.
        target = centre + rng.normal(0.0, 0.05 * head_width, 3)
        cam_centre = target + distance * view_direction(azimuths[k], elevations[k])
        cam = Camera.centred(R, -R @ cam_centre, float(focals[k]), W, H)
        cameras[name] = cam
        hint_az = 5.0 * np.round((azimuths[k] + rng.uniform(-hint_error_deg, hint_error_deg)) / 5.0)
        hint_el = 5.0 * np.round((elevations[k] + rng.uniform(-hint_error_deg, hint_error_deg)) / 5.0)
        images[name] = ImageInfo(
            name=name,
            width=W,
            height=H,
            azimuth_deg=float(hint_az) + 0.0,
            elevation_deg=float(hint_el) + 0.0,
        )
        p = verts[vids]
        px = cam.project(p)
        px = px + rng.normal(0.0, sigma_px, px.shape)
        facing = np.einsum("ij,ij->i", normals[vids], cam.centre - p) > 0
        visible = facing & cam.in_image(px) & (cam.depth(p) > 0)
        for v, xy, ok in zip(vids, px, visible, strict=True):
            if ok:
                marks[int(v)][name] = xy
    drawn = _draw_curves(rng, tmpl, verts, cameras, curves, curve_views, sigma_px)
    labels = _labels(tmpl, pose_ids, landmarks) + [None] * len(refine_ids)
    uses = ["pose"] * len(pose_ids) + ["refine"] * len(refine_ids)
    points = tuple(
        PointAnnotation(vertex=int(v), at=marks[int(v)], use=use, label=lab)  # type: ignore[arg-type]
        for v, lab, use in zip(vids, labels, uses, strict=True)
        if marks[int(v)]
    )
    weights = _weights(expression)
    expr_name = "neutral" if not weights else "+".join(sorted(weights))
    annotations = Annotations(expression=expr_name, images=images, points=points, curves=drawn)
    truth = SceneTruth(
        cameras=cameras,
        subject_vertices=verts,
        points={int(v): verts[v].copy() for v in vids},
        identity=coeffs,
        expression=weights,
    )
    return SyntheticScene(annotations=annotations, truth=truth)


CURVE_SPACING_PX = 4.0
# A view draws a curve only if it sees at least this fraction of the polyline.
MIN_VISIBLE = 0.6


def _draw_curves(
    rng: np.random.Generator,
    template: Template,
    verts: F64,
    cameras: Mapping[str, Camera],
    names: Sequence[str],
    n_views: int,
    sigma_px: float,
) -> tuple[CurveAnnotation, ...]:
    out = []
    lo, hi = verts.min(axis=0), verts.max(axis=0)
    axis_point = np.array([0.0, 0.0, 0.5 * (lo[2] + hi[2])])
    for name in names:
        ids = template.polyline(name)
        p = verts[ids]
        # Vertex normals say little about the rims of the eye and mouth openings (they curl
        # into the head), so a curve's visibility is judged by the direction away from the
        # head's vertical axis: it must face each view, up to the silhouette.
        outward = p - axis_point
        outward[:, 1] = 0.0
        outward /= np.maximum(np.linalg.norm(outward, axis=1, keepdims=True), 1e-9)
        runs: dict[str, tuple[int, int]] = {}
        score: dict[str, float] = {}
        for cam_name, cam in cameras.items():
            to_cam = cam.centre - p
            cosines = np.einsum("ij,ij->i", outward, to_cam) / np.linalg.norm(to_cam, axis=1)
            seen = (cosines > -0.1) & cam.in_image(cam.project(p))
            # The longest visible run: a person draws what they see of the feature.
            best, start = (0, 0), None
            for k, ok in enumerate(np.append(seen, False)):
                if ok and start is None:
                    start = k
                elif not ok and start is not None:
                    if k - start > best[1] - best[0]:
                        best = (start, k)
                    start = None
            if best[1] - best[0] >= max(2, int(MIN_VISIBLE * len(ids))):
                runs[cam_name] = best
                score[cam_name] = float(cosines[best[0] : best[1]].mean())
        chosen = sorted(score, key=lambda k: -score[k])[:n_views]
        at: dict[str, NDArray[np.float64]] = {}
        for cam_name in chosen:
            a, b = runs[cam_name]
            px = cameras[cam_name].project(p[a:b])
            length = float(np.sum(np.linalg.norm(np.diff(px, axis=0), axis=1)))
            samples = points_along(px, np.linspace(0.0, 1.0, max(int(length / CURVE_SPACING_PX), 2)))
            noisy = samples + rng.normal(0.0, sigma_px, samples.shape)
            at[cam_name] = noisy if np.all(cameras[cam_name].in_image(noisy)) else samples
        if at:
            out.append(CurveAnnotation(polyline=name, at=at))
    return tuple(out)


def _labels(template: Template, vids: NDArray[np.int64], landmarks: str | ArrayLike) -> list[str | None]:
    if isinstance(landmarks, str):
        return list(template.landmark_set(landmarks).labels)
    return [None] * len(vids)


def write_scene(scene: SyntheticScene, folder: str | os.PathLike[str]) -> tuple[Path, Path]:
    """Write ``annotations.json`` and ``truth.json`` (a cameras@1 document) into ``folder``."""
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    ann, truth = ExpressionFolder(out).annotations, out / "truth.json"
    save_annotations(ann, scene.annotations)
    save_cameras(truth, scene.truth.camera_set())
    return ann, truth
