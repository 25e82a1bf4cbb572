"""Subjects on disk: ``facesynth/subject@1``.

``DIR/subject.json`` names the neutral and, per expression, its mesh (OBJ in the template's
topology) and textures (PNG per material; expressions sharing a texture share the file)::

    {"format": "facesynth/subject@1", "name": "synthetic-0", "neutral": "neutral",
     "expressions": {"happy": {"mesh": "happy.obj", "textures": {"M_Face": "skin_M_Face.png"}}}}
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from facesynth.errors import FormatError
from facesynth.expression.model import Expression, Subject
from facesynth.fileio import atomic_write_json, read_versioned_json
from facesynth.images import load_image, save_image
from facesynth.template import Template
from facesynth.template.obj import read_obj_vertices

__all__ = ["SUBJECT_FORMAT", "load_subject", "save_subject"]

SUBJECT_FORMAT = "facesynth/subject@1"


def save_subject(folder: str | os.PathLike[str], subject: Subject, template: Template) -> Path:
    """Write the subject's meshes, textures and ``subject.json`` into ``folder``."""
    from facesynth.export import write_obj

    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    written: dict[int, str] = {}
    entries: dict[str, Any] = {}
    for name, expr in subject.expressions.items():
        write_obj(out / f"{name}.obj", template, expr.vertices, comment=f"{subject.name}: {name}")
        files = {}
        for material, image in expr.textures.items():
            key = id(image)
            if key not in written:
                file = f"{name}_{material or 'texture'}.png"
                save_image(out / file, image)
                written[key] = file
            files[material] = written[key]
        entries[name] = {"mesh": f"{name}.obj", "textures": files}
    doc = {"format": SUBJECT_FORMAT, "name": subject.name, "neutral": subject.neutral, "expressions": entries}
    path = out / "subject.json"
    atomic_write_json(path, doc)
    return path


def load_subject(folder: str | os.PathLike[str]) -> Subject:
    """Read a subject written by :func:`save_subject` (textures shared by file stay shared)."""
    root = Path(folder)
    path = root / "subject.json" if root.is_dir() else root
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
            expressions[name] = Expression(name, vertices, textures)
        return Subject(str(doc.get("name", base.name)), expressions, str(doc["neutral"]))
    except KeyError as exc:
        raise FormatError(f"{path}: missing field {exc.args[0]!r}") from None
