"""The photometric refinement: surface samples that look in each frame as they looked in the
calibration frame bring back the weights the landmarks under-report."""

from __future__ import annotations

import numpy as np
import pytest

from facesynth.errors import InputError
from facesynth.expression import synthetic_subject
from facesynth.landmarks import detect_landmarks
from facesynth.render import TexturedMesh, render_textured
from facesynth.rig import PersonalRig, build_rig
from facesynth.rig.photometric import PhotometricOptions, SurfaceSamples, grey_pyramid, sample_image
from facesynth.rig.track import RigTracker, TrackOptions
from facesynth.rotation import rotation_angle_deg
from facesynth.synth.scan import lps_camera
from facesynth.template import Template

# Two shapes moving, the head turning 12 degrees, 320 px renders in the procedural skin.
MOVING = ("jawOpen", "mouthSmile_L")
# Measured: the marks alone 0.28 off (the detector under-reports), refined 0.05 (head 1.5 deg worst).
REFINED_TOL = 0.12


def test_samples_lie_on_the_face_and_move_with_the_shapes(
    template: Template, transferred: PersonalRig
) -> None:
    surf = SurfaceSamples.draw(transferred, template.triangles, template.region("narrow_face"), 500, seed=1)
    assert surf.points.shape == (500, 3)
    assert surf.deltas.shape == (len(transferred.names), 500, 3)
    np.testing.assert_allclose(np.linalg.norm(surf.normals, axis=1), 1.0, atol=1e-9)
    # Inside the face's bounding box, and the jaw moves the samples below the mouth.
    face = transferred.neutral[template.region("narrow_face")]
    assert np.all(surf.points >= face.min(axis=0) - 1e-9)
    assert np.all(surf.points <= face.max(axis=0) + 1e-9)
    jaw = np.linalg.norm(surf.deltas[transferred.names.index("jawOpen")], axis=1)
    assert jaw.max() > 0.5  # cm
    with pytest.raises(InputError, match="region"):
        SurfaceSamples.draw(transferred, template.triangles, [0, 1], 10)


def test_the_grey_pyramid_and_sampling() -> None:
    image = np.zeros((40, 60, 3), dtype=np.uint8)
    image[:, 30:] = 255
    ((grey, gx, gy),) = grey_pyramid(image, (1.0,))
    assert grey.shape == (40, 60)
    assert grey[20, 5] == pytest.approx(0.0)
    assert grey[20, 55] == pytest.approx(1.0)
    assert gx[20, 29] > 0.1
    assert abs(gy[20, 29]) < 1e-9
    assert sample_image(grey, np.array([[29.5, 20.0]]))[0] == pytest.approx(0.5, abs=0.05)
    with pytest.raises(InputError, match="image"):
        grey_pyramid(np.zeros(5), (1.0,))
    with pytest.raises(InputError, match="blurs_px"):
        PhotometricOptions(blurs_px=())
    with pytest.raises(InputError, match="samples"):
        PhotometricOptions(samples=3)


@pytest.mark.slow
def test_the_refinement_brings_back_what_the_marks_under_report(template: Template) -> None:
    subject = synthetic_subject(2, template=template, textures=True, texture_size=256)
    skin = dict(subject.expressions["neutral"].textures)
    rig = build_rig(template, subject, correct=False).rig
    ids = np.asarray(template.landmarks68, dtype=np.int64)
    cam0 = lps_camera(0.0, 0.0, 320).replace(R=np.eye(3), t=np.zeros(3))
    surface = SurfaceSamples.draw(rig, template.triangles, template.region("narrow_face"), 3000)
    plain = RigTracker(rig, ids, cam0)
    refined = RigTracker(
        rig, ids, cam0, TrackOptions(photometric=PhotometricOptions(samples=3000)), surface=surface
    )
    errors: dict[str, list[float]] = {"plain": [], "refined": []}
    angles = []
    for k, s in enumerate(np.linspace(0.0, 1.0, 10)):
        w = (
            {}
            if k == 0
            else {n: float(0.5 - 0.5 * np.cos(2 * np.pi * s * (1 + i))) for i, n in enumerate(MOVING)}
        )
        cam = lps_camera(12.0 * np.sin(2 * np.pi * s), 0.0, 320)
        image, cover = render_textured(cam, TexturedMesh.from_template(template, rig.vertices(w)), skin)
        image = np.where(cover[..., None] > 0.5, image, 0.6)
        marks = detect_landmarks(image, model="mediapipe").points
        if k == 0:
            plain.calibrate(marks)
            refined.calibrate(marks, [image])
            R0, fit0 = cam.R, refined.fit(marks, [image]).R
            continue
        for name, tracker, images in (("plain", plain, None), ("refined", refined, [image])):
            fit = tracker.fit(marks, images)
            got = dict(zip(rig.names, fit.weights, strict=True))
            errors[name].append(float(np.mean([abs(got[n] - w[n]) for n in MOVING])))
            if name == "refined":
                angles.append(rotation_angle_deg(fit.R @ fit0.T, cam.R @ R0.T))
    plain_err, refined_err = np.mean(errors["plain"]), np.mean(errors["refined"])
    print(f"marks alone {plain_err:.3f}, refined {refined_err:.3f}, head {max(angles):.2f} deg worst")
    assert refined_err < REFINED_TOL
    assert refined_err < 0.7 * plain_err
    assert np.mean(angles) < 2.0


def test_the_refinement_needs_its_samples_and_the_calibration_frame(
    template: Template, transferred: PersonalRig
) -> None:
    cam = lps_camera(0.0, 0.0, 320).replace(R=np.eye(3), t=np.zeros(3))
    ids = np.asarray(template.landmarks68, dtype=np.int64)
    options = TrackOptions(photometric=PhotometricOptions(samples=200))
    with pytest.raises(InputError, match="surface"):
        RigTracker(transferred, ids, cam, options)
    surf = SurfaceSamples.draw(transferred, template.triangles, template.region("narrow_face"), 200)
    tracker = RigTracker(transferred, ids, cam, options, surface=surf)
    marks = cam.project(transferred.neutral[ids] @ np.diag([1.0, -1.0, -1.0]).T + np.array([0.0, 0.0, 60.0]))
    with pytest.raises(InputError, match="images"):
        tracker.calibrate(marks)
    with pytest.raises(InputError, match="images"):
        tracker.calibrate(marks, [np.zeros((320, 320, 3)), np.zeros((320, 320, 3))])  # two for one view
    with pytest.raises(InputError, match="images"):
        tracker.calibrate(marks, [np.zeros((100, 100, 3))])  # not the camera's size
    with pytest.raises(InputError, match="photometric"):
        TrackOptions(photometric=True)  # type: ignore[arg-type]
    other = PersonalRig(transferred.names[:3], transferred.neutral, transferred.deltas[:3])
    with pytest.raises(InputError, match="surface"):
        RigTracker(other, ids, cam, options, surface=surf)
    with pytest.raises(InputError, match="weight"):
        PhotometricOptions(weight="much")  # type: ignore[arg-type]
    # No sample seen (an image given only now, none at the calibration): the marks' solve stands.
    plain = RigTracker(transferred, ids, cam)
    plain.calibrate(marks)
    blind = RigTracker(transferred, ids, cam, options, surface=surf)
    blind.calibrate(marks, [None])
    image = np.zeros((320, 320, 3))
    np.testing.assert_allclose(blind.fit(marks, [image]).weights, plain.fit(marks).weights, atol=1e-12)
