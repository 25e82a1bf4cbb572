"""Cameras adjusted to feature tracks: round trips from cameras off by degrees and a long lens."""

from __future__ import annotations

import numpy as np
import pytest

from facesynth.annotations import Annotations
from facesynth.camera import Camera
from facesynth.camera_file import CameraSet
from facesynth.errors import InputError
from facesynth.pose import FeatureTracks, TrackBundleOptions, TrackedExpression, refine_with_tracks
from facesynth.rotation import rodrigues, rotation_angle_deg
from facesynth.synth import make_scene

# Tracks found to a fraction of a pixel: the cameras come back this near the truth.
MAX_ROTATION_ERR_DEG = 0.1
MAX_FOCAL_ERR = 0.01
TRACK_NOISE_PX = 0.3
FOCAL_PX = 1500.0


def _tracks(cameras: dict[str, Camera], points: np.ndarray, rng: np.random.Generator) -> FeatureTracks:
    """Every point seen in every photograph (with noise), as tracks."""
    names = tuple(cameras)
    xy = np.concatenate([cameras[n].project(points) for n in names])
    xy += rng.normal(0.0, TRACK_NOISE_PX, xy.shape)
    P = len(points)
    return FeatureTracks(
        image_names=names,
        obs_image=np.repeat(np.arange(len(names)), P),
        obs_track=np.tile(np.arange(P), len(names)),
        obs_xy=xy,
        pairs={},
    )


def _perturbed(
    cameras: dict[str, Camera], centre: np.ndarray, rng: np.random.Generator, focal_factor: float
) -> dict[str, Camera]:
    """Each camera turned by about 3 degrees about the head's centre and moved back with a longer
    lens (what a landmark solution held to the template's depth gives)."""
    out = {}
    for n, cam in cameras.items():
        Q = rodrigues(rng.normal(0.0, np.radians(3.0), 3))
        R = cam.R @ Q.T
        C = centre + focal_factor * (Q @ (cam.centre - centre))
        out[n] = cam.replace(R=R, t=-R @ C, f=cam.f * focal_factor)
    return out


def _worst_relative_rotation(found: dict[str, Camera], truth: dict[str, Camera]) -> float:
    ref = next(iter(truth))
    return max(
        float(rotation_angle_deg(found[n].R @ found[ref].R.T, truth[n].R @ truth[ref].R.T)) for n in truth
    )


def _subject_points(scene_vertices: np.ndarray, rng: np.random.Generator, n: int = 400) -> np.ndarray:
    # Points of the face's front (the template faces -z... any spread of 3D points will do).
    return scene_vertices[rng.choice(len(scene_vertices), n, replace=False)]


def _expression(seed: int, focal_factor: float) -> tuple[TrackedExpression, dict[str, Camera]]:
    scene = make_scene(seed, n_cameras=6, focal_range=(FOCAL_PX, FOCAL_PX), azimuth_range=(-35.0, 35.0))
    rng = np.random.default_rng(seed)
    truth = scene.truth.cameras
    tracks = _tracks(truth, _subject_points(scene.truth.subject_vertices, rng), rng)
    centre = scene.truth.subject_vertices.mean(axis=0)
    start = CameraSet(cameras=_perturbed(truth, centre, rng, focal_factor), points=scene.truth.points)
    return TrackedExpression(start, scene.annotations, tracks), truth


@pytest.mark.parametrize("seed", [0, 1])
def test_cameras_come_back_to_the_truth(seed: int) -> None:
    expression, truth = _expression(seed, focal_factor=1.2)
    start = expression.cameras.cameras
    assert _worst_relative_rotation(start, truth) > 2.0  # the start is well off
    result = refine_with_tracks({"neutral": expression}, TrackBundleOptions(focal="shared"))
    found = result.cameras["neutral"].cameras
    assert _worst_relative_rotation(found, truth) < MAX_ROTATION_ERR_DEG
    for cam in found.values():
        assert abs(cam.f / FOCAL_PX - 1.0) < MAX_FOCAL_ERR
    before, after = result.track_rms_px["neutral"]
    assert after < 0.5 < before
    assert result.tracks["neutral"] > 200  # those far off with the start cameras are left out
    # Still in the template's frame: the marked points stay where the start had them.
    points = result.cameras["neutral"].points
    shift = [np.linalg.norm(points[v] - expression.cameras.points[v]) for v in points]
    assert np.median(shift) < 0.5  # cm


def test_per_camera_focal_lengths() -> None:
    expression, truth = _expression(2, focal_factor=1.1)
    result = refine_with_tracks({"neutral": expression}, TrackBundleOptions(focal="per-camera"))
    found = result.cameras["neutral"].cameras
    assert len({round(c.f, 3) for c in found.values()}) == len(found)  # each its own
    assert all(abs(c.f / FOCAL_PX - 1.0) < 3 * MAX_FOCAL_ERR for c in found.values())
    assert _worst_relative_rotation(found, truth) < 2 * MAX_ROTATION_ERR_DEG


def test_fixed_focal_lengths_stay() -> None:
    expression, truth = _expression(3, focal_factor=1.0)
    result = refine_with_tracks({"neutral": expression}, TrackBundleOptions(focal="fixed"))
    found = result.cameras["neutral"].cameras
    assert all(c.f == FOCAL_PX for c in found.values())
    assert _worst_relative_rotation(found, truth) < MAX_ROTATION_ERR_DEG


def test_a_rig_is_recovered_from_two_expressions() -> None:
    scene = make_scene(4, n_cameras=3, focal_range=(FOCAL_PX, FOCAL_PX), azimuth_range=(-30.0, 30.0))
    rng = np.random.default_rng(4)
    rig = scene.truth.cameras
    # The head turned 10 degrees and moved 2 cm between the expressions.
    turn, shift = rodrigues(np.radians([0.0, 10.0, 3.0])), np.array([1.0, -2.0, 0.5])
    moved = {n: c.replace(R=c.R @ turn, t=c.R @ shift + c.t) for n, c in rig.items()}
    expressions = {}
    for name, truth in (("neutral", rig), ("smile", moved)):
        tracks = _tracks(truth, _subject_points(scene.truth.subject_vertices, rng), rng)
        points = {
            v: np.linalg.solve(turn, p - shift) if name == "smile" else p
            for v, p in scene.truth.points.items()
        }
        ann = scene.annotations
        if name == "smile":
            ann = _marks_for(ann, moved, scene.truth.points)
        centre = scene.truth.subject_vertices.mean(axis=0)
        start = CameraSet(cameras=_perturbed(truth, centre, rng, 1.15), points=points)
        expressions[name] = TrackedExpression(start, ann, tracks)
    result = refine_with_tracks(expressions, TrackBundleOptions(focal="shared", rig=True))
    for name, truth in (("neutral", rig), ("smile", moved)):
        found = result.cameras[name].cameras
        assert _worst_relative_rotation(found, truth) < MAX_ROTATION_ERR_DEG
        assert all(abs(c.f / FOCAL_PX - 1.0) < MAX_FOCAL_ERR for c in found.values())
    # One rig: the cameras' poses relative to the first are the same in both expressions.
    a, b = result.cameras["neutral"].cameras, result.cameras["smile"].cameras
    ref = next(iter(a))
    for n in a:
        assert rotation_angle_deg(a[n].R @ a[ref].R.T, b[n].R @ b[ref].R.T) < 1e-6


def _marks_for(ann: Annotations, cameras: dict[str, Camera], points: dict[int, np.ndarray]) -> Annotations:
    """The annotations' pose marks where ``cameras`` see the true points (no noise)."""
    from dataclasses import replace

    new_points = []
    for p in ann.points:
        at = {v: cameras[v].project(points[p.vertex][None])[0] for v in p.at} if p.vertex in points else p.at
        new_points.append(replace(p, at=at))
    return replace(ann, points=tuple(new_points))


def test_too_few_tracks_keep_the_cameras() -> None:
    expression, _ = _expression(5, focal_factor=1.0)
    few = expression.tracks
    keep = few.obs_track < 10
    short = FeatureTracks(few.image_names, few.obs_image[keep], few.obs_track[keep], few.obs_xy[keep], {})
    result = refine_with_tracks(
        {"neutral": TrackedExpression(expression.cameras, expression.annotations, short)}
    )
    assert result.cameras["neutral"] is expression.cameras
    assert "too few" in result.notes[0]


def test_bad_input_is_refused() -> None:
    with pytest.raises(InputError, match="nothing to adjust"):
        refine_with_tracks({})
    with pytest.raises(InputError, match="focal"):
        TrackBundleOptions(focal="zoom")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="track_sigma_px"):
        TrackBundleOptions(track_sigma_px=0.0)


def test_long_lens_views_keep_their_cameras() -> None:
    # Three photographs of the front of the face through a telephoto lens (20000 px at 1024 px:
    # nearly affine cameras): their tracks fix the relative poses only given a focal length.
    scene = make_scene(6, n_cameras=3, focal_range=(20000.0, 20000.0), azimuth_range=(-20.0, 20.0))
    rng = np.random.default_rng(6)
    truth = scene.truth.cameras
    vertices = scene.truth.subject_vertices
    centre = vertices.mean(axis=0)
    towards = np.mean([c.centre for c in truth.values()], axis=0) - centre
    front = vertices[(vertices - centre) @ towards > 0]
    tracks = _tracks(truth, _subject_points(front, rng), rng)
    start = CameraSet(cameras=_perturbed(truth, centre, rng, 1.2), points=scene.truth.points)
    result = refine_with_tracks({"neutral": TrackedExpression(start, scene.annotations, tracks)})
    assert result.cameras["neutral"] is start
    assert result.focal_std["all"] > 0.05
    assert "do not determine the focal length" in result.notes[0]


def test_two_views_keep_their_cameras() -> None:
    expression, _ = _expression(7, focal_factor=1.1)
    two = dict(list(expression.cameras.cameras.items())[:2])
    start = CameraSet(cameras=two, points=expression.cameras.points)
    result = refine_with_tracks(
        {"neutral": TrackedExpression(start, expression.annotations, expression.tracks)}
    )
    assert result.cameras["neutral"] is start
    assert "2 photograph(s)" in result.notes[0]


def test_a_rig_without_any_track_keeps_its_cameras() -> None:
    expression, _ = _expression(8, focal_factor=1.0)
    none = TrackedExpression(
        expression.cameras, expression.annotations, FeatureTracks.none(expression.tracks.image_names)
    )
    result = refine_with_tracks({"neutral": none, "smile": none}, TrackBundleOptions(rig=True))
    assert result.cameras["neutral"] is expression.cameras
    assert "no feature tracks" in result.notes[0]
