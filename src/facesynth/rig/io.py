"""Rigs on disk: ``facesynth/rig@1``.

``DIR/rig.json`` names the shapes (ICT's names, with each one's ARKit name), the captured
expressions' weights, the gaze shapes' angles and the correction's errors;
``DIR/rig_shapes_DIGEST.npz`` holds the arrays (``neutral`` (V, 3) float64, ``deltas``
(S, V, 3) float32, ``eye_left`` / ``eye_right`` vertex ids). The arrays are written first,
under their SHA-256's name, and the JSON naming them (and their whole digest) after, each file
atomically, so a crash between the two leaves the previous rig readable::

    {"format": "facesynth/rig@1", "shapes": ["browDown_L", ...],
     "arkit": {"browDown_L": "browDownLeft", ...}, "arrays": "rig_shapes_0123456789abcdef.npz",
     "arrays_sha256": "...", "captured": {"smile": {"mouthSmile_L": 0.94, ...}},
     "report": {...}}
"""

from __future__ import annotations

import hashlib
import io
import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from facesynth.errors import FormatError, InputError, StaleRigError
from facesynth.fileio import atomic_write_bytes, atomic_write_json, read_versioned_json
from facesynth.rig.arkit import ARKIT_ONLY, ict_to_arkit
from facesynth.rig.model import EYE_LOOK_DEG, PersonalRig

__all__ = ["RIG_ARRAYS_STEM", "RIG_FILE", "RIG_FORMAT", "load_current_rig", "load_rig", "save_rig"]

RIG_FORMAT = "facesynth/rig@1"
RIG_FILE = "rig.json"
RIG_ARRAYS_STEM = "rig_shapes"


def _arkit_name(name: str) -> str | None:
    if name in ARKIT_ONLY:
        return name
    try:
        return ict_to_arkit(name)
    except InputError:
        return None


def save_rig(folder: str | os.PathLike[str], rig: PersonalRig, report: dict[str, Any] | None = None) -> Path:
    """Write ``rig`` into ``folder`` (see the module's docstring); returns the JSON's path."""
    root = Path(folder)
    buffer = io.BytesIO()
    np.savez_compressed(
        buffer,
        neutral=rig.neutral,
        deltas=rig.deltas.astype(np.float32),
        eye_left=np.asarray(rig.eyes.get("eye_left", []), dtype=np.int64),
        eye_right=np.asarray(rig.eyes.get("eye_right", []), dtype=np.int64),
    )
    data = buffer.getvalue()
    sha = hashlib.sha256(data).hexdigest()
    # The arrays under their own digest's name: until the JSON naming them replaces the old
    # one, the old JSON still names arrays that are there (a crash between the two writes
    # leaves the previous rig readable).
    arrays = f"{RIG_ARRAYS_STEM}_{sha[:16]}.npz"
    atomic_write_bytes(root / arrays, data)
    doc = {
        "format": RIG_FORMAT,
        "shapes": list(rig.names),
        "arkit": {n: _arkit_name(n) for n in rig.names},
        "eye_look_deg": {k: float(v) for k, v in rig.eye_look_deg.items()},
        "arrays": arrays,
        "arrays_sha256": sha,
        "captured": {k: dict(w) for k, w in rig.captured.items()},
        "report": report or {},
    }
    path = root / RIG_FILE
    atomic_write_json(path, doc)
    for stale in root.glob(f"{RIG_ARRAYS_STEM}_*.npz"):
        if stale.name != arrays:
            stale.unlink(missing_ok=True)
    return path


def load_rig(folder: str | os.PathLike[str]) -> PersonalRig:
    """Read a rig written by :func:`save_rig`.

    Raises:
        FormatError: a missing or foreign file, arrays that are not the ones the JSON names.
    """
    root = Path(folder)
    path = root / RIG_FILE if root.is_dir() else root
    doc = read_versioned_json(path, RIG_FORMAT)
    try:
        names = tuple(str(n) for n in doc["shapes"])
        arrays = path.parent / str(doc["arrays"])
        sha = str(doc["arrays_sha256"])
    except (KeyError, TypeError) as exc:
        raise FormatError(f"{path}: missing or malformed field ({exc})") from None
    try:
        data = arrays.read_bytes()
    except OSError:
        raise FormatError(f"{path}: its arrays {arrays.name} cannot be read") from None
    if hashlib.sha256(data).hexdigest() != sha:
        raise FormatError(f"{path}: {arrays.name} is not the file this rig was written with")
    with np.load(io.BytesIO(data)) as z:
        neutral = np.asarray(z["neutral"], dtype=np.float64)
        deltas = np.asarray(z["deltas"], dtype=np.float64)
        eyes = {k: np.asarray(z[k], dtype=np.int64) for k in ("eye_left", "eye_right") if z[k].size}
    try:
        captured = {
            str(k): {str(n): float(x) for n, x in w.items()} for k, w in dict(doc.get("captured", {})).items()
        }
        look = {str(k): float(v) for k, v in dict(doc.get("eye_look_deg", EYE_LOOK_DEG)).items()}
        return PersonalRig(
            names=names, neutral=neutral, deltas=deltas, eyes=eyes, captured=captured, eye_look_deg=look
        )
    except (InputError, TypeError, ValueError, AttributeError) as exc:
        raise FormatError(f"{path}: not a rig this facesynth reads ({exc})") from None


def load_current_rig(folder: str | os.PathLike[str], neutral: ArrayLike) -> PersonalRig | None:
    """The rig in ``folder`` if it was made from this ``neutral`` (V, 3); None when the folder
    holds no rig.

    Raises:
        StaleRigError: the rig was made from an earlier build of the neutral.
        FormatError: the rig's files are damaged.
    """
    if not (Path(folder) / RIG_FILE).is_file():
        return None
    rig = load_rig(folder)
    if not rig.made_from(neutral):
        raise StaleRigError(
            f"{folder}: the rig was made from an earlier build of the neutral (run facesynth rig again)"
        )
    return rig
