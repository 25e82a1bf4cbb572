"""Subjects on disk: ``facesynth/subject@1``; :func:`save_subject` is its only writer.

``DIR/subject.json`` names the neutral and, per expression, its mesh (OBJ in the template's
topology), its textures (PNG per material, named as :func:`facesynth.meshio.texture_file_names`
with the stem ``EXPR_texture``; expressions sharing a texture share the file) and, for an
expression built from photographs, its cameras (``facesynth/cameras@1``)::

    {"format": "facesynth/subject@1", "name": "subject1", "neutral": "neutral",
     "expressions": {"smile": {"mesh": "smile.obj",
                               "textures": {"M_Face": "smile_texture.png",
                                            "M_Teeth": "smile_texture_M_Teeth.png"},
                               "cameras": "smile_cameras.json"}}}
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from facesynth.camera_file import load_cameras, save_cameras
from facesynth.errors import FormatError
from facesynth.expression.model import Expression, Subject
from facesynth.fileio import atomic_write_bytes, atomic_write_json, read_versioned_json
from facesynth.images import load_image, save_image
from facesynth.meshio import read_obj_vertices, texture_file_names, write_obj
from facesynth.template import Template

__all__ = [
    "SUBJECT_FILE",
    "SUBJECT_FORMAT",
    "has_subject",
    "load_subject",
    "save_subject",
    "subject_texture_files",
]

SUBJECT_FORMAT = "facesynth/subject@1"
SUBJECT_FILE = "subject.json"


def has_subject(folder: str | os.PathLike[str]) -> bool:
    """Whether ``folder`` holds a subject (its ``subject.json``)."""
    return (Path(folder) / SUBJECT_FILE).is_file()


def save_subject(
    folder: str | os.PathLike[str],
    subject: Subject,
    template: Template,
    *,
    texture_sources: Mapping[str, Mapping[str, str | os.PathLike[str]]] | None = None,
) -> Path:
    """Write the subject's meshes, textures, cameras and ``subject.json`` into ``folder``.

    Args:
        texture_sources: expression -> material -> a PNG file that already holds that texture
            (e.g. the build's): copied byte for byte instead of encoded again.

    Returns the path of ``subject.json``, written last, so a reader never sees a subject whose
    files are not all there.
    """
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    sources = texture_sources or {}
    written: dict[int, str] = {}
    entries: dict[str, Any] = {}
    for name, expr in subject.expressions.items():
        write_obj(out / f"{name}.obj", template, expr.vertices, comment=f"{subject.name}: {name}")
        names = texture_file_names(f"{name}_texture", list(expr.textures))
        files = {}
        for material, image in expr.textures.items():
            key = id(image)
            if key not in written:
                file = names[material]
                source = sources.get(name, {}).get(material)
                if source is not None:
                    atomic_write_bytes(out / file, Path(source).read_bytes())
                else:
                    save_image(out / file, image)
                written[key] = file
            files[material] = written[key]
        entries[name] = {"mesh": f"{name}.obj", "textures": files}
        if expr.cameras is not None:
            save_cameras(out / f"{name}_cameras.json", expr.cameras)
            entries[name]["cameras"] = f"{name}_cameras.json"
    doc = {"format": SUBJECT_FORMAT, "name": subject.name, "neutral": subject.neutral, "expressions": entries}
    path = out / SUBJECT_FILE
    atomic_write_json(path, doc)
    return path


def subject_texture_files(folder: str | os.PathLike[str]) -> dict[str, dict[str, str]]:
    """expression -> material -> texture file name (relative to the subject's folder), as
    ``subject.json`` lists them, without loading any image."""
    path = Path(folder) / SUBJECT_FILE
    doc = read_versioned_json(path, SUBJECT_FORMAT)
    try:
        return {
            name: {str(m): str(f) for m, f in (entry.get("textures") or {}).items()}
            for name, entry in doc["expressions"].items()
        }
    except (KeyError, AttributeError) as exc:
        raise FormatError(f"{path}: malformed 'expressions' ({exc})") from None


def load_subject(folder: str | os.PathLike[str]) -> Subject:
    """Read a subject written by :func:`save_subject` (textures shared by file stay shared)."""
    root = Path(folder)
    path = root / SUBJECT_FILE if root.is_dir() else root
    doc = read_versioned_json(path, SUBJECT_FORMAT)
    base = path.parent
    cache: dict[str, NDArray[np.float32]] = {}
    expressions = {}
    try:
        for name, entry in doc["expressions"].items():
            vertices = read_obj_vertices(base / entry["mesh"])
            textures = {}
            for material, file in (entry.get("textures") or {}).items():
                if file not in cache:
                    cache[file] = load_image(base / file)
                textures[material] = cache[file]
            cameras = load_cameras(base / entry["cameras"]) if entry.get("cameras") else None
            expressions[name] = Expression(name, vertices, textures, cameras=cameras)
        return Subject(str(doc.get("name", base.name)), expressions, str(doc["neutral"]))
    except KeyError as exc:
        raise FormatError(f"{path}: missing field {exc.args[0]!r}") from None
