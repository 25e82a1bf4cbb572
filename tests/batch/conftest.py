"""Shared pieces of the batch tests: small real projects, and what "the same outputs" means."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

from facesynth.paths import data_root
from facesynth.project import BuildSettings, add_photos, init_project

UT = data_root() / "data" / "utwente-3cam" / "subject1"
# A build's record of a stage: what in it times the run rather than describes what it made.
VOLATILE = {"seconds"}


def make_project(
    root: Path, expressions: dict[str, tuple[str, ...]], camera_model: str = "per-photo"
) -> Path:
    """A project of UTwente subject1's photographs (``expressions``: name -> views)."""
    init_project(root, subject=root.name, settings=BuildSettings(camera_model=camera_model))
    for name, views in expressions.items():
        add_photos(root, name, [UT / name / f"{v}.jpg" for v in views])
    return root


def copy_project(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst


def _strip(doc: Any) -> Any:
    if isinstance(doc, dict):
        return {k: _strip(v) for k, v in doc.items() if k not in VOLATILE}
    if isinstance(doc, list):
        return [_strip(v) for v in doc]
    return doc


def assert_same_outputs(a: Path, b: Path, *, under: tuple[str, ...] = ("expressions", "subject")) -> int:
    """Every file the build wrote under ``under`` in project ``a`` is in ``b`` with the same bytes
    (the build records, ``build.json``, the same but for the stages' times); returns how many
    files were compared."""
    count = 0
    for top in under:
        files_a = sorted(
            p.relative_to(a) for p in (a / top).rglob("*") if p.is_file() and not p.name.startswith(".")
        )
        files_b = sorted(
            p.relative_to(b) for p in (b / top).rglob("*") if p.is_file() and not p.name.startswith(".")
        )
        assert files_a == files_b, f"{top}: files differ: {sorted(set(files_a) ^ set(files_b))}"
        for rel in files_a:
            fa, fb = a / rel, b / rel
            if rel.name == "build.json":
                assert _strip(json.loads(fa.read_text())) == _strip(json.loads(fb.read_text())), str(rel)
            else:
                assert fa.read_bytes() == fb.read_bytes(), str(rel)
            count += 1
    return count
