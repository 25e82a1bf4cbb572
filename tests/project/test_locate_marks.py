"""A new photograph's landmarks made consistent with the build's before it is located."""

from __future__ import annotations

import numpy as np
import pytest

from facesynth.annotations import Annotations, ImageInfo, PointAnnotation
from facesynth.errors import ProjectError
from facesynth.landmarks import detect_landmarks
from facesynth.landmarks.annotate import IBUG_JAW
from facesynth.project.locate import consistent_marks, rematched_points
from facesynth.render import rasterize
from facesynth.synth.scan import load_lps_head
from tests.pose.helpers import render_lps

pytestmark = pytest.mark.slow

SIZE = 512
# Re-matched, the new photograph's marks lie on the same surface points as the build
# photograph's, within this (median, pixels); the fresh detections slide further with the view
# (measured: 0.34 px re-matched, 1.42 px as detected).
MAX_MEDIAN_PX = 1.0


def test_re_matched_marks_sit_on_the_build_photographs_surface_points() -> None:
    mesh, _ = load_lps_head()
    near, _ = render_lps(0.0, 2.0, SIZE)
    new, _ = render_lps(10.0, 3.0, SIZE)
    theirs = detect_landmarks(near.image, name="near", model="mediapipe").points
    annotations = Annotations(
        expression="neutral",
        images={near.name: ImageInfo(name=near.name, width=SIZE, height=SIZE)},
        points=tuple(
            PointAnnotation(vertex=i, at={near.name: theirs[i]}, label=f"ibug{i}") for i in range(68)
        ),
    )
    face = detect_landmarks(new.image, name="new", model="mediapipe")
    centre = mesh.vertices.mean(axis=0)
    again = consistent_marks(annotations, [near], new.image, face.points, new.camera, face.width, centre)
    assert again is not None
    # What a located photograph is resected from: these, as there are enough of them.
    used = rematched_points(annotations, [near], new.image, face.points, new.camera, face.width, centre)
    assert np.array_equal(used, again, equal_nan=True)

    # Where the build photograph's marks are on the scan, and so where the new view sees them.
    depth = rasterize(near.camera, mesh.vertices, mesh.triangles).depth
    ids = np.array([i for i in range(68) if i not in IBUG_JAW])
    px = np.rint(theirs[ids]).astype(int)
    z = depth[px[:, 1], px[:, 0]]
    rays = near.camera.ray_directions(theirs[ids])
    cos = rays @ near.camera.optical_axis
    truth = new.camera.project(near.camera.centre + rays * (z / cos)[:, None])

    moved = np.linalg.norm(again[ids] - truth, axis=1)
    fresh = np.linalg.norm(face.points[ids] - truth, axis=1)
    assert np.isfinite(moved).mean() > 0.9
    assert np.nanmedian(moved) <= MAX_MEDIAN_PX, (np.nanmedian(moved), np.median(fresh))
    assert np.nanmedian(moved) < np.median(fresh), (np.nanmedian(moved), np.median(fresh))
    # The jawline is the outline in each view, not surface points: kept as detected.
    jaw = np.array(sorted(IBUG_JAW))
    assert np.array_equal(again[jaw], face.points[jaw])


def test_no_photograph_near_enough_leaves_the_detections() -> None:
    """Patches do not correlate across a large turn: a photograph 30 degrees away is not used."""
    near, _ = render_lps(-20.0, 2.0, 128)
    new, _ = render_lps(10.0, 3.0, 128)
    annotations = Annotations(
        expression="neutral",
        images={near.name: ImageInfo(name=near.name, width=128, height=128)},
        points=(PointAnnotation(vertex=0, at={near.name: np.array([60.0, 60.0])}, label="ibug30"),),
    )
    centre = load_lps_head()[0].vertices.mean(axis=0)
    detected = np.full((68, 2), 50.0)
    assert consistent_marks(annotations, [near], new.image, detected, new.camera, 60.0, centre) is None
    # ... and the detections are located by as they are.
    used = rematched_points(annotations, [near], new.image, detected, new.camera, 60.0, centre)
    assert np.array_equal(used, detected)


def test_a_photograph_at_another_scale_is_not_re_matched() -> None:
    """The correlation window is the same size in both photographs: a new photograph seeing the
    face half as large (a camera twice as far) is not re-matched."""
    near, _ = render_lps(0.0, 2.0, 128)
    new, _ = render_lps(5.0, 3.0, 128)
    c = new.camera.centre
    centre = load_lps_head()[0].vertices.mean(axis=0)
    far = new.camera.replace(t=-new.camera.R @ (centre + 2.0 * (c - centre)))
    annotations = Annotations(
        expression="neutral",
        images={near.name: ImageInfo(name=near.name, width=128, height=128)},
        points=(PointAnnotation(vertex=0, at={near.name: np.array([60.0, 60.0])}, label="ibug30"),),
    )
    assert consistent_marks(annotations, [near], new.image, np.zeros((68, 2)), far, 60.0, centre) is None


def test_no_marked_photograph_is_refused() -> None:
    near, _ = render_lps(-5.0, 2.0, 128)
    annotations = Annotations(
        expression="neutral", images={"other": ImageInfo(name="other", width=128, height=128)}
    )
    with pytest.raises(ProjectError, match="photos"):
        consistent_marks(annotations, [near], near.image, np.zeros((68, 2)), near.camera, 60.0, np.zeros(3))
