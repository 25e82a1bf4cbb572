"""``facesynth template fetch``: put the ICT-FaceKit files (MIT) where facesynth looks for them.

facesynth's generic head is ICT-FaceKit's ``FaceXModel`` (its neutral mesh, identity and
expression shapes, ``vertex_indices.json``), which the package does not ship. :func:`fetch_template`
copies it, with the licence, from a local folder or archive (``.zip``, ``.tar``, ``.tar.gz``) of the
ICT-FaceKit repository, or downloads the repository's archive when given a URL (the default when
online). It goes to :func:`facesynth.paths.user_template_dir` unless told otherwise, where
:func:`facesynth.paths.ict_facekit_dir` finds it when the data root has none.
"""

from __future__ import annotations

import http.client
import os
import shutil
import tarfile
import tempfile
import urllib.request
import zipfile
from dataclasses import dataclass
from pathlib import Path

from facesynth.errors import InputError
from facesynth.paths import user_template_dir

__all__ = ["ICT_FACEKIT_URL", "FetchedTemplate", "fetch_template"]

# The public repository's archive (MIT licence).
ICT_FACEKIT_URL = "https://github.com/ICT-VGL/ICT-FaceKit/archive/refs/heads/master.zip"
_NEEDED = ("generic_neutral_mesh.obj", "vertex_indices.json")


@dataclass(frozen=True)
class FetchedTemplate:
    """Where the template went (``folder/FaceXModel``, ``folder/LICENSE``), how many files."""

    folder: Path
    files: int


def _find_model(tree: Path) -> Path:
    """The ``FaceXModel`` folder in an unpacked ICT-FaceKit tree (the tree itself if it is one)."""
    if all((tree / n).is_file() for n in _NEEDED):
        return tree
    for mesh in sorted(tree.rglob("generic_neutral_mesh.obj")):
        if (mesh.parent / "vertex_indices.json").is_file():
            return mesh.parent
    raise InputError(
        f"--from: {tree.name!r} holds no ICT-FaceKit FaceXModel folder (generic_neutral_mesh.obj "
        "and vertex_indices.json); give the ICT-FaceKit repository's folder or archive"
    )


def _licence(model: Path) -> Path | None:
    for folder in (model, *model.parents):
        for name in ("LICENSE", "LICENSE.txt", "LICENSE.md"):
            if (folder / name).is_file():
                return folder / name
    return None


def _unpack(archive: Path, into: Path) -> Path:
    name = archive.name.lower()
    try:
        if name.endswith(".zip"):
            with zipfile.ZipFile(archive) as z:
                z.extractall(into)
        elif name.endswith((".tar", ".tar.gz", ".tgz", ".tar.xz", ".tar.bz2")):
            with tarfile.open(archive) as t:
                t.extractall(into, filter="data")
        else:
            raise InputError(f"--from: {archive.name!r} is neither a folder nor a .zip or .tar archive")
    except (zipfile.BadZipFile, tarfile.TarError, EOFError) as exc:
        raise InputError(f"--from: {archive.name!r} is not a readable archive ({exc})") from None
    return into


def fetch_template(
    source: str | os.PathLike[str] | None = None, *, to: Path | None = None
) -> FetchedTemplate:
    """Copy ICT-FaceKit's ``FaceXModel`` and licence to ``to`` (default
    :func:`facesynth.paths.user_template_dir`), replacing what was there only once the copy is
    complete.

    Args:
        source: a folder (the repository, or its ``FaceXModel``), an archive of it, or an
            ``http(s)`` URL of one; None downloads :data:`ICT_FACEKIT_URL`.

    Raises:
        InputError: the source holds no FaceXModel, or cannot be read or downloaded.
    """
    dest = user_template_dir() if to is None else Path(to)
    if (
        dest.exists()
        and any(dest.iterdir())
        and not (dest / "FaceXModel" / "generic_neutral_mesh.obj").is_file()
    ):
        # Only an earlier fetch is replaced; anything else in the way stays untouched.
        raise InputError(f"--to: {dest} is a folder with other files in it; give an empty or new folder")
    dest.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=dest.parent, prefix=".fetch-") as tmp:
        work = Path(tmp)
        src = ICT_FACEKIT_URL if source is None else str(source)
        if src.startswith(("http://", "https://")):
            archive = work / "ict-facekit.zip"
            try:
                with urllib.request.urlopen(src, timeout=60) as r, open(archive, "wb") as fh:
                    shutil.copyfileobj(r, fh)
            except (OSError, http.client.HTTPException) as exc:
                raise InputError(
                    f"could not download {src} ({exc}); download the ICT-FaceKit repository yourself and "
                    "run facesynth template fetch --from FOLDER_OR_ARCHIVE"
                ) from None
            tree = _unpack(archive, work / "unpacked")
        else:
            path = Path(src).expanduser()
            if not path.exists():
                raise InputError(f"--from: {path} does not exist")
            tree = path if path.is_dir() else _unpack(path, work / "unpacked")
        model = _find_model(tree)
        staged = work / "staged"
        shutil.copytree(model, staged / "FaceXModel")
        licence = _licence(model)
        if licence is None:
            raise InputError(
                "--from: no LICENSE beside the FaceXModel folder (ICT-FaceKit is MIT: it must travel along)"
            )
        shutil.copyfile(licence, staged / "LICENSE")
        files = sum(1 for _ in (staged / "FaceXModel").iterdir())
        old = work / "old"
        if dest.exists():
            dest.rename(old)
        try:
            staged.rename(dest)
        except OSError:
            if old.exists():
                old.rename(dest)  # the previous copy back, never none
            raise
    return FetchedTemplate(folder=dest, files=files)
