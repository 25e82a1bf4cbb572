"""A synthetic subject photographed from three views with a smooth random skin, for the model-
based stereo tests (the fit package's and the command line's)."""

from __future__ import annotations

from dataclasses import dataclass, replace

import cv2
import numpy as np

from facesynth.annotations import Annotations
from facesynth.camera_file import CameraSet
from facesynth.render import TexturedMesh, render_textured
from facesynth.synth import make_scene
from facesynth.template import Template


@dataclass(frozen=True, eq=False)
class PhotographedScene:
    """68 landmarks labelled as the detector labels them (``ibug0`` ...), so stereo rounds
    drop the jawline as in a build; the true cameras; (H, W, 3) float64 renders per view."""

    annotations: Annotations
    cameras: CameraSet
    images: dict[str, np.ndarray]


def photographed_scene(template: Template) -> PhotographedScene:
    made = make_scene(
        3,
        n_cameras=3,
        landmarks="ibug68",
        sigma_px=0.0,
        image_size=(512, 512),
        azimuth_range=(-30.0, 30.0),
        focal_range=(1000.0, 1500.0),
        hint_error_deg=0.0,
    )
    points = tuple(
        replace(p, label=(p.label or "").replace("ibug_", "ibug")) for p in made.annotations.points
    )
    cams = made.truth.camera_set()
    rng = np.random.default_rng(1)
    skin = cv2.GaussianBlur(rng.uniform(0, 1, (512, 512, 3)).astype(np.float32), (0, 0), 2.0)
    mesh = TexturedMesh.from_template(template, made.truth.subject_vertices)
    images = {view: render_textured(cam, mesh, skin, supersample=1)[0] for view, cam in cams.cameras.items()}
    return PhotographedScene(replace(made.annotations, points=points), cams, images)
