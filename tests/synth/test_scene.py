from pathlib import Path

import numpy as np
import pytest

from facesynth.annotations import load_annotations
from facesynth.camera_file import load_cameras
from facesynth.rotation import view_direction
from facesynth.synth import make_scene, write_scene
from facesynth.template import Template


def test_same_seed_same_scene_other_seed_other_scene() -> None:
    a, b, c = make_scene(4), make_scene(4), make_scene(5)
    assert a.annotations.to_json() == b.annotations.to_json()
    assert a.annotations.to_json() != c.annotations.to_json()


@pytest.mark.parametrize("n_cameras", [2, 5, 8])
def test_cameras_lie_in_the_requested_ranges(n_cameras: int) -> None:
    scene = make_scene(11, n_cameras=n_cameras, landmarks="dense112")
    for name, cam in scene.truth.cameras.items():
        assert 800.0 <= cam.f <= 4000.0
        d = -cam.optical_axis  # each camera looks at (a point near) the head's centre
        az = np.degrees(np.arctan2(d[0], d[2]))
        el = np.degrees(np.arcsin(d[1]))
        assert -70.0 <= az <= 70.0
        assert -20.0 <= el <= 20.0
        hint = scene.annotations.images[name]
        hinted = view_direction(hint.azimuth_deg, hint.elevation_deg)
        off = np.degrees(np.arccos(np.clip(hinted @ d, -1, 1)))
        assert off < 20.0  # a rough hint, as a user would give
        # The head is in frame: every marked point lies inside the image.
        for p in scene.annotations.points:
            if name in p.at:
                assert scene.annotations.images[name].contains(*p.at[name])


def test_noise_free_marks_are_exact_projections_and_back_faces_are_dropped(
    template: Template,
) -> None:
    scene = make_scene(3, landmarks="dense112", sigma_px=0.0)
    verts = scene.truth.subject_vertices
    normals = template.vertex_normals(verts)
    marked = {p.vertex: p for p in scene.annotations.points}
    dropped = 0
    for name, cam in scene.truth.cameras.items():
        for v in template.landmark_set("dense112").vertices:
            facing = normals[v] @ (cam.centre - verts[v]) > 0
            inside = cam.in_image(cam.project(verts[v][None]))[0]
            seen = v in marked and name in marked[v].at
            assert seen == (facing and inside)
            dropped += not facing
            if seen:
                np.testing.assert_allclose(marked[v].at[name], cam.project(verts[v][None])[0], atol=1e-9)
    assert dropped > 0  # the extreme side views do hide some points


def test_noise_has_the_requested_size() -> None:
    clean = make_scene(8, landmarks="dense112", sigma_px=0.0)
    noisy = make_scene(8, landmarks="dense112", sigma_px=2.0)
    diffs = [
        np.asarray(p.at[k]) - np.asarray(q.at[k])
        for p, q in zip(noisy.annotations.points, clean.annotations.points, strict=True)
        for k in p.at
    ]
    assert np.std(np.concatenate(diffs)) == pytest.approx(2.0, rel=0.15)


def test_identity_and_expression_change_the_subject(template: Template) -> None:
    neutral = make_scene(1, identity_sigma=0.0).truth.subject_vertices
    np.testing.assert_allclose(neutral, template.vertices)
    person = make_scene(1).truth.subject_vertices
    assert np.abs(person - template.vertices).max() > 0.3
    smiling = make_scene(1, identity_sigma=0.0, expression=("jawOpen", 1.0)).truth.subject_vertices
    assert np.abs(smiling - template.vertices).max() > 1.0


def test_scene_files_round_trip(tmp_path: Path) -> None:
    scene = make_scene(2)
    ann_path, truth_path = write_scene(scene, tmp_path / "scene")
    ann = load_annotations(ann_path)
    truth = load_cameras(truth_path)
    assert ann.to_json() == scene.annotations.to_json()
    assert set(truth.cameras) == set(ann.images)
    assert len(truth.extra["identity"]) == 10
    for v, p in scene.truth.points.items():
        np.testing.assert_allclose(truth.points[v], p)


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="2 to 8"):
        make_scene(0, n_cameras=1)
    with pytest.raises(ValueError, match="non-negative"):
        make_scene(0, sigma_px=-1.0)
    with pytest.raises(ValueError, match="vertex ids"):
        make_scene(0, landmarks=[0, 10**6])
