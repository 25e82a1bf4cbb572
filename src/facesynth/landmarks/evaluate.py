"""Landmark accuracy: the normalised mean error against 68-point ground truth (iBUG / menpo)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from facesynth.checks import as_array
from facesynth.errors import FormatError, InputError
from facesynth.typing import F64

__all__ = ["nme", "read_pts"]


def read_pts(path: str | os.PathLike[str]) -> F64:
    """(N, 2) points of an iBUG ``.pts`` file, shifted to DESIGN.md's pixel convention.

    iBUG's annotations count from 1 (the top-left pixel's centre is (1, 1)); facesynth's from 0.
    """
    p = Path(path)
    text = p.read_text(encoding="utf-8", errors="replace")
    if "{" not in text or "}" not in text:
        raise FormatError(f"{p}: not a .pts file (no {{ ... }} block)")
    body = text.split("{", 1)[1].split("}", 1)[0].split()
    try:
        values = np.array([float(v) for v in body])
    except ValueError:
        raise FormatError(f"{p}: the point block holds something other than numbers") from None
    if len(values) % 2:
        raise FormatError(f"{p}: an odd count of coordinates")
    return values.reshape(-1, 2) - 1.0


def nme(points: F64, truth: F64) -> float:
    """Mean point-to-point distance over the distance between the outer eye corners (iBUG 36
    and 45), the normalisation of the 300-W challenge (Sagonas et al. 2016)."""
    p = as_array(points, "points", (68, 2))
    t = as_array(truth, "truth", (68, 2))
    iod = float(np.linalg.norm(t[36] - t[45]))
    if not iod > 0:
        raise InputError("truth: the outer eye corners coincide")
    return float(np.mean(np.linalg.norm(p - t, axis=1)) / iod)
