"""Photographs registered to each other on the surface before blending (Zhou & Koltun 2014)."""

from __future__ import annotations

import numpy as np
import pytest

from facesynth.errors import InputError
from facesynth.images import Photo
from facesynth.render import rasterize, render_textured
from facesynth.rotation import rodrigues, rotation_angle_deg
from facesynth.synth.scan import lps_scene
from facesynth.texture import extract_atlas
from facesynth.texture.metrics import gradient_energy, psnr
from facesynth.texture.registration import register_photos

pytestmark = pytest.mark.slow

# Cameras turned by this much: several pixels at the face, as recovered cameras err.
MISREGISTRATION_DEG = 0.6
# Registered, a held-out view re-renders sharper (inner-face gradient energy over the image's:
# 0.850 misregistered, 0.868 with the true cameras, 0.865 registered): registration recovers at
# least this share of what misregistration lost ...
MIN_SHARPNESS_RECOVERED = 0.7
# ... and no less faithfully (dB): the photographs register to each other, so the texture as a
# whole may sit a fraction of a pixel off the truth, which the held-out camera does not share.
PSNR_SLACK_DB = 0.3
# ... and the cameras' directions relative to one another come this much nearer the truth.
MAX_RELATIVE_ERROR_SHARE = 0.6


@pytest.fixture(scope="module")
def scene():  # type: ignore[no-untyped-def]
    return lps_scene(((-30.0, 5.0), (-10.0, -4.0), (10.0, 6.0), (30.0, -3.0), (0.0, 2.0)), size=512)


def _relative_errors(photos: list[Photo], truth: list[Photo]) -> list[float]:
    """Error of each camera's rotation relative to the first, against the truth's (degrees)."""
    out = []
    for p, t in zip(photos[1:], truth[1:], strict=True):
        rel = p.camera.R @ photos[0].camera.R.T
        rel_true = t.camera.R @ truth[0].camera.R.T
        out.append(float(rotation_angle_deg(rel, rel_true)))
    return out


def test_misregistered_cameras_are_pulled_into_register(scene) -> None:  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(3)
    truth = scene.photos[:4]
    off = []
    for photo in truth:
        axis = rng.normal(size=3)
        turn = rodrigues(np.radians(MISREGISTRATION_DEG) * axis / np.linalg.norm(axis))
        off.append(Photo(photo.name, photo.camera.replace(R=turn @ photo.camera.R), photo.image))
    reg = register_photos(scene.mesh, off)
    assert [p.name for p in reg.photos] == [p.name for p in off]
    assert reg.rms_after < reg.rms_before
    assert not reg.kept
    assert all(0.0 < s < 12.0 for s in reg.shift_px.values())
    before, after = _relative_errors(off, truth), _relative_errors(reg.photos, truth)
    assert np.mean(after) <= MAX_RELATIVE_ERROR_SHARE * np.mean(before), (before, after)
    held = scene.photos[4]
    frag = rasterize(held.camera, scene.mesh.vertices, scene.mesh.triangles)
    pts = frag.interpolate(scene.mesh.vertices, scene.mesh.triangles)
    face = frag.mask & (pts[..., 2] > -2.0) & (pts[..., 1] > -12.0) & (pts[..., 1] < 8.0)
    db, sharp = {}, {}
    for label, photos in (("off", off), ("registered", reg.photos), ("true", truth)):
        atlas = extract_atlas(scene.mesh, photos, size=1024, blend="paper")
        render, _ = render_textured(held.camera, scene.mesh, atlas.texture)
        db[label] = psnr(render, held.image, face)
        sharp[label] = gradient_energy(render, face) / gradient_energy(held.image, face)
    recovered = (sharp["registered"] - sharp["off"]) / (sharp["true"] - sharp["off"])
    assert recovered >= MIN_SHARPNESS_RECOVERED, sharp
    assert db["registered"] >= db["off"] - PSNR_SLACK_DB, db


def test_one_photograph_has_nothing_to_agree_with(scene) -> None:  # type: ignore[no-untyped-def]
    reg = register_photos(scene.mesh, scene.photos[:1])
    assert reg.photos[0] is scene.photos[0]
    assert reg.shift_px == {scene.photos[0].name: 0.0}


@pytest.mark.parametrize("blur", [(), (0.0,), (-1.0, 1.0), (float("nan"),)])
def test_bad_blurs_are_refused(scene, blur: tuple[float, ...]) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(InputError, match="blur_px"):
        register_photos(scene.mesh, scene.photos[:2], blur_px=blur)


# The analytic Jacobian matches central differences of the residuals to this share of its norm
# (the residuals sample the image bilinearly, the Jacobian its central-difference gradient).
JACOBIAN_TOLERANCE = 0.05


def test_the_motions_jacobian_is_the_residuals_derivative(scene) -> None:  # type: ignore[no-untyped-def]
    from facesynth.texture.registration import _blurred, _Motion, _sample, _sample_points, image_gradient

    photo = scene.photos[0]
    image = _blurred(photo.image, 4.0)  # smooth enough that bilinear lookups differentiate cleanly
    points, _ = _sample_points(scene.mesh, 3000)
    frag = rasterize(photo.camera, scene.mesh.vertices, scene.mesh.triangles)
    px = photo.camera.project(points)
    inside = (
        np.all(np.isfinite(px), axis=1)
        & (px[:, 0] > 2)
        & (px[:, 0] < 509)
        & (px[:, 1] > 2)
        & (px[:, 1] < 509)
    )
    pts = points[inside][frag.mask[px[inside, 1].astype(int), px[inside, 0].astype(int)]]
    motion = _Motion(photo)
    target = _sample(image, photo.camera.project(pts))
    weight = np.linspace(0.5, 1.0, len(pts))[:, None]
    g, o = np.array([1.1, 0.9, 1.0]), np.zeros(3)
    gx, gy = image_gradient(image)

    def rows(x: np.ndarray) -> np.ndarray:
        return ((_sample(image, motion.pixels(pts, x)) * g + o - target) * weight).ravel()

    depth = float(np.median(photo.camera.depth(pts)))
    centre = np.array([photo.camera.cx, photo.camera.cy])
    r = float(np.median(np.linalg.norm(photo.camera.project(pts) - centre, axis=1)))
    for x in (np.zeros(6), np.array([4e-4, -3e-4, 2e-4, 0.01, -0.02, 0.05])):
        J = motion._jacobian(pts, x, gx, gy, g[None, :] * weight)
        # Steps that move the points by about half a pixel (a turn about the optical axis and a
        # shift along it move them in proportion to their distance from the image's centre).
        f = photo.camera.f
        step = np.array([0.5 / f, 0.5 / f, 0.5 / r, 0.5 * depth / f, 0.5 * depth / f, 0.5 * depth / r])
        numeric = np.stack(
            [
                (rows(x + step[i] * e) - rows(x - step[i] * e)) / (2 * step[i])
                for i, e in enumerate(np.eye(6))
            ],
            axis=1,
        )
        for i in range(6):
            err = np.linalg.norm(J[:, i] - numeric[:, i]) / np.linalg.norm(numeric[:, i])
            assert err < JACOBIAN_TOLERANCE, (x, i, err)
