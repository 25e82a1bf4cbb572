"""Rendering blends: exactness, and pictures a person can judge (artifacts/blend_*.png)."""

from pathlib import Path

import numpy as np
import pytest

from facesynth.camera import Camera
from facesynth.expression import Brush, PaintCanvas, regional_weights, render_blend, synthetic_subject
from facesynth.images import save_image
from facesynth.render import TexturedMesh, render_textured
from facesynth.rotation import view_direction, view_rotation

ARTIFACTS = Path(__file__).resolve().parents[2] / "artifacts"


@pytest.fixture(scope="module")
def textured_subject():
    return synthetic_subject(1, textures=True, texture_size=256)


def camera(az: float = 15.0, el: float = 5.0, size: int = 256) -> Camera:
    R = view_rotation(az, el)
    centre = np.array([0.0, 2.0, 4.0]) + 55.0 * view_direction(az, el)
    return Camera.centred(R, -R @ centre, 1500.0 * size / 512, size, size)


def test_one_expression_at_weight_one_renders_that_expression(textured_subject, template) -> None:
    s = textured_subject
    mesh = TexturedMesh.from_template(template)
    cam = camera()
    for name in ("happy", "surprised"):
        col = np.array([1.0 if n == name else 0.0 for n in s.names])
        got = render_blend(cam, s, col, mesh)
        expr = s.expressions[name]
        single = TexturedMesh.from_template(template, expr.vertices)
        expect, _ = render_textured(cam, single, dict(expr.textures))
        np.testing.assert_allclose(got, np.clip(expect, 0, 1), atol=1e-9)


def test_pictures_of_blends(textured_subject, template) -> None:
    s = textured_subject
    mesh = TexturedMesh.from_template(template)
    cam = camera(size=384)

    def column(weights: dict[str, float]) -> np.ndarray:
        return np.array([weights.get(n, 0.0) for n in s.names]) + np.array(
            [1.0 - sum(weights.values()) if n == "neutral" else 0.0 for n in s.names]
        )

    worried = render_blend(cam, s, column({"surprised": 0.5, "sad": 0.5}), mesh)
    fake = render_blend(
        cam,
        s,
        regional_weights(
            s, template, {"lower_face_left": {"happy": 1.0}, "lower_face_right": {"happy": 1.0}}
        ),
        mesh,
    )
    canvas = PaintCanvas.start(s)
    canvas.stroke(
        Brush(tuple(canvas.positions[template.landmarks68[54]]), 3.0, "happy", 1.0)
    )  # left mouth corner
    canvas.stroke(
        Brush(tuple(canvas.positions[template.landmarks68[24]]), 3.0, "surprised", 1.0)
    )  # left brow
    painted = render_blend(
        cam, s, canvas.weights, mesh, gaze_deg=(15.0, 5.0), rigid_groups=dict(template.rigid_groups)
    )
    neutral = render_blend(cam, s, column({}), mesh)
    ARTIFACTS.mkdir(exist_ok=True)
    for name, img in (("worried", worried), ("fake_smile", fake), ("painted", painted), ("neutral", neutral)):
        save_image(ARTIFACTS / f"blend_{name}.png", img)
        assert img.std() > 0.1  # a face on a black background, not a blank canvas
    # The fake smile differs from neutral only below the eyes; the worried face everywhere.
    diff_fake = np.abs(fake - neutral).sum(axis=2)
    assert diff_fake[: 384 // 3].max() < 0.05
    assert diff_fake[2 * 384 // 3 :].max() > 0.2
    assert np.abs(painted - neutral).max() > 0.2


def test_the_papers_morph_and_the_per_fragment_blend_agree(textured_subject, template) -> None:
    """§4: render the blended geometry with each expression's texture and blend the images, or
    blend the textures per fragment: for a global blend the two are the same image."""
    from facesynth.expression import Expression, Subject

    s = textured_subject
    tinted = {
        k: np.clip(v * np.array([1.0, 0.8, 0.7], dtype=np.float32), 0, 1)
        for k, v in s.expressions["sad"].textures.items()
    }
    exprs = dict(s.expressions)
    exprs["sad"] = Expression("sad", s.expressions["sad"].vertices, tinted)
    subject = Subject("two-skins", exprs)
    mesh = TexturedMesh.from_template(template)
    cam = camera()
    t = 0.3
    col = np.array([{"happy": 1 - t, "sad": t}.get(n, 0.0) for n in subject.names])
    ours = render_blend(cam, subject, col, mesh)
    from facesynth.expression import blend_vertices

    geometry = TexturedMesh.from_template(template, blend_vertices(subject, col))
    a, _ = render_textured(cam, geometry, dict(subject.expressions["happy"].textures))
    b, _ = render_textured(cam, geometry, dict(subject.expressions["sad"].textures))
    np.testing.assert_allclose(ours, np.clip((1 - t) * a + t * b, 0, 1), atol=1e-9)
    # Extrapolation (t = 1.6) keeps colours in gamut.
    far = np.array([{"happy": -0.6, "sad": 1.6}.get(n, 0.0) for n in subject.names])
    out = render_blend(cam, subject, far, mesh)
    assert out.min() >= 0.0
    assert out.max() <= 1.0
