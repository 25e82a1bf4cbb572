"""Small projects the tests start from (shared by tests/project and tests/studio)."""

from __future__ import annotations

from pathlib import Path

from facesynth.expression import synthetic_subject
from facesynth.expression.io import save_subject
from facesynth.paths import data_root
from facesynth.project import add_photos, init_project
from facesynth.template import Template

UTWENTE = data_root() / "data" / "utwente-3cam" / "subject1"


def photo_project(root: Path, subject: str = "s1") -> Path:
    """A project at ``root`` whose ``neutral`` has UTwente's left and middle photographs."""
    init_project(root, subject=subject)
    add_photos(root, "neutral", [UTWENTE / "neutral" / "left.jpg", UTWENTE / "neutral" / "middle.jpg"])
    return root


def with_synthetic_subject(root: Path, template: Template, expressions: int) -> Path:
    """``root``'s ``subject/``: a synthetic subject of ``expressions`` + 1 expressions (32-px
    textures), as a built project has."""
    subject = synthetic_subject(expressions, template=template, textures=True, texture_size=32)
    save_subject(root / "subject", subject, template)
    return root
