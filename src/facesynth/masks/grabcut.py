"""A person mask by graph-cut segmentation (GrabCut) started from the projected head model.

GrabCut (Rother, Kolmogorov and Blake, SIGGRAPH 2004; OpenCV's ``cv2.grabCut``) learns a colour
model of the person and one of the background and cuts the image between them. facesynth starts it
from what the fitted model already says about each pixel, so no model file and no hand strokes
are needed, and profiles work as well as frontal views:

* the projected face part, eroded, is the person for certain (its fit is held by landmarks);
* the rest of the head model's silhouette is probably the person (the template's skull, ears and
  neck are generic: where they reach past the person's outline, the cut takes them back);
* a band around the silhouette is probably background (where hair volume or a neck the template
  lacks can still be taken in);
* everything farther away is background for certain.

The cut runs on a copy of the photograph scaled to ``work_side`` pixels (speed: a 1024² photograph
takes about a second there) and the mask is scaled back; islands not connected to the
face are dropped and holes filled (a person mask has neither).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from facesynth.errors import InputError
from facesynth.typing import B

__all__ = ["MaskOptions", "PersonMask", "person_mask"]


@dataclass(frozen=True)
class MaskOptions:
    """How :func:`person_mask` cuts.

    Attributes:
        work_side: the longer image side the cut runs at, pixels.
        iterations: GrabCut's iterations (colour models re-estimated, cut again).
        core_erode: how far the face part is eroded before it counts as certain, as a fraction
            of the silhouette's height (the fit's outline may be a few pixels off).
        band: how far beyond the head model's silhouette the person may still reach (hair, neck),
            as a fraction of the silhouette's height.
    """

    work_side: int = 256
    iterations: int = 3
    core_erode: float = 0.03
    band: float = 0.25

    def __post_init__(self) -> None:
        if not (isinstance(self.work_side, int) and 64 <= self.work_side <= 4096):
            raise InputError(f"work_side: expected 64..4096 pixels, got {self.work_side!r}")
        if not (isinstance(self.iterations, int) and 1 <= self.iterations <= 50):
            raise InputError(f"iterations: expected 1..50, got {self.iterations!r}")
        if not 0.0 <= self.core_erode < 0.5:
            raise InputError(f"core_erode: expected a fraction in [0, 0.5), got {self.core_erode!r}")
        if not 0.0 < self.band <= 2.0:
            raise InputError(f"band: expected a fraction in (0, 2], got {self.band!r}")


@dataclass(frozen=True, eq=False)
class PersonMask:
    """A photograph's person mask.

    Attributes:
        mask: (H, W) bool, True on the person.
        silhouette_kept: fraction of the head model's silhouette the mask keeps (below 1 where
            the template reaches past the person's outline).
        grown: the mask's area outside the model's silhouette, as a fraction of the silhouette's
            area (hair volume, neck, shoulders).
    """

    mask: B
    silhouette_kept: float
    grown: float


def _disc(radius: int) -> B:
    r = max(1, radius)
    y, x = np.ogrid[-r : r + 1, -r : r + 1]
    disc: B = (x * x + y * y) <= r * r
    return disc


# scipy.ndimage's default structuring element (4-connected).
_CROSS = ndimage.generate_binary_structure(2, 1)


def _erode(mask: B, structure: B, iterations: int = 1) -> B:
    """``scipy.ndimage.binary_erosion`` (outside the image counts as empty) by OpenCV, an order
    of magnitude sooner for a large disc."""
    out = cv2.erode(
        mask.astype(np.uint8),
        structure.astype(np.uint8),
        iterations=iterations,
        borderType=cv2.BORDER_CONSTANT,
        borderValue=0,
    )
    eroded: B = out.astype(bool)
    return eroded


def _dilate(mask: B, structure: B) -> B:
    """``scipy.ndimage.binary_dilation`` of a symmetric ``structure``, by OpenCV."""
    out = cv2.dilate(
        mask.astype(np.uint8), structure.astype(np.uint8), borderType=cv2.BORDER_CONSTANT, borderValue=0
    )
    dilated: B = out.astype(bool)
    return dilated


def person_mask(
    image: NDArray[np.floating],
    silhouette: NDArray[np.bool_],
    core: NDArray[np.bool_],
    options: MaskOptions | None = None,
) -> PersonMask:
    """The person in ``image`` against the background, cut from the model's projection.

    Args:
        image: (H, W, 3) float RGB in [0, 1].
        silhouette: (H, W) bool, where the fitted head model covers the photograph.
        core: (H, W) bool, where its face part does (the part the landmarks hold); inside
            ``silhouette``.
        options: see :class:`MaskOptions`.

    Raises:
        InputError: shapes that disagree, or a silhouette or face part that is empty (the
            camera does not see the model).
    """
    opts = MaskOptions() if options is None else options
    img = np.asarray(image)
    if img.ndim != 3 or img.shape[2] != 3:
        raise InputError(f"image: expected shape (H, W, 3), got {img.shape}")
    h, w = img.shape[:2]
    for name, m in (("silhouette", silhouette), ("core", core)):
        if np.shape(m) != (h, w):
            raise InputError(f"{name}: expected shape ({h}, {w}), got {np.shape(m)}")
    sil = np.asarray(silhouette, dtype=bool)
    face = np.asarray(core, dtype=bool) & sil
    if not sil.any() or not face.any():
        raise InputError("silhouette: the head model's face is not in the photograph")

    scale = min(1.0, opts.work_side / max(h, w))
    size = (max(1, round(w * scale)), max(1, round(h * scale)))
    small = cv2.resize(
        np.clip(np.round(img * 255.0), 0, 255).astype(np.uint8), size, interpolation=cv2.INTER_AREA
    )
    sil_s = cv2.resize(sil.astype(np.uint8), size, interpolation=cv2.INTER_NEAREST).astype(bool)
    face_s = cv2.resize(face.astype(np.uint8), size, interpolation=cv2.INTER_NEAREST).astype(bool)
    rows = np.nonzero(sil_s.any(axis=1))[0]
    height = float(rows[-1] - rows[0] + 1) if rows.size else float(size[1])
    sure = _erode(face_s, _disc(round(opts.core_erode * height)))
    if not sure.any():
        sure = face_s
    near = _dilate(sil_s, _disc(round(opts.band * height)))

    labels = np.full(sil_s.shape, cv2.GC_BGD, dtype=np.uint8)
    labels[near] = cv2.GC_PR_BGD
    labels[sil_s] = cv2.GC_PR_FGD
    labels[sure] = cv2.GC_FGD
    # The cut only has to decide the band between the sure parts: it runs on the box around it
    # with a margin of certain background for the background's colour model (the max-flow's
    # cost grows with the pixels it is given: the whole 512² photograph takes tens of seconds).
    ys, xs = np.nonzero(near)
    pad = max(4, round(0.1 * height))
    y0, y1 = max(0, ys.min() - pad), min(size[1], ys.max() + pad + 1)
    x0, x1 = max(0, xs.min() - pad), min(size[0], xs.max() + pad + 1)
    box = labels[y0:y1, x0:x1].copy()
    bgd = np.zeros((1, 65), np.float64)
    fgd = np.zeros((1, 65), np.float64)
    cv2.setRNGSeed(0)  # GrabCut's colour models start from k-means: the same mask every time
    crop = np.ascontiguousarray(small[y0:y1, x0:x1])
    cv2.grabCut(crop, box, (0, 0, 1, 1), bgd, fgd, opts.iterations, cv2.GC_INIT_WITH_MASK)  # rect unused
    labels[y0:y1, x0:x1] = box
    cut = (labels == cv2.GC_FGD) | (labels == cv2.GC_PR_FGD)

    # Keep what is connected to the face; a person has no holes.
    parts, _ = ndimage.label(cut)
    keep = np.unique(parts[sure & cut])
    cut = np.isin(parts, keep[keep > 0])
    cut = ndimage.binary_fill_holes(cut)
    full = cv2.resize(cut.astype(np.float32), (w, h), interpolation=cv2.INTER_LINEAR) >= 0.5
    mask: B = full | (face & _erode(face, _CROSS, iterations=2))
    area = float(sil.sum())
    return PersonMask(
        mask=mask,
        silhouette_kept=float((mask & sil).sum()) / area,
        grown=float((mask & ~sil).sum()) / area,
    )
