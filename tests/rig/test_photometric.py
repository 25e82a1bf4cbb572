"""The photometric refinement: surface samples that look in each frame as they looked in the
calibration frame bring back the weights the landmarks under-report."""

from __future__ import annotations

import numpy as np
import pytest

from facesynth.camera import Camera
from facesynth.errors import InputError
from facesynth.expression import synthetic_subject
from facesynth.landmarks import detect_landmarks
from facesynth.render import TexturedMesh, render_textured
from facesynth.rig import PersonalRig, build_rig
from facesynth.rig._photo_kernel import photo_rows
from facesynth.rig.photometric import (
    PhotometricOptions,
    SurfaceSamples,
    facing_cosines,
    grey_pyramid,
    sample_image,
)
from facesynth.rig.track import RigTracker, TrackOptions
from facesynth.rotation import rodrigues, rotation_angle_deg, skew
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
    # A window holds the whole image's values away from its inner edges (4 blurs), and at an
    # edge it shares with the image.
    noise = np.random.default_rng(0).random((60, 80, 3))
    (whole,) = grey_pyramid(noise, (2.0,))
    (part,) = grey_pyramid(noise, (2.0,), window=(0, 10, 50, 60))
    for a, b in zip(part, whole, strict=True):
        assert a.shape == (50, 50)
        np.testing.assert_allclose(a[9:, :41], b[19:, :41], atol=1e-12)
    with pytest.raises(InputError, match="window"):
        grey_pyramid(noise, (2.0,), window=(0, 0, 81, 10))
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


def _sloped_image(H: int, W: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """An affine grey image and its gradients: bilinear sampling reproduces it exactly, so a
    finite difference of the sampled grey level is the chain rule's own value."""
    y, x = np.mgrid[0:H, 0:W].astype(np.float64)
    grey = 0.2 + 0.002 * x - 0.0013 * y
    return grey, np.full((H, W), 0.002), np.full((H, W), -0.0013)


def _wavy_image(H: int, W: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A smooth grey image whose gradient varies, and its exact gradients."""
    y, x = np.mgrid[0:H, 0:W].astype(np.float64)
    grey = 0.5 + 0.25 * np.sin(x / 9.0) * np.cos(y / 13.0)
    gx = 0.25 / 9.0 * np.cos(x / 9.0) * np.cos(y / 13.0)
    gy = -0.25 / 13.0 * np.sin(x / 9.0) * np.sin(y / 13.0)
    return grey, gx, gy


Images = tuple[np.ndarray, np.ndarray, np.ndarray]
Rows = tuple[np.ndarray, np.ndarray, np.ndarray]


def _numpy_rows(surf: SurfaceSamples, cam: Camera, R: np.ndarray, t: np.ndarray, w: np.ndarray,
                images: Images, ref: np.ndarray, seen: np.ndarray, min_facing: float) -> Rows:  # fmt: skip
    """The photometric rows written plainly in NumPy (the compiled kernel's reference)."""
    X = surf.points + np.tensordot(w, surf.deltas, axes=1)
    keep = seen & (facing_cosines(surf, cam, R, t, X) > min_facing)
    Xw = X[keep] @ R.T + t
    c = Xw @ cam.R.T + cam.t
    z = c[:, 2]
    px = np.stack([cam.f * c[:, 0] / z + cam.cx, cam.f * c[:, 1] / z + cam.cy], axis=1)
    D = np.zeros((len(c), 2, 3))
    D[:, 0, 0] = D[:, 1, 1] = cam.f / z
    D[:, 0, 2] = -cam.f * c[:, 0] / z**2
    D[:, 1, 2] = -cam.f * c[:, 1] / z**2
    grey, gx, gy = images
    g = np.stack([sample_image(gx, px), sample_image(gy, px)], axis=1)
    gD = np.einsum("ni,nij->nj", g, D @ cam.R)
    RB = (surf.deltas[:, keep] @ R.T).transpose(1, 2, 0)
    J = np.hstack([
        np.einsum("nj,njk->nk", gD, -skew(Xw - t)), gD, np.einsum("nj,njs->ns", gD, RB),
    ])  # fmt: skip
    return J, ref[keep] - sample_image(grey, px), np.flatnonzero(keep)


def _kernel_rows(surf: SurfaceSamples, cam: Camera, R: np.ndarray, t: np.ndarray, w: np.ndarray,
                 images: Images, ref: np.ndarray, seen: np.ndarray, min_facing: float) -> Rows:  # fmt: skip
    N, S = len(surf.points), len(w)
    J, r, which = np.empty((N, 6 + S)), np.empty(N), np.empty(N, dtype=np.int64)
    n = photo_rows(
        surf.points, np.ascontiguousarray(surf.deltas.transpose(1, 2, 0)), surf.normals, w, R, t,
        cam.R, cam.t, cam.f, cam.cx, cam.cy, *images, ref, seen, min_facing, J, r, which,
    )  # fmt: skip
    return J[:n], r[:n], which[:n]


def test_the_compiled_rows_are_the_residuals_derivatives(
    template: Template, transferred: PersonalRig
) -> None:
    surf = SurfaceSamples.draw(transferred, template.triangles, template.region("narrow_face"), 400, seed=2)
    cam = lps_camera(15.0, -5.0, 320)
    R = rodrigues([0.1, -0.2, 0.05])  # the head about the scan camera's world frame
    t = np.array([0.5, -0.3, 2.0])
    rng = np.random.default_rng(4)
    S = len(transferred.names)
    w = np.where(rng.random(S) < 0.3, rng.random(S), 0.0)
    ref = rng.random(len(surf.points))
    seen = rng.random(len(surf.points)) < 0.9
    wavy = _wavy_image(cam.height, cam.width)
    J, r, which = _kernel_rows(surf, cam, R, t, w, wavy, ref, seen, 0.3)
    assert 100 < len(r) < len(surf.points)
    J_np, r_np, which_np = _numpy_rows(surf, cam, R, t, w, wavy, ref, seen, 0.3)
    np.testing.assert_array_equal(which, which_np)
    np.testing.assert_allclose(r, r_np, atol=1e-12)
    np.testing.assert_allclose(J, J_np, rtol=1e-9, atol=1e-12)
    images = _sloped_image(cam.height, cam.width)
    J, r, which = _kernel_rows(surf, cam, R, t, w, images, ref, seen, 0.3)
    # Central differences of the grey level (ref - r) over each unknown, on the same samples.
    step = 1e-6
    for k in (0, 1, 2, 3, 4, 5, 6 + transferred.names.index("jawOpen"), 6 + int(np.argmax(w))):
        x = np.zeros(6 + S)
        x[k] = step
        looks = []
        for sign in (1.0, -1.0):
            d = sign * x
            Rk, tk, wk = rodrigues(d[:3]) @ R, t + d[3:6], w + d[6:]
            everyone = np.ones(len(surf.points), dtype=bool)
            _, rk, wh = _kernel_rows(surf, cam, Rk, tk, wk, images, ref, everyone, -1.0)
            looks.append((ref[wh] - rk)[which])
        fd = (looks[0] - looks[1]) / (2 * step)
        np.testing.assert_allclose(J[:, k], fd, rtol=1e-5, atol=1e-6 * np.abs(fd).max())
