"""Loading and saving images: float32 RGB in [0, 1], shape (H, W, 3) (DESIGN.md, "Images")."""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray
from PIL import Image, ImageOps

from facesynth.errors import InputError
from facesynth.fileio import atomic_write_bytes

__all__ = ["load_image", "save_image"]

F32 = NDArray[np.float32]


def load_image(path: str | os.PathLike[str], *, apply_exif: bool = True) -> F32:
    """Read an image as float32 RGB in [0, 1], with its EXIF orientation applied unless told not to
    (some files carry a wrong tag, e.g. the LPS scan's texture)."""
    p = Path(path)
    try:
        with Image.open(p) as opened:
            opened.load()
            img: Image.Image = ImageOps.exif_transpose(opened) if apply_exif else opened
            rgb = img.convert("RGB")
    except FileNotFoundError:
        raise InputError(f"{p}: no such image") from None
    except OSError as exc:
        raise InputError(f"{p}: not a readable image ({exc})") from None
    return np.asarray(rgb, dtype=np.float32) / 255.0


def save_image(path: str | os.PathLike[str], image: ArrayLike) -> None:
    """Write a float image in [0, 1] (H, W, 3) or (H, W) as 8-bit PNG (or by the suffix), atomically."""
    a = np.asarray(image, dtype=np.float64)
    if a.ndim not in (2, 3) or (a.ndim == 3 and a.shape[2] not in (1, 3, 4)):
        raise InputError(f"image: expected (H, W), (H, W, 3) or (H, W, 4), got {a.shape}")
    if a.ndim == 3 and a.shape[2] == 1:
        a = a[:, :, 0]
    u8 = np.clip(np.round(np.nan_to_num(a) * 255.0), 0, 255).astype(np.uint8)
    buf = io.BytesIO()
    fmt = {".jpg": "JPEG", ".jpeg": "JPEG"}.get(Path(path).suffix.lower(), "PNG")
    Image.fromarray(u8).save(buf, format=fmt)
    atomic_write_bytes(path, buf.getvalue())
