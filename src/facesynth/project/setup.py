"""Creating a project and adding photographs to it (``facesynth init`` / ``facesynth add``)."""

from __future__ import annotations

import os
import shutil
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path

from facesynth.errors import ProjectError
from facesynth.fileio import atomic_write_bytes
from facesynth.images import check_image
from facesynth.lens import Calibration, load_calibration, save_calibration
from facesynth.project.layout import CALIBRATION_FILE, PROJECT_FILE
from facesynth.project.model import (
    BuildSettings,
    ExpressionEntry,
    PhotoEntry,
    Project,
    check_name,
    load_project,
    save_project,
)

__all__ = ["add_photos", "init_project", "remove_expression", "remove_view", "set_calibration"]


def init_project(
    root: str | os.PathLike[str],
    *,
    subject: str | None = None,
    calibration: str | os.PathLike[str] | None = None,
    settings: BuildSettings | None = None,
) -> Project:
    """Create ``root/project.json`` (refusing to overwrite an existing project).

    A calibration file (``facesynth/calibration@1``) is validated and copied in. A landmark
    model of ``"auto"`` is resolved here, once (MediaPipe's where it is installed, dlib's
    otherwise), and the project keeps the one it got: built on another machine it uses the same
    model, or says what to install.
    """
    folder = Path(root)
    if (folder / PROJECT_FILE).exists():
        raise ProjectError(f"{folder}: already a project ({PROJECT_FILE} exists); nothing was changed")
    name = subject or folder.resolve().name
    calib_name = None
    if calibration is not None:
        load_calibration(calibration)  # validate before anything is written
        calib_name = CALIBRATION_FILE
        atomic_write_bytes(folder / calib_name, Path(calibration).read_bytes())
    chosen = settings or BuildSettings()
    if chosen.landmark_model == "auto":
        chosen = replace(chosen, landmark_model=chosen.resolved_landmark_model)
    project = Project(root=folder, subject=name, calibration=calib_name, settings=chosen)
    save_project(project)
    return project


def add_photos(
    root: str | os.PathLike[str],
    expression: str,
    photos: Sequence[str | os.PathLike[str]],
    *,
    azimuth_deg: Mapping[str, float] | None = None,
    elevation_deg: Mapping[str, float] | None = None,
) -> Project:
    """Copy photographs into the project as the views of ``expression`` (each named after its
    file's stem) and save the project. Adding a view that exists replaces its photograph.

    Every file is checked to be a readable image first, so a bad one changes nothing.
    """
    project = load_project(root)
    check_name(expression, "expression")
    if not photos:
        raise ProjectError("photos: expected at least one photograph")
    hints_a = dict(azimuth_deg or {})
    hints_e = dict(elevation_deg or {})
    sources: dict[str, Path] = {}
    for p in photos:
        path = Path(p)
        view = check_name(path.stem, f"photograph {path}")
        if view in sources:
            raise ProjectError(f"photographs {sources[view]} and {path} both give the view name {view!r}")
        check_image(path)  # decodes whole, not absurdly large
        sources[view] = path
    unknown = (set(hints_a) | set(hints_e)) - set(sources)
    if unknown:
        raise ProjectError(f"view hints name unknown view(s) {sorted(unknown)} (views: {sorted(sources)})")
    old = project.expressions.get(expression, ExpressionEntry(expression))
    entries = dict(old.photos)
    for view, src in sources.items():
        rel = project.files.photo(expression, f"{view}{src.suffix.lower()}")
        dest = project.root / rel
        dest.parent.mkdir(parents=True, exist_ok=True)
        if src.resolve() != dest.resolve():
            tmp = dest.with_name(f".{dest.name}.tmp")
            try:
                shutil.copyfile(src, tmp)
                os.replace(tmp, dest)
            except BaseException:
                tmp.unlink(missing_ok=True)  # a full disk leaves no half-copied photograph
                raise
        prev = entries.get(view)
        entries[view] = PhotoEntry(
            name=view,
            path=rel.as_posix(),
            azimuth_deg=hints_a.get(view, prev.azimuth_deg if prev else None),
            elevation_deg=hints_e.get(view, prev.elevation_deg if prev else None),
        )
    project = project.with_expression(ExpressionEntry(expression, entries))
    save_project(project)
    return project


def remove_expression(root: str | os.PathLike[str], expression: str) -> Project:
    """Take ``expression`` out of the project: its entry in ``project.json``, then its
    photographs and its folder of built files (``facesynth remove --expression``).

    ``project.json`` is written first: a crash after it leaves files no entry names, never an
    entry whose files are gone. The subject is rebuilt without it by the next build.
    """
    project = load_project(root)
    project.require(check_name(expression, "expression"))
    exprs = {name: e for name, e in project.expressions.items() if name != expression}
    save_project(replace(project, expressions=exprs))
    for folder in (
        project.root / project.files.photo(expression, "x").parent,
        project.folder(expression).root,
    ):
        if folder.is_dir() and project.root.resolve() in folder.resolve().parents:
            shutil.rmtree(folder)
    return load_project(root)


def remove_view(root: str | os.PathLike[str], expression: str, view: str) -> Project:
    """Take one photograph (``view``) out of ``expression`` (``facesynth remove --view``): its
    entry, its file and the build's mask of it; the stages that used it run again at the next
    build (their inputs changed). Marks made by hand in that view stay in ``annotations.json``
    until the user removes them (the build says so)."""
    project = load_project(root)
    entry = project.require(check_name(expression, "expression"))
    check_name(view, "view")
    if view not in entry.photos:
        raise ProjectError(f"expression {expression!r} has no view {view!r} (it has {sorted(entry.photos)})")
    photo = project.photo_path(entry.photos[view])
    photos = {v: p for v, p in entry.photos.items() if v != view}
    save_project(project.with_expression(ExpressionEntry(expression, photos)))
    folder = project.folder(expression)
    for path in (photo, folder.mask(view)):
        if path.is_file() and project.root.resolve() in path.resolve().parents:
            path.unlink()
    return load_project(root)


def set_calibration(root: str | os.PathLike[str], calibration: Calibration) -> Project:
    """Make the project use ``calibration`` (written into it as ``calibration.json``, replacing
    any it had): the next build undistorts the photographs and takes the focal lengths as known,
    so every stage from the landmarks on runs again."""
    project = load_project(root)
    save_calibration(project.root / CALIBRATION_FILE, calibration)
    project = replace(project, calibration=CALIBRATION_FILE)
    save_project(project)
    return project
