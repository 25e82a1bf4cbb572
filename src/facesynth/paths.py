"""Where facesynth finds the shared data beside the project, and where it caches parsed files.

The data root holds the generic head template and the test data. It is
``$FACESYNTH_SHARED`` when set, else ``../shared`` beside the repository checkout (the layout of
a development tree), else ``../shared`` relative to the working directory.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

from facesynth.errors import DataRootError

__all__ = [
    "LPS_HEAD_TO_CM",
    "cache_dir",
    "data_root",
    "ict_facekit_dir",
    "lps_head_dir",
    "user_template_dir",
]

# The LPS head scan is in metres; the template's frame, in which it is used, is in centimetres.
LPS_HEAD_TO_CM = 100.0

ENV_DATA_ROOT = "FACESYNTH_SHARED"
ENV_CACHE_DIR = "FACESYNTH_CACHE"


def data_root() -> Path:
    """The shared data root: ``$FACESYNTH_SHARED``, else ``../shared`` beside the checkout."""
    env = os.environ.get(ENV_DATA_ROOT)
    if env:
        root = Path(env).expanduser()
        if not root.is_dir():
            raise DataRootError(f"{ENV_DATA_ROOT}={env!r} is not a directory")
        return root.resolve()
    # src/facesynth/paths.py -> the repository root is three levels up.
    beside_checkout = Path(__file__).resolve().parents[3] / "shared"
    if beside_checkout.is_dir():
        return beside_checkout
    beside_cwd = Path.cwd().parent / "shared"
    if beside_cwd.is_dir():
        return beside_cwd.resolve()
    raise DataRootError(
        f"no shared data root found: set {ENV_DATA_ROOT} to the folder that holds "
        "assets/ict-facekit/ (tried ../shared beside the checkout and beside the working directory)"
    )


def user_template_dir() -> Path:
    """Where ``facesynth template fetch`` puts ICT-FaceKit: ``$XDG_DATA_HOME/facesynth/ict-facekit``
    (``~/.local/share/...`` by default)."""
    base = os.environ.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
    return Path(base).expanduser() / "facesynth" / "ict-facekit"


def ict_facekit_dir(root: Path | None = None) -> Path:
    """The ICT-FaceKit ``FaceXModel`` folder: under ``root`` when given; else the data root's
    (``assets/ict-facekit``), else the one ``facesynth template fetch`` put in
    :func:`user_template_dir`."""
    if root is not None:
        folder = Path(root) / "assets" / "ict-facekit" / "FaceXModel"
        if not (folder / "generic_neutral_mesh.obj").is_file():
            raise DataRootError(f"{folder} does not contain generic_neutral_mesh.obj")
        return folder
    tried = []
    with contextlib.suppress(DataRootError):  # no data root: the fetched copy may still be there
        tried.append(data_root() / "assets" / "ict-facekit" / "FaceXModel")
    tried.append(user_template_dir() / "FaceXModel")
    for folder in tried:
        if (folder / "generic_neutral_mesh.obj").is_file():
            return folder
    raise DataRootError(
        "the generic head (ICT-FaceKit, MIT) is not installed: run `facesynth template fetch` "
        "(downloads it) or `facesynth template fetch --from FOLDER_OR_ARCHIVE` (a copy of the "
        f"ICT-FaceKit repository); looked for generic_neutral_mesh.obj in {', '.join(str(f) for f in tried)}"
    )


def lps_head_dir(root: Path | None = None) -> Path:
    """The LPS head scan's folder (``head.obj``, its texture) under the data root (or ``root``)."""
    base = data_root() if root is None else Path(root)
    folder = base / "data" / "lps-head"
    if not (folder / "head.obj").is_file():
        raise DataRootError(f"{folder} does not contain head.obj")
    return folder


def cache_dir() -> Path:
    """A writable folder for parsed-file caches: ``$FACESYNTH_CACHE`` or ``~/.cache/facesynth``."""
    env = os.environ.get(ENV_CACHE_DIR)
    if env:
        return Path(env).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg).expanduser() if xdg else Path.home() / ".cache"
    return base / "facesynth"
