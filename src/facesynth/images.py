"""Loading and saving images: float32 RGB in [0, 1], shape (H, W, 3) (DESIGN.md, "Images")."""

from __future__ import annotations

import io
import os
import warnings
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray
from PIL import Image, ImageOps

from facesynth.errors import InputError
from facesynth.fileio import atomic_write_bytes

__all__ = ["MAX_IMAGE_PIXELS", "image_size", "load_image", "save_image"]

F32 = NDArray[np.float32]

# Largest photograph facesynth reads (pixels): 100 MP is beyond any camera a face is shot with,
# and a float32 RGB copy of it already takes 1.2 GB. Larger files are refused before decoding.
MAX_IMAGE_PIXELS = 100_000_000


def _open_checked(p: Path) -> Image.Image:
    try:
        with warnings.catch_warnings():
            # Pillow warns (or raises) about decompression bombs itself; the size check below
            # replaces its message with one that says what to do.
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            saved, Image.MAX_IMAGE_PIXELS = Image.MAX_IMAGE_PIXELS, None
            try:
                opened = Image.open(p)
            finally:
                Image.MAX_IMAGE_PIXELS = saved
    except FileNotFoundError:
        raise InputError(f"{p}: no such image") from None
    except (OSError, SyntaxError, ValueError) as exc:
        raise InputError(f"{p}: not a readable image ({exc})") from None
    w, h = opened.size
    if w * h > MAX_IMAGE_PIXELS:
        opened.close()
        raise InputError(
            f"{p}: the image is {w} x {h} ({w * h / 1e6:.0f} MP); facesynth reads photographs of up to "
            f"{MAX_IMAGE_PIXELS / 1e6:.0f} MP. Downscale it (a face needs no more than a few MP)."
        )
    return opened


def image_size(path: str | os.PathLike[str], *, apply_exif: bool = True) -> tuple[int, int]:
    """(width, height) of an image file as :func:`load_image` would return it, read from the
    header only (EXIF rotations by 90 degrees swap them)."""
    p = Path(path)
    opened = _open_checked(p)
    with opened:
        w, h = opened.size
        if apply_exif and opened.getexif().get(0x0112, 1) in (5, 6, 7, 8):
            w, h = h, w
    return w, h


def load_image(path: str | os.PathLike[str], *, apply_exif: bool = True) -> F32:
    """Read an image as float32 RGB in [0, 1], with its EXIF orientation applied unless told not to
    (some files carry a wrong tag, e.g. the LPS scan's texture)."""
    p = Path(path)
    opened = _open_checked(p)
    try:
        with opened:
            opened.load()
            img: Image.Image = ImageOps.exif_transpose(opened) if apply_exif else opened
            rgb = img.convert("RGB")
    except (OSError, SyntaxError, ValueError) as exc:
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
