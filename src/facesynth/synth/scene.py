"""Synthetic scenes for tests, benchmarks and the demo: a random subject seen by random cameras.

A subject is the template plus random identity modes (ICT-FaceKit's ``identity*.obj`` minus the
neutral) and optionally an expression shape; 2-8 cameras with different focal lengths look at
it from across the front hemisphere; the chosen vertices are projected, perturbed with Gaussian
pixel noise, and dropped where back-facing or outside the image. The result is an
:class:`~facesynth.annotations.Annotations` (what a user would mark) and the truth.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from facesynth.annotations import Annotations, ImageInfo, PointAnnotation, save_annotations
from facesynth.camera import Camera
from facesynth.camera_file import CameraSet, save_cameras
from facesynth.errors import InputError
from facesynth.rotation import view_direction, view_rotation
from facesynth.template import Template, load_ict_shape, load_template, vertex_normals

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


F64 = NDArray[np.float64]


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
    n_modes: int = 10,
    expression: Expression | None = None,
) -> tuple[F64, F64]:
    """A random subject: ``neutral + sum_j c_j (identity_j - neutral) + sum_e w_e (expr_e - neutral)``.

    Returns:
        vertices: (V, 3) float64; coefficients: (n_modes,) float64, ``c_j ~ N(0, identity_sigma^2)``.
    """
    coeffs = rng.normal(0.0, identity_sigma, size=n_modes)
    verts = template.vertices.copy()
    for j, cj in enumerate(coeffs):
        verts += cj * (load_ict_shape(f"identity{j:03d}") - template.vertices)
    for name, weight in _weights(expression).items():
        verts += weight * (load_ict_shape(name) - template.vertices)
    return verts, coeffs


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
    labels = _labels(tmpl, pose_ids, landmarks) + [None] * len(refine_ids)
    uses = ["pose"] * len(pose_ids) + ["refine"] * len(refine_ids)
    points = tuple(
        PointAnnotation(vertex=int(v), at=marks[int(v)], use=use, label=lab)  # type: ignore[arg-type]
        for v, lab, use in zip(vids, labels, uses, strict=True)
        if marks[int(v)]
    )
    weights = _weights(expression)
    expr_name = "neutral" if not weights else "+".join(sorted(weights))
    annotations = Annotations(expression=expr_name, images=images, points=points)
    truth = SceneTruth(
        cameras=cameras,
        subject_vertices=verts,
        points={int(v): verts[v].copy() for v in vids},
        identity=coeffs,
        expression=weights,
    )
    return SyntheticScene(annotations=annotations, truth=truth)


def _labels(template: Template, vids: NDArray[np.int64], landmarks: str | ArrayLike) -> list[str | None]:
    if isinstance(landmarks, str):
        return list(template.landmark_set(landmarks).labels)
    return [None] * len(vids)


def write_scene(scene: SyntheticScene, folder: str | os.PathLike[str]) -> tuple[Path, Path]:
    """Write ``annotations.json`` and ``truth.json`` (a cameras@1 document) into ``folder``."""
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    ann, truth = out / "annotations.json", out / "truth.json"
    save_annotations(ann, scene.annotations)
    save_cameras(truth, scene.truth.camera_set())
    return ann, truth
