"""``facesynth/subject@1`` on disk: save_subject is its only writer, load_subject reads it back."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from facesynth.camera import Camera
from facesynth.camera_file import CameraSet
from facesynth.expression import Expression, Subject
from facesynth.expression.io import has_subject, load_subject, save_subject
from facesynth.images import save_image
from facesynth.template import Template


def _subject(template: Template) -> Subject:
    rng = np.random.default_rng(0)
    skin = rng.random((16, 16, 3)).astype(np.float32)
    teeth = rng.random((8, 8, 3)).astype(np.float32)
    cams = CameraSet(cameras={"front": Camera.centred(np.eye(3), np.array([0.0, 0, 60]), 1500.0, 64, 64)})
    moved = template.vertices + 0.25
    return Subject(
        "someone",
        {
            "neutral": Expression("neutral", template.vertices, {"M_Face": skin, "M_Teeth": teeth}),
            # shares the neutral's teeth: one file
            "smile": Expression(
                "smile", moved, {"M_Face": skin[::-1].copy(), "M_Teeth": teeth}, cameras=cams
            ),
        },
        "neutral",
    )


def test_round_trip_keeps_meshes_textures_cameras_and_shared_files(
    template: Template, tmp_path: Path
) -> None:
    subject = _subject(template)
    path = save_subject(tmp_path / "s", subject, template)
    assert has_subject(tmp_path / "s")
    assert path.name == "subject.json"
    doc = json.loads(path.read_text())
    # One naming scheme with the build's textures (facesynth.meshio.texture_file_names).
    assert doc["expressions"]["neutral"]["textures"] == {
        "M_Face": "neutral_texture.png",
        "M_Teeth": "neutral_texture_M_Teeth.png",
    }
    assert doc["expressions"]["smile"]["textures"]["M_Teeth"] == "neutral_texture_M_Teeth.png"
    assert "cameras" not in doc["expressions"]["neutral"]
    back = load_subject(tmp_path / "s")
    assert back.names == subject.names
    assert back.neutral == "neutral"
    for name, expr in subject.expressions.items():
        np.testing.assert_allclose(back.expressions[name].vertices, expr.vertices, atol=1e-6)
        for material, image in expr.textures.items():
            np.testing.assert_allclose(back.expressions[name].textures[material], image, atol=1 / 255)
    assert back.expressions["smile"].textures["M_Teeth"] is back.expressions["neutral"].textures["M_Teeth"]
    smile_cams = back.expressions["smile"].cameras
    assert smile_cams is not None
    np.testing.assert_allclose(smile_cams.cameras["front"].t, [0, 0, 60])
    assert back.expressions["neutral"].cameras is None


def test_texture_sources_are_copied_byte_for_byte(template: Template, tmp_path: Path) -> None:
    subject = _subject(template)
    source = tmp_path / "built_skin.png"
    save_image(source, subject.expressions["smile"].textures["M_Face"])
    save_subject(tmp_path / "s", subject, template, texture_sources={"smile": {"M_Face": source}})
    assert (tmp_path / "s" / "smile_texture.png").read_bytes() == source.read_bytes()
