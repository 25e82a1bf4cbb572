"""Loading and saving images: float32 RGB in [0, 1], shape (H, W, 3) (DESIGN.md, "Images"); and
:class:`Photo`, a photograph with its camera."""

from __future__ import annotations

import io
import os
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray
from PIL import Image, ImageOps

from facesynth.camera import Camera
from facesynth.errors import InputError
from facesynth.fileio import atomic_write_bytes
from facesynth.typing import F32

__all__ = [
    "MAX_IMAGE_PIXELS",
    "PHOTO_SUFFIXES",
    "Photo",
    "check_image",
    "encode_image",
    "exif_focal_px",
    "image_size",
    "load_image",
    "save_image",
    "unit_range",
]

# Largest photograph facesynth reads (pixels): 50 MP is beyond nearly every camera a face is
# shot with (a face needs a few MP), and a float32 RGB copy of it takes 600 MB, several of which
# a build holds at once. Larger files are refused from their header, before decoding.
MAX_IMAGE_PIXELS = 50_000_000
# File suffixes (lower case) taken for photographs: studio uploads, calibration frames.
PHOTO_SUFFIXES = (".jpg", ".jpeg", ".png", ".tif", ".tiff", ".bmp", ".webp")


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


def check_image(path: str | os.PathLike[str]) -> tuple[int, int]:
    """(width, height) as :func:`image_size`, after decoding the whole file (without converting
    it): a truncated or damaged photograph is refused now, not halfway through a build.

    Raises:
        InputError: not an image, damaged, or larger than :data:`MAX_IMAGE_PIXELS`.
    """
    p = Path(path)
    opened = _open_checked(p)
    try:
        with opened:
            opened.load()
    except (OSError, SyntaxError, ValueError) as exc:
        raise InputError(f"{p}: not a readable image ({exc})") from None
    return image_size(p)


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


# EXIF tags (Exif IFD 0x8769): FocalLength, FocalLengthIn35mmFilm, FocalPlaneXResolution,
# FocalPlaneResolutionUnit (2: inch, 3: cm, 4: mm).
_EXIF_IFD, _FOCAL, _FOCAL_35, _PLANE_XRES, _PLANE_UNIT = 0x8769, 0x920A, 0xA405, 0xA20E, 0xA210
_UNIT_MM = {2: 25.4, 3: 10.0, 4: 1.0}
FULL_FRAME_DIAGONAL_MM = 43.2666  # 36 x 24 mm


def exif_focal_px(path: str | os.PathLike[str]) -> float | None:
    """The focal length in pixels the photograph's EXIF implies, or None when it has none.

    From ``FocalLengthIn35mmFilm`` (the 35 mm-equivalent focal length, relative to the full-frame
    diagonal: ``f_px = f35 * diagonal_px / 43.27``), else from ``FocalLength`` and the sensor's
    ``FocalPlaneXResolution``. Both are as the camera wrote them: a prior, not a calibration
    (phones report the lens's nominal value; crops and digital zoom change it).
    """
    p = Path(path)
    opened = _open_checked(p)
    with opened:
        w, h = opened.size
        exif = opened.getexif()
        if exif.get(0x0112, 1) in (5, 6, 7, 8):
            w, h = h, w
        try:
            sub = exif.get_ifd(_EXIF_IFD)
        except (KeyError, ValueError, OSError):
            return None
    try:
        f35 = float(sub.get(_FOCAL_35, 0) or 0)
        if f35 > 0:
            return f35 * float(np.hypot(w, h)) / FULL_FRAME_DIAGONAL_MM
        f_mm = float(sub.get(_FOCAL, 0) or 0)
        xres = float(sub.get(_PLANE_XRES, 0) or 0)
        unit = _UNIT_MM.get(int(sub.get(_PLANE_UNIT, 2) or 2))
        if f_mm > 0 and xres > 0 and unit:
            return f_mm * xres / unit
    except (TypeError, ValueError, ZeroDivisionError):
        return None
    return None


def unit_range(image: ArrayLike) -> NDArray[np.float64]:
    """``image`` as float64 in [0, 1] units: an integer image over its type's largest value
    (255 for uint8, 65535 for uint16), a float one as it is."""
    a = np.asarray(image)
    out = a.astype(np.float64)
    if a.dtype.kind in "ui":
        out /= float(np.iinfo(a.dtype).max)
    return out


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
    fmt = {".jpg": "JPEG", ".jpeg": "JPEG"}.get(Path(path).suffix.lower(), "PNG")
    atomic_write_bytes(path, encode_image(image, fmt))


def encode_image(image: ArrayLike, fmt: str = "PNG") -> bytes:
    """The bytes of a float image in [0, 1] (H, W, 3) or (H, W) as an 8-bit ``fmt`` file (Pillow's
    format name), as :func:`save_image` writes it."""
    a = np.asarray(image, dtype=np.float64)
    if a.ndim not in (2, 3) or (a.ndim == 3 and a.shape[2] not in (1, 3, 4)):
        raise InputError(f"image: expected (H, W), (H, W, 3) or (H, W, 4), got {a.shape}")
    if a.ndim == 3 and a.shape[2] == 1:
        a = a[:, :, 0]
    u8 = np.clip(np.round(np.nan_to_num(a) * 255.0), 0, 255).astype(np.uint8)
    buf = io.BytesIO()
    Image.fromarray(u8).save(buf, format=fmt)
    return buf.getvalue()


@dataclass(frozen=True, eq=False)
class Photo:
    """A photograph and its camera.

    Attributes:
        name: the view's name.
        camera: its camera (the image's size).
        image: (H, W, 3) float32 in [0, 1].
        mask: (H, W) bool, the person (True) against the background, or None (every pixel may
            be the person). Texturing gives background pixels no weight.
    """

    name: str
    camera: Camera
    image: F32
    mask: NDArray[np.bool_] | None = None

    def __post_init__(self) -> None:
        h, w = self.image.shape[:2]
        if (w, h) != (self.camera.width, self.camera.height):
            raise InputError(
                f"photo {self.name!r}: the image is {w}x{h} but its camera is "
                f"{self.camera.width}x{self.camera.height}"
            )
        if self.mask is not None and (self.mask.shape != (h, w) or self.mask.dtype != np.bool_):
            raise InputError(
                f"photo {self.name!r}: mask: expected a ({h}, {w}) bool array, got "
                f"{self.mask.shape} {self.mask.dtype}"
            )
